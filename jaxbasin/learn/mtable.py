"""Batched M-table learning (thesis §6.1.2, Fig. 6.11; SPEC §4).

An M-table replaces each Q value by the *set of goal cells reachable* from (s, a). After a
transition s -> s' under a:

    M(s, a) |= {g(s')}                  if s' is in the goal region (goal cell g(s')),
    M(s, a) |= ∪_a' M(s', a')           if s' is an ordinary state,
    nothing                             if the episode failed (fell, left the window, ...).

Sets are packed bitsets over the subtask's N goal cells (``jaxbasin.learn.bitset``): the
table has shape ``(n_cells, n_actions, n_words)`` uint32, ``n_words = ceil(N / 32)``, i.e.
``4 · n_cells · n_actions · ceil(N/32)`` bytes. M only ever grows, and every bit it gains is
justified by a simulated transition: it is a monotone (under-)estimate of reachability, read
as a basin with ``jaxbasin.basins.mbasin``.

Batching follows ``jaxbasin.learn.qlearning.run_batch``: ``batch`` episodes advance in
lockstep, one vmapped ``task.step`` per decision inside a ``lax.scan`` over the horizon
inside ``jit``; per-episode randomness comes from ``fold_in(key, episode_id)``.
**Duplicate rule**: all episodes read M as it was at the start of the decision, then all
their rows are OR-ed in at once by ``bitset.or_scatter``. Because OR is associative,
commutative and idempotent, colliding writes to one (s, a) give exactly the union of their
rows, whatever their number or order (no averaging is needed, unlike the Q mean rule); the
only batch effect is that an episode does not see what another one learned in the same
decision. With ``batch = 1`` the engine is plain sequential M-learning, tested against
``sequential_mtable`` (Python sets).

Exploration. M-tables record reachability, not value, so any policy that visits every
(s, a) learns the same table in the limit. The engine picks uniformly among the actions the
task allows in the current state (``task.allowed``); a state with no allowed action ends the
episode without an update.

A task (duck-typed, a pytree) provides: ``n_cells``, ``n_actions``, ``n_goal`` (goal cells),
``n_uniforms`` (uniforms its start sampler consumes), ``sample(u) -> x`` (a pytree state),
``cell(x) -> ()`` int32, ``allowed(x) -> (n_actions,)`` bool and
``step(x, a) -> (x', status, goal_cell)`` with status RUNNING, GOAL (then ``goal_cell`` is
the goal cell reached) or FAIL.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.learn import bitset
from jaxbasin.learn.qlearning import seed_key
from jaxbasin.pytree import pytree_dataclass, static_field
from jaxbasin.systems.base import GOAL, RUNNING


@pytree_dataclass
class MConfig:
    """M-learning parameters: ``horizon`` decisions per episode, ``batch`` episodes in
    lockstep (both static)."""

    horizon: int = static_field(1)
    batch: int = static_field(4096)

    def __post_init__(self):
        for name in ("horizon", "batch"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")


def init_mtable(task) -> jax.Array:
    """The empty table, shape (n_cells, n_actions, n_words(n_goal)) uint32."""
    return bitset.empty((task.n_cells, task.n_actions), task.n_goal)


def episode_randomness(key, episode_id, n_uniforms: int, horizon: int):
    """Per-episode uniforms: start (n_uniforms,), action choice (horizon,). Depends only on
    ``key`` and ``episode_id``."""
    k_start, k_action = jax.random.split(jax.random.fold_in(key, episode_id))
    return (jax.random.uniform(k_start, (n_uniforms,)),
            jax.random.uniform(k_action, (horizon,)))


def pick_allowed(mask, u):
    """The ``floor(u · n)``-th allowed action (n = allowed count; u in [0, 1)); -1 if none."""
    n = jnp.sum(mask.astype(jnp.int32))
    k = jnp.minimum((u * n.astype(jnp.float32)).astype(jnp.int32), jnp.maximum(n - 1, 0))
    rank = jnp.cumsum(mask.astype(jnp.int32)) - 1
    hit = mask & (rank == k)
    return jnp.where(n > 0, jnp.argmax(hit).astype(jnp.int32), -1)


def run_batch(task, cfg: MConfig, m, key, first_episode, total_episodes):
    """Learn from episodes ``first_episode .. first_episode + batch - 1`` (ids at or past
    ``total_episodes`` are inactive). Returns (m, goals reached per episode (B,) int32)."""
    n_actions = task.n_actions
    ids = first_episode + jnp.arange(cfg.batch, dtype=jnp.int32)
    valid = ids < total_episodes
    u0, u_act = jax.vmap(
        lambda i: episode_randomness(key, i, task.n_uniforms, cfg.horizon))(ids)
    x = jax.vmap(task.sample)(u0)

    def decide(carry, t):
        m, x, alive = carry
        s = jax.vmap(task.cell)(x)
        mask = jax.vmap(task.allowed)(x)
        a = jax.vmap(pick_allowed)(mask, u_act[:, t])
        alive = alive & (a >= 0)
        a = jnp.maximum(a, 0)
        x2, status, g = jax.vmap(task.step)(x, a)
        goal = status == GOAL
        running = status == RUNNING
        s2 = jax.vmap(task.cell)(x2)
        onward = bitset.union_reduce(m[s2], axis=1)  # (B, W): ∪_a' M(s', a')
        rows = jnp.where(goal[:, None], bitset.singleton(g, task.n_goal), onward)
        write = alive & (goal | running)
        flat = m.reshape(-1, m.shape[-1])
        m = bitset.or_scatter(flat, s * n_actions + a, rows, write).reshape(m.shape)
        return (m, x2, alive & running), (alive & goal).astype(jnp.int32)

    (m, _, _), hits = jax.lax.scan(decide, (m, x, valid), jnp.arange(cfg.horizon))
    return m, hits.sum(axis=0)


def _run_rounds(task, cfg, m, key, first_episode, total_episodes, rounds: int):
    def body(i, carry):
        m, hits = carry
        m, h = run_batch(task, cfg, m, key, first_episode + i * cfg.batch, total_episodes)
        return m, hits + jnp.sum(h)

    return jax.lax.fori_loop(0, rounds, body, (m, jnp.zeros((), jnp.int32)))


_run_rounds_jit = jax.jit(_run_rounds, static_argnames=("rounds",))


@dataclass
class MResult:
    """Outcome of ``learn_mtable``: the table (NumPy), episodes, goal hits, timings."""

    m: np.ndarray
    episodes: int
    goal_hits: int
    seconds: float
    compile_seconds: float

    @property
    def episodes_per_s(self) -> float:
        return self.episodes / self.seconds if self.seconds > 0 else float("nan")

    @property
    def nbytes(self) -> int:
        return int(self.m.nbytes)


def learn_mtable(task, cfg: MConfig, episodes: int, seed: int = 0, m=None) -> MResult:
    """Run ``episodes`` episodes of batched M-learning from the seed (or continue ``m``).

    All rounds run in one compiled call (compiled and timed separately first)."""
    if not isinstance(episodes, int) or isinstance(episodes, bool) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    key = seed_key(seed)  # seeds 2^32 apart do not alias (qlearning.seed_key)
    m = init_mtable(task) if m is None else jnp.asarray(m, jnp.uint32)
    expected = (task.n_cells, task.n_actions, bitset.n_words(task.n_goal))
    if m.shape != expected:
        raise ValueError(f"M-table has shape {m.shape}, the task needs {expected}")
    rounds = -(-episodes // cfg.batch)
    t0 = time.perf_counter()
    compiled = _run_rounds_jit.lower(task, cfg, m, key, 0, episodes, rounds=rounds).compile()
    t1 = time.perf_counter()
    m, hits = compiled(task, cfg, m, key, 0, episodes)
    m.block_until_ready()
    t2 = time.perf_counter()
    return MResult(np.asarray(m), episodes, int(hits), t2 - t1, t1 - t0)


def sequential_mtable(task_np, n_cells: int, n_actions: int, horizon: int, key,
                      episodes: int, n_uniforms: int, batch: int = 1):
    """Plain-Python oracle with Python sets: ``M[s][a]`` is a ``set`` of goal cells.

    ``task_np`` has NumPy/Python methods ``sample(u)``, ``cell(x)``, ``allowed(x)`` (bools)
    and ``step(x, a) -> (x', status, goal_cell)``. Episodes run one after another, every
    update visible at once (``batch = 1``: plain sequential M-learning); ``batch > 1``
    emulates the engine's lockstep rule literally (each decision reads the table as it was,
    then adds every row), for the collision tests. The random numbers come from the same
    per-episode ``episode_randomness`` so that the two can be compared episode for episode.
    """
    m = [[set() for _ in range(n_actions)] for _ in range(n_cells)]
    rand = jax.jit(lambda i: episode_randomness(key, i, n_uniforms, horizon))
    for first in range(0, episodes, batch):
        ids = range(first, min(first + batch, episodes))
        draws = [tuple(np.asarray(r) for r in rand(i)) for i in ids]
        xs = [task_np.sample(d[0]) for d in draws]
        alive = [True] * len(xs)
        for t in range(horizon):
            snapshot = [[set(v) for v in row] for row in m] if batch > 1 else m
            writes = []
            for e, x in enumerate(xs):
                if not alive[e]:
                    continue
                allowed = [a for a in range(n_actions) if task_np.allowed(x)[a]]
                if not allowed:
                    alive[e] = False
                    continue
                u = np.float32(draws[e][1][t])
                k = min(int(u * np.float32(len(allowed))), len(allowed) - 1)
                a = allowed[k]
                s = task_np.cell(x)
                x2, status, g = task_np.step(x, a)
                if status == GOAL:
                    writes.append((s, a, {int(g)}))
                elif status == RUNNING:
                    s2 = task_np.cell(x2)
                    writes.append((s, a, set().union(*snapshot[s2])))
                alive[e] = status == RUNNING
                xs[e] = x2
                if batch == 1:  # sequential: visible to the next decision immediately
                    for s_, a_, row in writes:
                        m[s_][a_] |= row
                    writes = []
            for s_, a_, row in writes:
                m[s_][a_] |= row
    return m


def sets_to_words(m_sets, n_goal: int) -> np.ndarray:
    """Python-set table -> packed words (n_cells, n_actions, n_words) (NumPy)."""
    n_cells, n_actions = len(m_sets), len(m_sets[0])
    bits = np.zeros((n_cells, n_actions, n_goal), bool)
    for s in range(n_cells):
        for a in range(n_actions):
            for g in m_sets[s][a]:
                bits[s, a, g] = True
    return bitset.np_pack(bits)
