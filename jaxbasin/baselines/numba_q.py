"""The numba Q learner: the batched engine's algorithm compiled by numba, as a speed-minded
numba user would write it (``jaxbasin bench`` measures it beside the JAX engine).

``numba_learn`` runs the same learning as ``jaxbasin.learn.qlearning.learn`` on a setup
whose task is a ``HybridTask`` over a ``jaxbasin.core.grid.Grid``: ``batch`` slots advance
one decision per step; a slot whose episode ends starts the next episode at once, new
episodes handed to the ending slots in slot order (``jaxbasin.learn.slots``); the random
numbers are the engine's counter hashes of (run seed, episode, stream)
(``jaxbasin.learn.rng``), so an episode starts and explores exactly as it does in the
engine; every slot reads the table as it was at the start of the step, and the updates are
the mean of the TD errors colliding on an entry, summed in slot order
(``jaxbasin.learn.updates``, the "scatter" rule). Given the engine's initial tables and
seed, it learns the engine's tables up to float32 rounding of the dynamics (tested in
``tests/test_numba_twin.py``).

How it is written for speed: float32 throughout; the decisions of a step run with
``parallel=True``, ``prange`` over tiles of ``TILE`` live slots (idle slots at the end of
a run are compacted away, so no work is spent on them); inside a tile the system's
``decide`` runs the substep loop over the tile's episodes without branches (the system's
twin, e.g. ``jaxbasin.systems.compass_walker.numba_twin``), so LLVM vectorizes it; table
reads, argmax, cells and TD errors are in the same parallel loop; the update is a
sequential loop in slot order (as ``np.add.at`` sums); sin and cos are ``sincos32``, the
Cody–Waite reduction and Cephes polynomials of ``jaxbasin.core.fastmath``, in the same
operation order.

The generic part is here; a system brings a ``NumbaTwin`` (its ``decide`` and ``start``
kernels and their parameters). numba is an optional dependency (the ``speed`` extra):
``have_numba`` says whether it is installed, and this module imports it only when a
learner is built (``numba_learner``).
"""

from __future__ import annotations

import importlib.util
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from jaxbasin.baselines.problem import F32, problem_from_setup

#: Live slots per parallel tile.
TILE = 256

#: numba's fastmath flags for the kernels: every fast-math flag except ``reassoc``.
#: Reassociation would fold the Cody–Waite reduction's ``(x - k·p1) - k·p2`` into
#: ``x - k·(p1 + p2)`` and lose its point; without it the arithmetic is the order written,
#: as in XLA's float32 code.
FASTMATH = {"nnan", "ninf", "nsz", "arcp", "contract", "afn"}


def have_numba() -> bool:
    """Whether numba (an optional dependency, the ``speed`` extra) is installed."""
    return importlib.util.find_spec("numba") is not None


@dataclass(frozen=True)
class NumbaTwin:
    """A system's dynamics as numba kernels (written in its package, e.g.
    ``jaxbasin.systems.compass_walker.numba_twin``), float32, for ``numba_learn``.

    decide(x (d, n), u (n,), status (n,) int32, h, substeps, params): one decision of
      ``substeps`` RK4 steps of size ``h`` for the n states ``x`` (updated in place) under
      controls ``u``; writes each episode's status (RUNNING, GOAL, FAIL) into ``status``;
    start(z (k,), x (d,), params): the start box's point z as a state (written into x);
    params: (p,) float32, the system's parameters as both kernels read them;
    n_state: d.
    """

    decide: Callable
    start: Callable
    params: np.ndarray
    n_state: int


_LEARNERS: dict = {}


_SINCOS = {}


def numba_sincos():
    """``sincos32(x) -> (sin x, cos x)``, a numba function (inlined where called) of float32
    x: ``jaxbasin.core.fastmath.sincos`` in the same operation order (Cody–Waite reduction
    with π/2 in three parts, Cephes ``sinf``/``cosf`` polynomials, quadrant by selects), so
    a substep loop calling it has no branch and vectorizes."""
    if "f" in _SINCOS:
        return _SINCOS["f"]
    import numba

    from jaxbasin.core.fastmath import CONSTANTS

    two_over_pi = F32(CONSTANTS["two_over_pi"])
    p1, p2, p3 = (F32(v) for v in CONSTANTS["pio2"])
    s1, s2, s3 = (F32(v) for v in CONSTANTS["sin"])
    c1, c2, c3 = (F32(v) for v in CONSTANTS["cos"])
    one, half = F32(1.0), F32(0.5)

    @numba.njit(fastmath=FASTMATH)
    def sincos32(x):
        k = np.rint(x * two_over_pi)
        r = ((x - k * p1) - k * p2) - k * p3
        z = r * r
        s = r + r * z * (s1 + z * (s2 + z * s3))
        c = one - half * z + z * z * (c1 + z * (c2 + z * c3))
        q = np.int32(k) & 3
        swap = (q & 1) == 1
        sin_x = c if swap else s
        cos_x = s if swap else c
        sin_x = -sin_x if (q & 2) == 2 else sin_x
        cos_x = -cos_x if ((q + 1) & 2) == 2 else cos_x
        return sin_x, cos_x

    _SINCOS["f"] = sincos32
    return sincos32


def _build(twin: NumbaTwin):
    """The compiled step and update functions for ``twin`` (compiled once per twin)."""
    import numba

    decide, start = twin.decide, twin.start
    d = twin.n_state
    njit = numba.njit
    inv24 = F32(1.0 / (1 << 24))

    mask = np.uint64(0xFFFFFFFF)

    @njit(inline="always")
    def mix32(x):
        # lowbias32 on uint64 holding 32 bits (numba widens integer products)
        x = x ^ (x >> np.uint64(16))
        x = (x * np.uint64(0x7FEB352D)) & mask
        x = x ^ (x >> np.uint64(15))
        x = (x * np.uint64(0x846CA68B)) & mask
        return x ^ (x >> np.uint64(16))

    @njit(inline="always")
    def uniform(seed, episode, stream):
        # jaxbasin.learn.rng.stream_uniform
        e = np.uint64(episode) & mask
        h = (mix32(np.uint64(seed) ^ mix32((e * np.uint64(0x9E3779B9)) & mask))
             + (np.uint64(stream) & mask)) & mask
        return F32(mix32(h) >> np.uint64(8)) * inv24

    @njit(fastmath=FASTMATH)
    def cell(x, j, edges, n_edges, shape):
        # jaxbasin.core.grid.Grid.cell_index: per axis, the interior edges at or below x
        flat = 0
        for i in range(x.shape[0]):
            k = 0
            v = x[i, j]
            for e in range(n_edges[i]):
                k += v >= edges[i, e]
            flat = flat * shape[i] + k
        return flat

    @njit(parallel=True, fastmath=FASTMATH)
    def step(q, x, s, episode, t, live, n_live, actions, seed, horizon, explore, gamma,
             reward, reward_tables, edges, n_edges, shape, h, substeps, params, flat_out,
             delta_out, stopped_out):
        n_tables, _, n_actions = q.shape
        n_tiles = (n_live + TILE - 1) // TILE
        for tile in numba.prange(n_tiles):
            lo = tile * TILE
            n = min(TILE, n_live - lo)
            xt = np.empty((d, n), np.float32)
            ut = np.empty(n, np.float32)
            at = np.empty(n, np.int32)
            status = np.empty(n, np.int32)
            for j in range(n):
                slot = live[lo + j]
                for i in range(d):
                    xt[i, j] = x[i, slot]
                ep, tt = episode[slot], t[slot]
                row = s[slot]
                best, a = q[0, row, 0], 0
                for b in range(1, n_actions):
                    v = q[0, row, b]
                    if v > best:
                        best, a = v, b
                if uniform(seed, ep, tt) < explore:
                    a = min(np.int32(uniform(seed, ep, horizon + tt) * F32(n_actions)),
                            n_actions - 1)
                at[j] = a
                ut[j] = actions[a]
            decide(xt, ut, status, h, substeps, params)
            for j in range(n):
                slot = live[lo + j]
                for i in range(d):
                    x[i, slot] = xt[i, j]
                s2 = cell(xt, j, edges, n_edges, shape)
                stop = status[j] != 0
                flat = s[slot] * n_actions + at[j]
                for k in range(n_tables):
                    r = reward if reward_tables[k, status[j]] else F32(0.0)
                    q_next = q[k, s2, 0]
                    for b in range(1, n_actions):
                        q_next = max(q_next, q[k, s2, b])
                    target = r + gamma * (F32(0.0) if stop else q_next)
                    delta_out[k, lo + j] = target - q[k, s[slot], at[j]]
                flat_out[lo + j] = flat
                stopped_out[lo + j] = stop
                s[slot] = s2

    @njit
    def update(q, flat, delta, n, alpha, counts):
        # the mean of the TD errors colliding on an entry, summed in slot order
        n_tables = q.shape[0]
        qf = q.reshape(n_tables, -1)
        for j in range(n):
            counts[flat[j]] += F32(1.0)
        for j in range(n):
            c = counts[flat[j]]
            for k in range(n_tables):
                qf[k, flat[j]] += alpha * delta[k, j] / c
        for j in range(n):
            counts[flat[j]] = F32(0.0)

    @njit
    def advance(x, s, episode, t, live, n_live, stopped, next_episode, total, horizon, seed,
                low, high, edges, n_edges, shape, params):
        # jaxbasin.learn.slots.advance: ended slots take the next episodes in slot order;
        # returns (next_episode, episodes ended, live slots)
        k = low.shape[0]
        z = np.empty(k, np.float32)
        xs = np.empty((d, 1), np.float32)
        ended = 0
        m = 0
        for j in range(n_live):
            slot = live[j]
            t[slot] += 1
            if stopped[j] or t[slot] >= horizon:
                ended += 1
                new = next_episode
                next_episode += 1
                if new < total:
                    episode[slot] = new
                    t[slot] = 0
                    for i in range(k):
                        z[i] = low[i] + uniform(seed, new, 2 * horizon + i) * (high[i] - low[i])
                    start(z, xs[:, 0], params)
                    for i in range(d):
                        x[i, slot] = xs[i, 0]
                    s[slot] = cell(xs, 0, edges, n_edges, shape)
                else:
                    episode[slot] = -1
                    continue
            live[m] = slot
            m += 1
        return next_episode, ended, m

    return step, update, advance, uniform, cell


def numba_learner(twin: NumbaTwin):
    """The kernels (step, update, advance, uniform, cell) of ``twin``'s ``decide`` and
    ``start``: built once per process (numba compiles each on its first call)."""
    key = (twin.decide, twin.start, twin.n_state)
    if key not in _LEARNERS:
        _LEARNERS[key] = _build(twin)
    return _LEARNERS[key]


def numba_learn(setup, twin: NumbaTwin, episodes: int, batch: int | None = None,
                seed: int = 0, q=None, stream_seed: int | None = None) -> dict:
    """Batched Q-learning on the setup's problem with the numba kernels of ``twin`` (module
    docstring).

    Args:
      setup: a ``jaxbasin.problems.setup.Setup`` (a ``HybridTask`` with a box sampler).
      twin: the system's ``NumbaTwin``.
      episodes: episodes to learn.
      batch: slots (default the setup's).
      seed: the initial tables' seed (NumPy) when ``q`` is not given, and the stream seed
        when ``stream_seed`` is not given.
      q: initial tables (T, S, A) float32 (e.g. the engine's ``init_tables``), copied.
      stream_seed: the 32-bit seed of the counter hashes (the engine's ``run_keys(seed)[1]``
        to draw the engine's random numbers).

    Returns a dict with ``q``, ``episodes``, ``seconds`` (the learning loop only),
    ``episodes_per_s``, ``decisions`` (slot-decisions simulated), ``steps`` and ``batch``.
    """
    if not isinstance(episodes, int) or isinstance(episodes, bool) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    step, update, advance, _, cell = numba_learner(twin)
    prob = problem_from_setup(setup)
    batch = int(batch or setup.cfg.batch)
    n_tables, n_actions = len(prob.reward_schemes), prob.n_actions
    if q is None:
        rng = np.random.default_rng(seed)
        q = rng.random((n_tables, prob.n_cells, n_actions), dtype=F32) * F32(prob.init_max)
    q = np.array(q, F32, copy=True)
    seed32 = np.uint32((seed if stream_seed is None else stream_seed) & 0xFFFFFFFF)
    n_edges = np.asarray([len(e) for e in prob.inner_edges], np.int64)
    edges = np.zeros((len(n_edges), max(1, int(n_edges.max()))), F32)
    for i, e in enumerate(prob.inner_edges):
        edges[i, :len(e)] = e
    shape = np.asarray(prob.shape, np.int64)
    statuses = 8  # status codes are small non-negative ints (jaxbasin.core.system)
    reward_tables = np.zeros((n_tables, statuses), np.bool_)
    for k, scheme in enumerate(prob.reward_schemes):
        reward_tables[k, list(scheme)] = True
    h = F32(prob.interval) / F32(prob.substeps)
    d = twin.n_state
    x = np.zeros((d, batch), F32)
    s = np.zeros(batch, np.int64)
    episode = np.full(batch, -1, np.int64)
    t = np.zeros(batch, np.int64)
    live = np.arange(batch, dtype=np.int64)
    # slots 0 .. batch-1 start episodes 0 .. batch-1 (those below the total): the first
    # ``advance`` call restarts them all
    stopped = np.zeros(batch, np.bool_)
    counts = np.zeros(prob.n_cells * n_actions, F32)
    flat = np.zeros(batch, np.int64)
    delta = np.zeros((n_tables, batch), F32)
    low, high = prob.sampler_low.astype(F32), prob.sampler_high.astype(F32)
    args = (edges, n_edges, shape, twin.params)
    t[:] = prob.horizon - 1  # advance() adds one and ends them
    next_episode, _, n_live = advance(x, s, episode, t, live, batch, stopped, 0, episodes,
                                      prob.horizon, seed32, low, high, *args)
    done, decisions, steps = 0, 0, 0
    t0 = time.perf_counter()
    while done < episodes:
        step(q, x, s, episode, t, live, n_live, prob.actions, seed32, prob.horizon,
             F32(prob.explore), F32(prob.gamma), F32(prob.reward), reward_tables, edges,
             n_edges, shape, h, prob.substeps, twin.params, flat, delta, stopped)
        update(q, flat, delta, n_live, F32(prob.alpha), counts)
        decisions += n_live
        steps += 1
        next_episode, ended, n_live = advance(x, s, episode, t, live, n_live, stopped,
                                              next_episode, episodes, prob.horizon, seed32,
                                              low, high, *args)
        done += ended
    seconds = time.perf_counter() - t0
    return {"q": q, "episodes": done, "seconds": seconds, "episodes_per_s": done / seconds,
            "decisions": decisions, "steps": steps, "batch": batch}
