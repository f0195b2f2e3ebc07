"""Batched tabular Q-learning with the reward restriction (thesis §4.3, §5.1; docs/learning.md).

Q-learning (eq. 4.2) with epsilon-greedy action selection (eq. 4.3) on the cells of a
decision task (``jaxbasin.tasks``):

    Q(s, a) <- Q(s, a) + α [r + γ max_a' Q(s', a') - Q(s, a)]

Tables start with random values in [0, init_max) and only transitions into the goal earn a
reward r > eps >= init_max (Def. 5.1). Then every value above ``eps`` is owed to a reward,
and the basin estimate is B = {s : max_a Q(s, a) > eps} (Conjecture 5.1,
``jaxbasin.basins.basin_from_q``). With discount γ < 1 a reward k decisions away is worth
γ^k r; the configuration (``jaxbasin.learn.config.QConfig``) refuses settings where a reward
one horizon away would fall below ``eps``.

The engine sees a task only through the contract: ``start``, ``step``, ``status``, ``cell``,
``allowed`` (None: every action) and optionally ``seed_action``. Its parts live in their own
modules: the slot scheduler (``jaxbasin.learn.slots``: ``batch`` episodes in flight, an ended
slot restarts at once), the random numbers (``jaxbasin.learn.rng``: a counter hash of run
seed, episode id and stream), the update and its duplicate rule (``jaxbasin.learn.updates``:
the mean of colliding TD errors, summed in slot order; with ``batch = 1`` exactly sequential
Q-learning, tested against ``jaxbasin.learn.sequential``), the device split
(``jaxbasin.learn.distributed``) and the resumable state (``jaxbasin.learn.resume``). This
module holds one learning step and the host driver ``learn``.

Several tables (one per reward scheme, §5.1.1) can learn from the same transitions: table k
is rewarded when the episode ends with a status in ``reward_schemes[k]`` (e.g. one table for
the goal, one for the sink); actions are chosen greedily on table 0. Heuristic seeding
(§5.1.1: learning is slow until the goal is first found): the first ``seed_episodes`` episodes
follow ``task.seed_action`` instead of epsilon-greedy.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.fusion import apart
from jaxbasin.core.system import RUNNING
from jaxbasin.learn.config import QConfig
from jaxbasin.learn.distributed import batch_sharding, replicated, to_global, to_host
from jaxbasin.learn.resume import LearnState
from jaxbasin.learn.rng import (
    action_uniform,
    explore_uniform,
    pick_allowed,
    run_keys,
    uniform_action,
)
from jaxbasin.learn.slots import Slots, advance, init_slots, run_steps
from jaxbasin.learn.updates import (
    IN_BOUNDS,
    Tally,
    apply_updates_scatter,
    apply_updates_sorted,
    empty_tally,
    rewards_for,
)
from jaxbasin.tasks.contract import check_task


def init_tables(key, cfg: QConfig, n_cells: int, n_actions: int):
    """Random initial tables, shape (n_tables, n_cells, n_actions), uniform [0, init_max)."""
    shape = (cfg.n_tables, n_cells, n_actions)
    return jax.random.uniform(key, shape, jnp.float32, 0.0, cfg.init_max)


def choose_actions(task, cfg: QConfig, q0, state, episode, t, seed):
    """Epsilon-greedy actions (B,) int32 on table ``q0`` (S, A) for the batched ``state`` of
    episodes ``episode`` at decisions ``t``, and (B,) bool: the state has an allowed action.

    Greedy and random choices are among ``task.allowed(state)`` (all actions when the task
    has ``allowed = None``); the first ``cfg.seed_episodes`` episodes follow
    ``task.seed_action`` where the task has one."""
    n_actions = task.n_actions
    s = jax.vmap(task.cell)(state)
    values = q0.at[s].get(mode=IN_BOUNDS)
    u_action = action_uniform(seed, episode, t, cfg.horizon)
    if task.allowed is None:
        greedy = jnp.argmax(values, axis=-1).astype(jnp.int32)
        random_action = uniform_action(u_action, n_actions)
        can_act = jnp.ones(s.shape, bool)
    else:
        mask = jax.vmap(task.allowed)(state)
        greedy = jnp.argmax(jnp.where(mask, values, -jnp.inf), axis=-1).astype(jnp.int32)
        random_action = jax.vmap(pick_allowed)(mask, u_action)
        can_act = jnp.any(mask, axis=-1)
    explore = explore_uniform(seed, episode, t) < cfg.explore
    a = jnp.where(explore, random_action, greedy)
    seed_action = getattr(task, "seed_action", None)
    if seed_action is not None and cfg.seed_episodes > 0:
        a = jnp.where(episode < cfg.seed_episodes, jax.vmap(seed_action)(state).astype(jnp.int32),
                      a)
    return jnp.maximum(a, 0), s, can_act


def learn_step(task, cfg: QConfig, q, slots: Slots, seed, total_episodes,
               axis_name: str | None = None, tally: Tally | None = None):
    """One decision of every slot, the table update, and restarts of the ended slots.

    Returns (q, slots, number of episodes that ended, sum of their returns, tally): pass
    ``tally`` back into the next step (the scatter rule's count array, see ``Tally``; None
    starts a fresh one, and it is None for the sorted rule).

    Under ``shard_map`` with ``axis_name``, ``slots`` are this device's share (device d
    holds slots d·B/D .. (d+1)·B/D - 1) and ``q`` a full replica: the writes of all devices
    are gathered in slot order and every device applies the same update, and new episodes are
    numbered by a prefix sum across devices, so the run is the one-device run exactly."""
    n_actions = task.n_actions
    st = slots.state
    busy = slots.episode >= 0
    a, s, can_act = choose_actions(task, cfg, q[0], st, slots.episode, slots.t, seed)
    alive = busy & (jax.vmap(task.status)(st) == RUNNING) & can_act
    st2 = jax.vmap(task.step)(st, a)
    # Apart from the gather below, which recomputed it per table value read (jaxbasin.core.fusion).
    s2 = apart(jnp.any(alive), jax.vmap(task.cell), st2, skip=True)
    status = jax.vmap(task.status)(st2)
    stopped = status != RUNNING
    r = rewards_for(cfg, status)
    q_next = jnp.max(q.at[:, s2].get(mode=IN_BOUNDS), axis=-1)
    target = r + cfg.gamma * jnp.where(stopped, 0.0, q_next)
    delta = target - q.at[:, s, a].get(mode=IN_BOUNDS)
    flat = s * n_actions + a
    writes = (flat, delta, alive)
    if axis_name is not None:  # every device applies all devices' writes, in slot order
        gather = lambda x, axis=0: jax.lax.all_gather(x, axis_name, axis=axis, tiled=True)  # noqa: E731
        writes = (gather(flat), gather(delta, 1), gather(alive))
    if cfg.update_rule == "scatter":
        tally = empty_tally(q, writes[0]) if tally is None else tally
        q, tally = apply_updates_scatter(q, *writes, cfg.alpha, tally)
    else:
        q = apply_updates_sorted(q, *writes, cfg.alpha)

    ret = slots.ret + jnp.where(alive, r[0], 0.0)
    t = slots.t + alive.astype(jnp.int32)
    ended = busy & (stopped | (t >= cfg.horizon) | ~can_act)
    slots, n_ended, ended_return = advance(task, cfg.horizon, slots, st2, ret, t, ended, seed,
                                           total_episodes, axis_name)
    return q, slots, n_ended, ended_return, tally


def _q_chunk(task, cfg, q, slots, seed, total_episodes, steps: int, sharding=None):
    """Up to ``steps`` learning steps in one compiled loop (``slots.run_steps``)."""

    def step(q, slots, tally, seed, total, axis_name):
        return learn_step(task, cfg, q, slots, seed, total, axis_name, tally)

    def init_carry(q, slots, devices):
        if cfg.update_rule != "scatter":
            return None
        return empty_tally(q, jnp.zeros((slots.episode.shape[0] * devices,), jnp.int32))

    return run_steps(step, init_carry, q, slots, seed, total_episodes, steps, sharding)


# Not donating q: an interrupted call then leaves the previous chunk's tables intact.
_q_chunk_jit = jax.jit(_q_chunk, static_argnames=("steps", "sharding"))
_init_slots_jit = jax.jit(init_slots, static_argnames=("sharding",))


def basin_size(q, eps) -> int:
    """Cells with max_a Q > eps in table 0."""
    return int(jnp.sum(jnp.max(q[0], axis=-1) > eps))


@dataclass
class LearnResult:
    """Outcome of ``learn``: tables, learning curve (mean return per ``batch`` consecutive
    finished episodes), timings, and the state to resume from."""

    q: np.ndarray
    curve: np.ndarray
    episodes: int
    seconds: float
    compile_seconds: float
    interrupted: bool = False
    state: LearnState | None = None
    steps: int = 0  # learning steps taken in this call (each: one decision of every slot)
    episodes_this_call: int = 0  # episodes finished in this call (less than ``episodes`` when
    # resumed)

    @property
    def episodes_per_s(self) -> float:
        """Episodes finished per second of learning in this call."""
        return self.episodes_this_call / self.seconds if self.seconds > 0 else float("nan")


def _bin_curve(counts, sums, batch: int) -> np.ndarray:
    """Mean return per ``batch`` consecutive finished episodes (the last bin may be short)."""
    ends = np.cumsum(counts)
    total = int(ends[-1]) if len(ends) else 0
    if total == 0:
        return np.zeros(0, np.float32)
    cum = np.concatenate([[0.0], np.cumsum(sums, dtype=np.float64)])
    edges = np.append(np.arange(batch, total, batch), total)
    # Episodes ending in the same step share that step's mean return.
    step_of = np.searchsorted(ends, edges, side="left")
    before = np.concatenate([[0], ends])[step_of]
    frac = (edges - before) / np.maximum(np.asarray(counts)[step_of], 1)
    at_edges = cum[step_of] + frac * np.asarray(sums)[step_of]
    return (np.diff(np.concatenate([[0.0], at_edges])) / np.diff(np.concatenate([[0], edges]))
            ).astype(np.float32)


def learn(task, cfg: QConfig, episodes: int, seed: int = 0, state: LearnState | None = None,
          steps_per_chunk: int | None = None, on_chunk: Callable | None = None,
          devices: int = 1) -> LearnResult:
    """Run ``episodes`` episodes of batched Q-learning.

    Args:
      task, cfg: what and how to learn.
      episodes: total episodes of the run.
      seed: the run's seed; tables and episodes follow from it (and ``cfg.batch``) alone.
      state: ``LearnResult.state`` of an earlier, interrupted call with the same arguments,
        to continue it (resume); the result is the same as an uninterrupted run.
      steps_per_chunk: decisions per compiled call (progress and checkpoints come between).
      on_chunk: ``on_chunk(q, episodes_done, seconds, state)`` after each chunk, e.g. a
        progress bar or a checkpoint writer (``state`` as in ``LearnResult.state``).
      devices: local devices to split the slots across (``batch`` must be divisible);
        the tables are the same as with one device.

    On KeyboardInterrupt the result of the last finished chunk is returned with
    ``interrupted=True``; pass its ``state`` back to continue.

    Example::

        task = HybridTask(CubicLinear(controls=(0.0,)), uniform_grid([-2, -2], [2, 2], [40, 40]),
                    BoxSampler(jnp.array([-2., -2.]), jnp.array([2., 2.])))
        result = learn(task, QConfig(batch=1024, horizon=20), 50_000)
    """
    if not isinstance(episodes, int) or isinstance(episodes, bool) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    check_task(task)  # the contract at the engine's boundary, as the M engine does
    key_init, seed32 = run_keys(seed)
    sharding = batch_sharding(devices)
    if cfg.batch % devices:
        raise ValueError(f"batch ({cfg.batch}) must be divisible by devices ({devices})")
    if steps_per_chunk is None:  # about 2^21 slot-decisions per compiled call
        steps_per_chunk = max(16, min(4096, (1 << 21) // cfg.batch))
    expected = (cfg.n_tables, task.n_cells, task.n_actions)
    if state is not None:
        q = jnp.asarray(state.q, jnp.float32)
        slots = jax.tree.map(jnp.asarray, state.slots)
        counts, sums = list(state.counts), list(state.sums)
        if int(state.episodes) != episodes:
            raise ValueError(f"the state to resume belongs to a run of {state.episodes} "
                             f"episodes, not {episodes}")
    else:
        q = init_tables(key_init, cfg, task.grid.n_cells, task.n_actions)
        slots = None
        counts, sums = [], []
    if q.shape != expected:
        raise ValueError(f"tables have shape {q.shape}, the task needs {expected}")
    if sharding is not None:
        rep = replicated(sharding)
        q = to_global(q, rep)
        seed32 = to_global(seed32, rep)
    seconds, compile_seconds = 0.0, 0.0
    if slots is None:
        t0 = time.perf_counter()
        slots = _init_slots_jit(task, cfg, seed32, 0, episodes, sharding)
        compile_seconds += time.perf_counter() - t0
    elif sharding is not None:
        slots = jax.tree.map(lambda x: to_global(x, sharding if np.ndim(x) else rep),
                             slots)
    t0 = time.perf_counter()
    if int(to_host(slots.finished)) < episodes:  # a finished run resumed: nothing to compile
        compiled = _q_chunk_jit.lower(task, cfg, q, slots, seed32, episodes,
                                      steps=steps_per_chunk, sharding=sharding).compile()
    compile_seconds += time.perf_counter() - t0

    def snapshot(q, slots):
        return LearnState(to_host(q), jax.tree.map(to_host, slots),
                          np.asarray(counts, np.int64), np.asarray(sums, np.float64), episodes)

    interrupted = False
    steps = 0
    done = done_at_start = int(to_host(slots.finished))
    try:
        while done < episodes:
            t0 = time.perf_counter()
            q_new, slots_new, n, g, taken = compiled(task, cfg, q, slots, seed32, episodes)
            q_new.block_until_ready()
            seconds += time.perf_counter() - t0
            q, slots = q_new, slots_new
            steps += int(to_host(taken))
            n, g = to_host(n), to_host(g)
            counts.extend(n.tolist())
            sums.extend(g.tolist())
            done = int(to_host(slots.finished))
            if on_chunk is not None:
                on_chunk(q, done, seconds, snapshot(q, slots))
    except KeyboardInterrupt:
        interrupted = True
    return LearnResult(
        q=to_host(q),
        curve=_bin_curve(np.asarray(counts, np.int64), np.asarray(sums, np.float64),
                         cfg.batch),
        episodes=done,
        seconds=seconds,
        compile_seconds=compile_seconds,
        interrupted=interrupted,
        state=snapshot(q, slots),
        steps=steps,
        episodes_this_call=done - done_at_start,
    )
