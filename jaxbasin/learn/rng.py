"""Random numbers of the learning engines: counter-based, per episode (docs/learning.md).

Every random number of a run is a hash of (run seed, episode id, stream index), so an
episode's start and its choices at decision t do not depend on the slot, batch split or
device it runs in, and cost a few integer operations instead of a threefry key per episode.
Both engines (Q, ``jaxbasin.learn.qlearning``; M, ``jaxbasin.learn.mtable``) use the same
streams of an episode with horizon H:

- stream t (t < H): the exploration draw at decision t (Q: explore if below ε);
- stream H + t: the random action at decision t (uniform among the allowed actions);
- stream 2H + i: the i-th uniform of the start sampler.

Tables are initialised from a ``jax.random`` key of the seed (``run_keys``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


def _mix32(x):
    """A bijective 32-bit integer hash (lowbias32, C. Wellons)."""
    x = x ^ (x >> 16)
    x = x * jnp.uint32(0x7FEB352D)
    x = x ^ (x >> 15)
    x = x * jnp.uint32(0x846CA68B)
    return x ^ (x >> 16)


def stream_uniform(seed, episode, stream):
    """Uniform [0, 1) float32 for (run seed, episode id, stream index): a counter-based
    hash, so any episode's numbers can be computed anywhere, in any order (arguments
    broadcast)."""
    e = jnp.asarray(episode).astype(jnp.uint32)
    h = _mix32(_mix32(jnp.asarray(seed, jnp.uint32) ^ _mix32(e * jnp.uint32(0x9E3779B9)))
               + jnp.asarray(stream).astype(jnp.uint32))
    return (h >> 8).astype(jnp.float32) * jnp.float32(1.0 / (1 << 24))


def explore_uniform(seed, episode, t):
    """The exploration draw of decision ``t`` (stream t)."""
    return stream_uniform(seed, episode, t)


def action_uniform(seed, episode, t, horizon: int):
    """The random-action draw of decision ``t`` (stream horizon + t)."""
    return stream_uniform(seed, episode, horizon + t)


def start_uniforms(seed, episode, horizon: int, n_uniforms: int):
    """The start uniforms (B, n_uniforms) of episodes ``episode`` (B,) (streams 2H + i)."""
    return stream_uniform(seed, episode[:, None],
                          2 * horizon + jnp.arange(n_uniforms)[None, :])




def uniform_action(u, n_actions: int):
    """Action ``floor(u · n_actions)`` for u in [0, 1) (every action allowed)."""
    return jnp.minimum((u * n_actions).astype(jnp.int32), n_actions - 1)


def pick_allowed(mask, u):
    """The ``floor(u · n)``-th allowed action of ``mask`` (A,) (n = allowed count, u in
    [0, 1)); -1 if none is allowed. With every action allowed it is ``uniform_action``."""
    n = jnp.sum(mask.astype(jnp.int32))
    k = jnp.minimum((u * n.astype(jnp.float32)).astype(jnp.int32), jnp.maximum(n - 1, 0))
    rank = jnp.cumsum(mask.astype(jnp.int32)) - 1
    hit = mask & (rank == k)
    return jnp.where(n > 0, jnp.argmax(hit).astype(jnp.int32), -1)


def seed_key(seed: int):
    """The PRNG key of a run seed in [0, 2^63). ``jax.random.PRNGKey`` keeps only the low 32
    bits (without x64), so seeds 2^32 apart would alias; the high bits are folded in. Seeds
    below 2^32 give ``PRNGKey(seed)`` itself, so their tables are unchanged."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or \
            not 0 <= int(seed) < 1 << 63:
        raise ValueError(f"seed must be an integer in [0, 2^63), got {seed!r}")
    seed = int(seed)
    key = jax.random.PRNGKey(seed & 0xFFFFFFFF)
    if seed >> 32:
        key = jax.random.fold_in(key, seed >> 32)
    return key


def run_keys(seed: int):
    """The table-initialisation key and the 32-bit stream seed of a run with ``seed``."""
    key_init, key_run = jax.random.split(seed_key(seed))
    return key_init, jax.random.bits(key_run, (), jnp.uint32)
