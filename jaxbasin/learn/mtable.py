"""Batched M-table learning (thesis §6.1.2, Fig. 6.11; docs/mtables.md).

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

The engine sees a task only through the decision-task contract (``jaxbasin.tasks.contract``,
checked by ``check_task(task, m_engine=True)``): ``start``, ``step``, ``status``, ``cell``,
``allowed`` (None: every action), ``n_goal`` and ``goal_cell`` (the goal cell of a state
whose status is GOAL). It shares its machinery with the Q engine
(``jaxbasin.learn.qlearning``): the slot scheduler (``jaxbasin.learn.slots``: ``batch``
episodes in flight, one decision per step, a slot whose episode ends restarts the next
episode at once; an episode ends when its state leaves RUNNING, has no allowed action, or
after ``horizon`` decisions) and the counter-based random numbers (``jaxbasin.learn.rng``:
the random action of decision t from stream H + t, uniform among the allowed actions by
``pick_allowed``; the start from streams 2H + i), so an episode's numbers do not depend on
the slot, batch or device it runs in.

**Duplicate rule**: all slots read M as it was at the start of the step, then all their
rows are OR-ed in at once (``or_update``). OR is associative, commutative and idempotent,
so colliding writes to one (s, a) give exactly the union of their rows, whatever their
number or order (no averaging is needed, unlike the Q mean rule); the only batch effect is
that an episode does not see what another one learned in the same step. With ``batch = 1``
the engine is plain sequential M-learning, tested against ``sequential_mtable`` (Python
sets), which also emulates the slot rule literally for ``batch > 1``. With ``devices > 1``
the slots are split across devices (``slots.run_steps`` under ``shard_map``): every device
gathers all devices' writes in slot order and applies the same update, so the table is the
one-device table.

Exploration. M-tables record reachability, not value, so any policy that visits every
(s, a) learns the same table in the limit. The engine picks uniformly among the actions the
task allows in the current state; a state with no allowed action ends the episode without an
update.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import GOAL, RUNNING
from jaxbasin.learn import bitset
from jaxbasin.learn.distributed import batch_sharding, replicated, to_global, to_host
from jaxbasin.learn.rng import (
    action_uniform,
    pick_allowed,
    run_keys,
    stream_uniform,
    uniform_action,
)
from jaxbasin.learn.slots import Slots, advance, init_slots, run_steps
from jaxbasin.tasks import check_task

__all__ = ["MConfig", "MResult", "episode_uniforms", "init_mtable", "learn_mtable",
           "m_step", "or_update", "pick_allowed", "sequential_mtable", "sets_to_words"]


#: Revision of the engine's episodes (scheduler and random numbers): 2 = slots and the
#: counter-based streams of ``jaxbasin.learn.rng`` (1: lockstep rounds, ``fold_in`` keys).
#: Part of ``jaxbasin connect``'s cache key.
REVISION = 2


@pytree_dataclass
class MConfig:
    """M-learning parameters: ``horizon`` decisions per episode at most, ``batch`` slots
    (episodes in flight; both static)."""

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


def episode_uniforms(seed, episode, n_uniforms: int, horizon: int):
    """An episode's random numbers as the engine draws them (``jaxbasin.learn.rng``), for
    oracles and baselines that replay it: start uniforms (..., n_uniforms) (streams 2H + i)
    and random-action uniforms (..., horizon) (streams H + t), for episode ids ``episode``
    of any shape and the run's 32-bit stream seed (``rng.run_keys(seed)[1]``)."""
    e = jnp.asarray(episode)[..., None]
    start = stream_uniform(seed, e, 2 * horizon + jnp.arange(n_uniforms))
    action = action_uniform(seed, e, jnp.arange(horizon), horizon)
    return start, action


def or_update(m, flat, rows, write, singleton=None):
    """``M[flat[b]] |= rows[b]`` for every slot b with ``write[b]`` (the duplicate rule:
    exact under collisions). ``m`` is (n_cells, n_actions, W), ``flat`` the rows
    s · n_actions + a. With ``singleton`` (bool (B,)): rows that are one goal cell
    ``singleton_cell`` are OR-ed in by ``bitset.or_scatter_bits``; the others by
    ``bitset.or_scatter`` (skipped when none writes)."""
    shape = m.shape
    flat_m = m.reshape(-1, shape[-1])
    if singleton is None:
        return bitset.or_scatter(flat_m, flat, rows, write).reshape(shape)
    is_one, cell = singleton
    flat_m = bitset.or_scatter_bits(flat_m, flat, cell, write & is_one)
    general = write & ~is_one
    flat_m = jax.lax.cond(jnp.any(general),
                          lambda t: bitset.or_scatter(t, flat, rows, general),
                          lambda t: t, flat_m)
    return flat_m.reshape(shape)


class _StartIf:
    """``task`` whose ``start`` runs only where ``pred`` (an unbatched scalar) holds, zeros
    of its state otherwise: ``slots.advance`` computes the start states of every slot and
    selects the restarted ones, and a step in which no episode restarts (the last ones of a
    run) would pay a whole batch of starts (the multi-surface ball: a batch of flights).
    Not done in ``slots.advance`` for every task: there the cond around the compass
    walker's cheap starts cost the Q engine 2-7 % per round (3 more fusions;
    ``benchmarks/ab.py``, 3 rounds, best 0.98x)."""

    def __init__(self, task, pred):
        self._task, self._pred = task, pred
        self.n_uniforms = task.n_uniforms

    def start(self, u):
        out = jax.eval_shape(self._task.start, u)
        return jax.lax.cond(self._pred, self._task.start,
                            lambda _: jax.tree.map(lambda o: jnp.zeros(o.shape, o.dtype), out),
                            u)


def m_step(task, cfg: MConfig, m, slots: Slots, seed, total_episodes,
           axis_name: str | None = None):
    """One decision of every slot, the OR update, and restarts of the ended slots.

    Returns (m, slots, number of episodes that ended, the goals they reached). Under
    ``shard_map`` with ``axis_name``, ``slots`` are this device's share and ``m`` a full
    replica: the writes of all devices are gathered in slot order and every device applies
    the same update."""
    n_actions = task.n_actions
    st = slots.state
    busy = slots.episode >= 0
    s = jax.vmap(task.cell)(st)
    u = action_uniform(seed, slots.episode, slots.t, cfg.horizon)
    if task.allowed is None:
        a = uniform_action(u, n_actions)
        can_act = jnp.ones(s.shape, bool)
    else:
        a = jax.vmap(pick_allowed)(jax.vmap(task.allowed)(st), u)
        can_act = a >= 0
        a = jnp.maximum(a, 0)
    alive = busy & (jax.vmap(task.status)(st) == RUNNING) & can_act
    st2 = jax.vmap(task.step)(st, a)
    status = jax.vmap(task.status)(st2)
    goal = status == GOAL
    running = status == RUNNING
    g = jax.vmap(task.goal_cell)(st2)
    write = alive & (goal | running)

    def onward_rows(m, st2):  # ∪_a' M(s', a'), read before this step writes anything
        return bitset.union_reduce(m[jax.vmap(task.cell)(st2)], axis=1)

    # Only read where some slot goes on (apart from the rows' select, which would recompute
    # the cells per word read otherwise; jaxbasin.core.fusion).
    onward = jax.lax.cond(jnp.any(write & running), onward_rows,
                          lambda m, _: jnp.zeros((s.shape[0], m.shape[-1]), m.dtype), m, st2)
    flat = s * n_actions + a
    writes = (flat, onward, write, goal, g)
    if axis_name is not None:  # every device applies all devices' writes, in slot order
        writes = tuple(jax.lax.all_gather(w, axis_name, tiled=True) for w in writes)
    flat, onward, write, goal, g = writes
    m = or_update(m, flat, onward, write, singleton=(goal, g))

    ret = slots.ret + (alive & goal).astype(jnp.float32)
    t = slots.t + alive.astype(jnp.int32)
    ended = busy & (~running | (t >= cfg.horizon) | ~can_act)
    restarts = jnp.any(ended) & (slots.next_episode < total_episodes)
    slots, n_ended, goals = advance(_StartIf(task, restarts), cfg.horizon, slots, st2, ret,
                                    t, ended, seed, total_episodes, axis_name)
    return m, slots, n_ended, goals


def _m_chunk(task, cfg, m, slots, seed, total_episodes, steps: int, sharding=None):
    """Up to ``steps`` M-learning steps in one compiled loop (``slots.run_steps``)."""

    def step(m, slots, carry, seed, total, axis_name):
        m, slots, n, g = m_step(task, cfg, m, slots, seed, total, axis_name)
        return m, slots, n, g, carry

    return run_steps(step, lambda *_: None, m, slots, seed, total_episodes, steps, sharding)


_m_chunk_jit = jax.jit(_m_chunk, static_argnames=("steps", "sharding"))
_init_slots_jit = jax.jit(init_slots, static_argnames=("sharding",))


@dataclass
class MResult:
    """Outcome of ``learn_mtable``: the table (NumPy), episodes, goal hits, timings, and the
    learning steps taken (each: one decision of every slot)."""

    m: np.ndarray
    episodes: int
    goal_hits: int
    seconds: float
    compile_seconds: float
    steps: int = 0

    @property
    def episodes_per_s(self) -> float:
        return self.episodes / self.seconds if self.seconds > 0 else float("nan")

    @property
    def nbytes(self) -> int:
        return int(self.m.nbytes)


def learn_mtable(task, cfg: MConfig, episodes: int, seed: int = 0, m=None,
                 devices: int = 1) -> MResult:
    """Run ``episodes`` episodes of batched M-learning from the seed (or continue ``m``).

    The slots start in a compiled call and all steps run in one compiled loop (compiled and
    timed separately first; ``seconds`` is the loop alone). ``devices``: local devices to
    split the slots across (``batch`` must be divisible); the table is the same as with
    one device. The run's episodes follow from ``seed`` (``rng.run_keys``) and ``batch``."""
    if not isinstance(episodes, int) or isinstance(episodes, bool) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    check_task(task, m_engine=True)
    if cfg.batch % devices:
        raise ValueError(f"batch ({cfg.batch}) must be divisible by devices ({devices})")
    _, seed32 = run_keys(seed)
    m = init_mtable(task) if m is None else jnp.asarray(m, jnp.uint32)
    expected = (task.n_cells, task.n_actions, bitset.n_words(task.n_goal))
    if m.shape != expected:
        raise ValueError(f"M-table has shape {m.shape}, the task needs {expected}")
    sharding = batch_sharding(devices)
    if sharding is not None:
        rep = replicated(sharding)
        m, seed32 = to_global(np.asarray(m), rep), to_global(np.asarray(seed32), rep)
    # Every step ends at least one episode per horizon decisions of a full batch.
    steps = (-(-episodes // cfg.batch) + 1) * cfg.horizon
    t0 = time.perf_counter()
    slots = _init_slots_jit(task, cfg, seed32, 0, episodes, sharding)
    compiled = _m_chunk_jit.lower(task, cfg, m, slots, seed32, episodes, steps=steps,
                                  sharding=sharding).compile()
    jax.block_until_ready(slots)
    t1 = time.perf_counter()
    m, slots, _, goals, taken = compiled(task, cfg, m, slots, seed32, episodes)
    m.block_until_ready()
    t2 = time.perf_counter()
    return MResult(to_host(m), int(to_host(slots.finished)),
                   int(round(float(np.sum(to_host(goals))))), t2 - t1, t1 - t0,
                   int(to_host(taken)))


def sequential_mtable(task_np, horizon: int, seed: int, episodes: int, batch: int = 1):
    """Plain-Python oracle with Python sets: ``M[s][a]`` is a ``set`` of goal cells.

    ``task_np`` is a decision task with NumPy/Python methods (``start``, ``step``,
    ``status``, ``cell``, ``allowed`` (None or bools), ``goal_cell``; counts ``n_cells``,
    ``n_actions``, ``n_uniforms``). Episodes run in ``batch`` slots as the engine's
    scheduler runs them (``jaxbasin.learn.slots``): every step each busy slot takes one
    decision, reading the table as it was at the start of the step; then all rows are added;
    ended slots restart the next episodes in slot order. With ``batch = 1`` this is plain
    sequential M-learning. The random numbers are the engine's (``episode_uniforms`` of the
    run seed ``seed``), so the two can be compared episode for episode."""
    n_cells, n_actions, n_u = task_np.n_cells, task_np.n_actions, task_np.n_uniforms
    _, seed32 = run_keys(seed)
    draw = jax.jit(lambda e: episode_uniforms(seed32, e, n_u, horizon))
    m = [[set() for _ in range(n_actions)] for _ in range(n_cells)]

    def begin(e):
        if e >= episodes:
            return None
        u0, ua = (np.asarray(r) for r in draw(e))
        return {"x": task_np.start(u0), "u": ua, "t": 0}

    slots = [begin(e) for e in range(batch)]
    next_episode, finished = batch, 0
    while finished < episodes:
        snapshot = [[set(v) for v in row] for row in m]
        ended = []
        for i, sl in enumerate(slots):
            if sl is None:
                continue
            x = sl["x"]
            mask = [True] * n_actions if task_np.allowed is None else task_np.allowed(x)
            allowed = [a for a in range(n_actions) if mask[a]]
            can_act = bool(allowed)
            if can_act and task_np.status(x) == RUNNING:
                u = np.float32(sl["u"][sl["t"]])
                a = allowed[min(int(u * np.float32(len(allowed))), len(allowed) - 1)]
                s = task_np.cell(x)
                x2 = task_np.step(x, a)
                status = task_np.status(x2)
                if status == GOAL:
                    m[s][a].add(int(task_np.goal_cell(x2)))
                elif status == RUNNING:
                    m[s][a] |= set().union(*snapshot[task_np.cell(x2)])
                sl["x"], sl["t"] = x2, sl["t"] + 1
            if not can_act or task_np.status(sl["x"]) != RUNNING or sl["t"] >= horizon:
                ended.append(i)
        for i in ended:  # restarts in slot order
            slots[i] = begin(next_episode)
            next_episode += 1
        finished += len(ended)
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
