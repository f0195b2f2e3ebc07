"""The slot scheduler both engines run on: ``batch`` episodes in flight, refilled at once.

``batch`` *slots* advance together, one decision per step. A slot whose episode ends (its
state leaves RUNNING, it has no allowed action, or it has taken ``horizon`` decisions) starts
the next unstarted episode at the next step, so no work is spent on finished episodes (a
compass-walker episode lasts 3.5 of its 10 decisions on average). New episodes are handed
to the ending slots in slot order (a prefix sum, across devices under ``shard_map``), so
which episode runs where is fixed by the batch size alone, and an episode's random numbers
(``jaxbasin.learn.rng``) do not depend on where it runs.

Any task of the decision-task contract (``jaxbasin.tasks``) fits: the slots hold its state
pytree with a leading batch axis.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from jaxbasin.core.fusion import apart
from jaxbasin.core.pytree import pytree_dataclass
from jaxbasin.learn.distributed import pin_batch
from jaxbasin.learn.rng import start_uniforms


@pytree_dataclass
class Slots:
    """The episodes in flight: one per slot (arrays of shape (batch,)).

    state: the task's state of each slot (a batched pytree); episode: its episode id (-1:
    idle, no episodes left); t: decisions taken in that episode; ret: what the engine
    accumulates per episode (Q: the return of table 0; M: goals reached); next_episode: the
    first episode not yet started; finished: episodes ended so far."""

    state: Any
    episode: jax.Array
    t: jax.Array
    ret: jax.Array
    next_episode: jax.Array
    finished: jax.Array


def start_states(task, horizon: int, seed, episode):
    """Start states (a batched task state) of episodes ``episode`` (B,)."""
    return jax.vmap(task.start)(start_uniforms(seed, episode, horizon, task.n_uniforms))


def init_slots(task, cfg, seed, first_episode, total_episodes, sharding=None) -> Slots:
    """Slots holding episodes first_episode, first_episode + 1, ... (idle past the total);
    ``cfg`` gives ``batch`` and ``horizon``."""
    episode = first_episode + jnp.arange(cfg.batch, dtype=jnp.int32)
    if sharding is not None:
        episode = jax.lax.with_sharding_constraint(episode, sharding)
    episode = jnp.where(episode < total_episodes, episode, -1)
    zeros = jnp.zeros((cfg.batch,), jnp.int32)
    slots = Slots(start_states(task, cfg.horizon, seed, jnp.maximum(episode, 0)), episode,
                  zeros, jnp.zeros((cfg.batch,), jnp.float32),
                  jnp.asarray(first_episode + cfg.batch, jnp.int32),
                  jnp.asarray(first_episode, jnp.int32))
    return pin_batch(slots, sharding)


def advance(task, horizon: int, slots: Slots, state, ret, t, ended, seed, total_episodes,
            axis_name: str | None = None):
    """Slots after a step: ``state`` (batched), ``ret`` and ``t`` (B,) the slots' new
    values, ``ended`` (B,) the slots whose episode ended in this step. Ended slots restart
    the next unstarted episodes (module docstring).

    Returns (slots, number of episodes that ended, sum of their ``ret``); under
    ``shard_map`` with ``axis_name`` both counts are over all devices."""
    rank = jnp.cumsum(ended.astype(jnp.int32)) - 1
    n_ended = jnp.sum(ended.astype(jnp.int32))
    ended_return = jnp.sum(jnp.where(ended, ret, 0.0))
    if axis_name is not None:
        per_device = jax.lax.all_gather(n_ended, axis_name)
        me = jax.lax.axis_index(axis_name)
        rank = rank + jnp.sum(jnp.where(jnp.arange(per_device.shape[0]) < me, per_device, 0))
        n_ended = jnp.sum(per_device)
        ended_return = jax.lax.psum(ended_return, axis_name)
    new_episode = slots.next_episode + rank
    restart = ended & (new_episode < total_episodes)
    # Apart from the select below, which recomputed the hashes per state component.
    u = apart(jnp.any(restart),
              lambda s_, e_: start_uniforms(s_, e_, horizon, task.n_uniforms),
              seed, jnp.where(restart, new_episode, 0), skip=True)
    fresh = jax.vmap(task.start)(u)
    state = jax.tree.map(
        lambda a_, b_: jnp.where(restart.reshape(restart.shape + (1,) * (a_.ndim - 1)), a_, b_),
        fresh, state)
    slots = Slots(
        state=state,
        episode=jnp.where(restart, new_episode, jnp.where(ended, -1, slots.episode)),
        t=jnp.where(ended, 0, t),
        ret=jnp.where(ended, 0.0, ret),
        next_episode=slots.next_episode + n_ended,
        finished=slots.finished + n_ended,
    )
    return slots, n_ended, ended_return


def run_steps(step, init_carry, table, slots: Slots, seed, total_episodes, steps: int,
              sharding=None):
    """Up to ``steps`` engine steps in one compiled loop, stopping early once every episode
    has finished; with ``sharding`` the slots are split across its devices by
    ``shard_map``, each device running its share (the table replicated).

    ``step(table, slots, carry, seed, total_episodes, axis_name) -> (table, slots, n_ended,
    ended_return, carry)`` is one engine step; ``init_carry(table, slots, devices)`` the
    carry it starts from (None for none). Returns (table, slots, per step the episodes
    ended and the sum of their ``ret`` (steps,), steps taken)."""
    if sharding is None:
        return _run_local(step, init_carry, table, slots, seed, total_episodes, steps, None)
    P = jax.sharding.PartitionSpec
    slot_spec = jax.tree.map(lambda x: P("batch") if x.ndim else P(), slots)
    f = jax.shard_map(
        lambda table, slots, seed, total: _run_local(step, init_carry, table, slots, seed,
                                                     total, steps, "batch"),
        mesh=sharding.mesh, in_specs=(P(), slot_spec, P(), P()),
        out_specs=(P(), slot_spec, P(), P(), P()), check_vma=False)
    return f(table, slots, seed, jnp.asarray(total_episodes, jnp.int32))


def _run_local(step, init_carry, table, slots, seed, total_episodes, steps: int, axis_name):
    def cond(c):
        i, _, slots, _, _, _ = c
        return (i < steps) & (slots.finished < total_episodes)

    def body(c):
        i, table, slots, n, g, carry = c
        table, slots, n_i, g_i, carry = step(table, slots, carry, seed, total_episodes,
                                             axis_name)
        return i + 1, table, slots, n.at[i].set(n_i), g.at[i].set(g_i), carry

    devices = 1 if axis_name is None else jax.lax.axis_size(axis_name)
    init = (jnp.asarray(0, jnp.int32), table, slots, jnp.zeros((steps,), jnp.int32),
            jnp.zeros((steps,), jnp.float32), init_carry(table, slots, devices))
    i, table, slots, n, g, _ = jax.lax.while_loop(cond, body, init)
    return table, slots, n, g, i
