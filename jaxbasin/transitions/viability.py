"""Viability kernels from a batched transition map of grid points (docs/viability.md), with
the conventions of vibly (Heim & Spröwitz, "Beyond basins of attraction: quantifying
robustness of natural dynamics", IEEE T-RO 2019) and our own.

The question is the thesis's (ch. 1; §5.1, the basin of a goal; §6.3, balance as avoiding
every fall state: from which states can a controlled system keep going?) asked the way
vibly asks it: a state is *viable* if some action keeps the system
out of the failure set for ever. vibly answers it by brute force on a tensor grid:

1. the **transition map** (``grid_map``): every pair (state grid point s_i, action grid
   point a_j) is simulated once to its successor s' (``s_next``) or to a failure (``Q_F``);
   one batched, jit-compiled evaluation here, one ``solve_ivp`` per pair in vibly;
2. the successor's **bin** (``successor_bins``): per axis the number of grid points at or
   below s' (``np.digitize``'s convention: bin b lies between points b - 1 and b; bin 0 is
   below the first point, bin n beyond the last), flattened over the (n_k + 1)-per-axis bin
   shape into ``Q_map`` (0 for failed pairs);
3. the **bracketing points** of a bin (``bracket_points``): its 2^d enclosing grid points,
   those outside the grid dropped, so an edge bin is judged by the points it has (vibly's
   clamped edge bins). With the **exact-hit** rule (vibly's ``check_grid``), a successor
   that equals a grid point on every axis is judged by that point alone;
4. the **viable set** Q_V and the **kernel** S_V (``viability_kernel``): from the starting
   set (``start``: "not_failed" = ~Q_F; "nonzero_bin" = ``Q_map != 0``, what vibly's
   ``compute_QV(Q_map, grids)`` starts from when given no Q_V, as its SLIP demo does),
   repeatedly remove every pair whose bracketing points are not all in S_V = {s : some
   (s, a) in Q_V}, until S_V stops changing. That is the greatest fixed point inside the
   starting set (vibly's sweep is Jacobi in S_V, so the order of removal does not matter);
5. the **measure** S_M (``ViabilityKernel.measure``): the fraction of a state's actions
   that are viable, vibly's ``project_Q2S(Q_V, grids, np.mean)``.

Where our conventions differ, they are options (``Conventions``): ``outside="fail"``
treats a successor beyond the grid's range as not viable (our pessimistic tables' default,
``jaxbasin.transitions.reach``: the grid says nothing about what lies beyond it), where
vibly judges an edge bin by its one in-range point (``outside="clamp"``); ``bins="nearest"``
judges a successor by its nearest grid point alone (vibly's ``bin_mode="nearest"``, and
what a cell read-out does: one cell per point) instead of all enclosing points. Neither
vibly's grid-point kernel nor these are bounds on the true kernel: they classify grid
points by one simulation each. Cell tables (``jaxbasin.transitions.table``) sample whole
cells and bracket it (``viable_cells``: optimistic and pessimistic greatest fixed points).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.transitions.table import N_CODES, TransitionTable

START_SETS = ("not_failed", "nonzero_bin")
BIN_RULES = ("bracket", "nearest")
OUTSIDE_RULES = ("clamp", "fail")


@dataclass(frozen=True)
class Conventions:
    """How successors are read against the grid (module docstring).

    ``bins``: "bracket" (every enclosing grid point must be viable; vibly's default) or
    "nearest" (the nearest grid point); ``outside``: "clamp" (an edge bin is judged by the
    grid points it has; vibly) or "fail" (a successor beyond the grid is not viable; ours);
    ``exact_hit``: a successor equal to a grid point on every axis is judged by that point
    alone (vibly's ``check_grid``, on in its hovership demo); ``start``: the starting set,
    "not_failed" (~Q_F) or "nonzero_bin" (``Q_map != 0``: vibly's ``compute_QV`` without a
    Q_V, as in its SLIP demo; it also drops successors in bin 0, below the first point)."""

    bins: str = "bracket"
    outside: str = "clamp"
    exact_hit: bool = False
    start: str = "not_failed"

    def __post_init__(self):
        for name, value, allowed in (("bins", self.bins, BIN_RULES),
                                     ("outside", self.outside, OUTSIDE_RULES),
                                     ("start", self.start, START_SETS)):
            if value not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {value!r}")

    def as_dict(self) -> dict:
        return {"bins": self.bins, "outside": self.outside, "exact_hit": self.exact_hit,
                "start": self.start}


#: vibly's conventions (its ``compute_Q_map`` / ``compute_QV`` defaults).
VIBLY = Conventions()


def check_grids(grids: Sequence, name: str) -> tuple[np.ndarray, ...]:
    """The axes of a tensor grid as float64 arrays: ``grids`` is a sequence of 1-D strictly
    increasing finite arrays (vibly's ``grids["states"]`` / ``grids["actions"]``);
    ValueError naming ``name`` otherwise."""
    if isinstance(grids, np.ndarray) and grids.ndim == 1:
        grids = (grids,)
    out = []
    for i, g in enumerate(grids):
        g = np.asarray(g, np.float64)
        if g.ndim != 1 or g.size < 1 or not np.all(np.isfinite(g)) or \
                (g.size > 1 and not np.all(np.diff(g) > 0)):
            raise ValueError(f"{name}[{i}] must be a non-empty, finite, strictly increasing "
                             f"1-D array, got shape {g.shape}")
        out.append(g)
    if not out:
        raise ValueError(f"{name} needs at least one axis")
    return tuple(out)


def grid_points(grids: Sequence[np.ndarray]) -> np.ndarray:
    """All points (prod n_k, d) of a tensor grid in C order (vibly's ``it.product``)."""
    mesh = np.meshgrid(*grids, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=-1)


@dataclass(frozen=True)
class GridMap:
    """The transition map of every (state, action) grid pair.

    ``states``, ``actions``: the grid axes (tuples of 1-D float64 arrays); ``s_next``
    (*S_shape, *A_shape, d) float64: the raw successor state (for failed pairs whatever
    the map returned there); ``failed`` (*S_shape, *A_shape) bool (vibly's ``Q_F``);
    ``compile_s``: compiling the batched map, ``map_s``: evaluating it (compilation
    excluded), ``transitions_per_s`` = pairs / ``map_s``."""

    states: tuple
    actions: tuple
    s_next: np.ndarray
    failed: np.ndarray
    compile_s: float = 0.0
    map_s: float = 0.0
    info: dict = field(default_factory=dict)

    @property
    def s_shape(self) -> tuple[int, ...]:
        return tuple(g.size for g in self.states)

    @property
    def a_shape(self) -> tuple[int, ...]:
        return tuple(g.size for g in self.actions)

    @property
    def pairs(self) -> int:
        return math.prod(self.s_shape) * math.prod(self.a_shape)

    @property
    def transitions_per_s(self) -> float:
        return self.pairs / self.map_s if self.map_s > 0 else float("inf")


def grid_map(transition: Callable, states: Sequence, actions: Sequence, *,
             float64: bool = True, chunk: int = 1 << 16) -> GridMap:
    """Evaluate ``transition(s, a) -> (s_next, failed)`` at every grid pair, batched.

    ``transition`` is a pure JAX function of one state point ``s`` (d,) and one action
    point ``a`` (m,), returning the successor (d,) and a bool (): the system's one-step
    map (for vibly's models an apex-to-apex step or one control interval). It is vmapped
    over chunks of ``chunk`` pairs (one compiled shape, the last chunk padded) and compiled
    once before timing (and kept for later calls with the same sizes), so ``map_s``
    excludes compilation (``compile_s``). ``float64``:
    evaluate in double precision (``jax.enable_x64``), as vibly's scipy does; the bins of
    a successor that lands within float32's rounding of a grid point would otherwise
    depend on the precision. Pairs in C order over (states..., actions...)."""
    states = check_grids(states, "states")
    actions = check_grids(actions, "actions")
    s_next, failed, compile_s, map_s, c = pairs_map(transition, grid_points(states),
                                                    grid_points(actions), float64=float64,
                                                    chunk=chunk)
    shape = tuple(g.size for g in states) + tuple(g.size for g in actions)
    return GridMap(states, actions, s_next.reshape(shape + (len(states),)),
                   failed.reshape(shape), compile_s, map_s, {"float64": float64, "chunk": c})


def pairs_map(transition: Callable, s_pts: np.ndarray, a_pts: np.ndarray, *,
              float64: bool = True, chunk: int = 1 << 16):
    """``transition`` at every pair of state points ``s_pts`` (P, d) and action points
    ``a_pts`` (Q, m), batched as in ``grid_map``. Returns (s_next (P·Q, d) float64, failed
    (P·Q,) bool, compile_s, map_s, chunk); pair p·Q + q is (s_pts[p], a_pts[q])."""
    if not isinstance(chunk, int) or chunk < 1:
        raise ValueError(f"chunk must be a positive integer, got {chunk!r}")
    n_s, n_a = s_pts.shape[0], a_pts.shape[0]
    si = np.repeat(np.arange(n_s), n_a)
    ai = np.tile(np.arange(n_a), n_s)
    pairs = n_s * n_a
    c = min(chunk, pairs)
    with jax.enable_x64(float64):
        dtype = jnp.float64 if float64 else jnp.float32
        key = (transition, c, s_pts.shape[1], a_pts.shape[1], float64)
        t0 = time.perf_counter()
        if key not in _COMPILED:
            _COMPILED[key] = _compile(transition, c, s_pts.shape[1], a_pts.shape[1], dtype)
        compiled = _COMPILED[key]
        compile_s = time.perf_counter() - t0
        s_next = np.empty((pairs, s_pts.shape[1]), np.float64)
        failed = np.empty(pairs, bool)
        t0 = time.perf_counter()
        for lo in range(0, pairs, c):
            hi = min(lo + c, pairs)
            idx = np.arange(lo, lo + c) % pairs
            sn, f = compiled(jnp.asarray(s_pts[si[idx]], dtype),
                             jnp.asarray(a_pts[ai[idx]], dtype))
            s_next[lo:hi] = np.asarray(sn)[: hi - lo]
            failed[lo:hi] = np.asarray(f)[: hi - lo]
        map_s = time.perf_counter() - t0
    return s_next, failed, compile_s, map_s, c


def cell_table(transition: Callable, states: Sequence, actions: Sequence, samples: int = 16,
               seed: int = 0, *, float64: bool = True, chunk: int = 1 << 16
               ) -> TransitionTable:
    """A transition table (``jaxbasin.transitions.table``) of the cells between consecutive
    grid points: ``samples`` uniform points in each cell (NumPy's generator seeded by
    ``seed``) each taken one step by every action grid point. A successor inside the grid's
    range is keyed by its cell, one beyond it by its clipped cell + S, a failed one by
    status FAIL. ``viable_cells`` reads its optimistic and pessimistic kernels."""
    from jaxbasin.core.system import FAIL
    from jaxbasin.transitions.table import compress

    states = check_grids(states, "states")
    actions = check_grids(actions, "actions")
    if not isinstance(samples, int) or samples < 1:
        raise ValueError(f"samples must be a positive integer, got {samples!r}")
    if min(g.size for g in states) < 2:
        raise ValueError("cell_table needs at least 2 grid points on every state axis")
    cells = tuple(g.size - 1 for g in states)
    n_cells = math.prod(cells)
    rng = np.random.default_rng(seed)
    lo = grid_points(tuple(g[:-1] for g in states))
    width = grid_points(tuple(np.diff(g) for g in states))
    u = rng.random((n_cells, samples, len(states)))
    pts = (lo[:, None, :] + u * width[:, None, :]).reshape(n_cells * samples, len(states))
    a_pts = grid_points(actions)
    s_next, failed, compile_s, map_s, _ = pairs_map(transition, pts, a_pts, float64=float64,
                                                    chunk=chunk)
    idx, beyond = [], np.zeros(s_next.shape[0], bool)
    for k, g in enumerate(states):
        x = s_next[:, k]
        beyond |= (x < g[0]) | (x > g[-1]) | ~np.isfinite(x)
        idx.append(np.clip(np.searchsorted(g, np.nan_to_num(x), side="right") - 1, 0,
                           cells[k] - 1))
    key = np.ravel_multi_index(tuple(idx), cells) + np.where(beyond, n_cells, 0)
    key = np.where(failed, 2 * n_cells + FAIL, key).astype(np.int32)
    raw = key.reshape(n_cells, samples, a_pts.shape[0]).transpose(0, 2, 1)
    table = compress(np.ascontiguousarray(raw), n_cells, 1, samples)
    return TransitionTable(table.n_cells, table.n_actions, 1, samples, table.indptr,
                           table.keys, table.counts, compile_s + map_s,
                           {"seed": seed, "compile_s": compile_s, "map_s": map_s})


#: Compiled batched maps by (transition, chunk, state and action sizes, precision): a
#: second grid of the same sizes reuses the program (``compile_s`` is then ~0).
_COMPILED: dict = {}


def _compile(transition, c: int, d: int, m: int, dtype):
    batched = jax.jit(jax.vmap(transition))
    probe = (jnp.zeros((c, d), dtype), jnp.zeros((c, m), dtype))
    shapes = jax.eval_shape(batched, *probe)
    if len(shapes) != 2 or shapes[0].shape != (c, d) or shapes[1].shape != (c,):
        raise ValueError(f"transition(s, a) must return (s_next ({d},), failed ()) for a "
                         f"state of {d} and an action of {m} components, got shapes "
                         f"{[tuple(x.shape[1:]) for x in shapes]}")
    return batched.lower(*probe).compile()


def successor_bins(s_next: np.ndarray, states: Sequence[np.ndarray]) -> np.ndarray:
    """Per-axis bins (..., d) int64 of successors ``s_next`` (..., d): the number of grid
    points at or below each coordinate (0 .. n_k; ``np.digitize(s, grid)``)."""
    s_next = np.asarray(s_next, np.float64)
    return np.stack([np.searchsorted(g, s_next[..., k], side="right")
                     for k, g in enumerate(states)], axis=-1)


def exact_hits(s_next: np.ndarray, states: Sequence[np.ndarray]) -> np.ndarray:
    """Whether each successor (..., d) equals a grid point on every axis (..., ) bool
    (vibly's ``check_grid``: ``np.isin`` per axis)."""
    s_next = np.asarray(s_next, np.float64)
    hit = np.ones(s_next.shape[:-1], bool)
    for k, g in enumerate(states):
        hit &= np.isin(s_next[..., k], g)
    return hit


def bracket_points(bins: np.ndarray, states: Sequence[np.ndarray]) -> np.ndarray:
    """The enclosing grid points of bins (..., d): flat state indices (..., 2^d) int64,
    each axis's points b - 1 and b clamped into 0 .. n_k - 1. A bin at an edge (0 or n_k)
    thus repeats its one in-range point: the same set as vibly's ``get_grid_indices``,
    which drops the points outside."""
    shape = tuple(g.size for g in states)
    d = len(shape)
    out = []
    for corner in itertools.product((1, 0), repeat=d):
        idx = [np.clip(bins[..., k] - corner[k], 0, shape[k] - 1) for k in range(d)]
        out.append(np.ravel_multi_index(tuple(idx), shape))
    return np.stack(out, axis=-1)


def nearest_points(s_next: np.ndarray, states: Sequence[np.ndarray]) -> np.ndarray:
    """Flat index (...,) of each successor's nearest grid point (per axis, the first of
    equally near points: ``np.argmin(|grid - s|)``, vibly's ``to_bin=False``)."""
    shape = tuple(g.size for g in states)
    idx = []
    for k, g in enumerate(states):
        s = np.asarray(s_next[..., k], np.float64)
        b = np.clip(np.searchsorted(g, s, side="left"), 0, g.size - 1)
        lower = np.clip(b - 1, 0, g.size - 1)
        take_lower = np.abs(g[lower] - s) <= np.abs(g[b] - s)
        idx.append(np.where(take_lower, lower, b))
    return np.ravel_multi_index(tuple(idx), shape)


@dataclass(frozen=True)
class ViabilityKernel:
    """vibly's arrays of one grid map (module docstring; names as in vibly).

    ``Q_map`` (*S, *A) int64: the successor's flat bin over the (n_k + 1)-per-axis bin
    shape (the flat grid index for exact hits, 0 for failed pairs); ``Q_F`` (*S, *A) bool:
    failed; ``Q_on_grid``: exact hits (all False without the rule); ``Q_V`` (*S, *A)
    bool: the viable set; ``kernel`` (*S,) bool: the viability kernel S_V; ``iterations``:
    sweeps until S_V stopped changing; ``conventions``."""

    Q_map: np.ndarray
    Q_F: np.ndarray
    Q_on_grid: np.ndarray
    Q_V: np.ndarray
    kernel: np.ndarray
    iterations: int
    conventions: Conventions
    seconds: float = 0.0

    @property
    def measure(self) -> np.ndarray:
        """S_M (*S,) float64: the fraction of viable actions per state (vibly's
        ``project_Q2S(Q_V, grids, proj_opt=np.mean)``)."""
        a_axes = tuple(range(self.kernel.ndim, self.Q_V.ndim))
        return self.Q_V.mean(axis=a_axes)


def viability_kernel(gmap: GridMap, conventions: Conventions = VIBLY) -> ViabilityKernel:
    """The viable set and kernel of a grid map under ``conventions`` (module docstring),
    array operations only: each sweep tests every pair's bracketing points against S_V at
    once."""
    t0 = time.perf_counter()
    states = gmap.states
    s_shape = gmap.s_shape
    n_s, n_a = math.prod(s_shape), math.prod(gmap.a_shape)
    failed = gmap.failed.reshape(n_s * n_a)
    s_next = gmap.s_next.reshape(n_s * n_a, len(states))
    finite = np.all(np.isfinite(s_next), axis=1)
    safe = np.where(finite[:, None], s_next, np.asarray([g[0] for g in states]))
    bins = successor_bins(safe, states)
    flat_bins = np.ravel_multi_index(tuple(bins.T), tuple(n + 1 for n in s_shape))
    on_grid = exact_hits(safe, states) & ~failed if conventions.exact_hit else \
        np.zeros(n_s * n_a, bool)
    nearest = nearest_points(safe, states)
    q_map = np.where(on_grid, nearest, flat_bins)
    q_map = np.where(failed, 0, q_map).astype(np.int64)
    if conventions.bins == "bracket":
        corners = bracket_points(bins, states)
    else:
        corners = nearest[:, None]
    corners = np.where(on_grid[:, None], nearest[:, None], corners)
    usable = ~failed & finite
    if conventions.outside == "fail":
        inside = np.all((bins > 0) & (bins < np.asarray(s_shape)), axis=1)
        usable &= inside | on_grid
    start = ~failed if conventions.start == "not_failed" else q_map != 0
    q_v = start & usable
    s_v = q_v.reshape(n_s, n_a).any(axis=1)
    iterations = 0
    while True:
        iterations += 1
        q_v = q_v & s_v[corners].all(axis=1)
        s_new = q_v.reshape(n_s, n_a).any(axis=1)
        if np.array_equal(s_new, s_v):
            break
        s_v = s_new
    shape = s_shape + gmap.a_shape
    return ViabilityKernel(q_map.reshape(shape), failed.reshape(shape),
                           on_grid.reshape(shape), q_v.reshape(shape), s_v.reshape(s_shape),
                           iterations, conventions, time.perf_counter() - t0)


def viable_cells(table: TransitionTable, mode: str = "pessimistic",
                 out: str | None = None) -> tuple[np.ndarray, int]:
    """The viability kernel of a cell table (``jaxbasin.transitions.table``): the greatest
    set K of cells such that from each some action keeps its sampled successors in K, every
    one of them (``mode="pessimistic"``) or at least one (``"optimistic"``); terminal
    outcomes are failures. ``out``: what a successor beyond the grid counts as, "fail"
    (the pessimistic default) or "clip" (its clipped cell; the optimistic default).
    Iterated from all cells down (at most S sweeps). Returns (kernel (S,) bool, sweeps).

    Up to the sampling (K points per cell), the pessimistic kernel's cells are viable from
    every sampled point with the cell-feedback controller, and the optimistic kernel holds
    every cell from which some point can stay: the two bracket the true kernel the way the
    transition-table basins bracket a basin (docs/transitions.md)."""
    if mode not in ("optimistic", "pessimistic"):
        raise ValueError(f"mode must be 'optimistic' or 'pessimistic', got {mode!r}")
    out = ("fail" if mode == "pessimistic" else "clip") if out is None else out
    if out not in ("fail", "clip"):
        raise ValueError(f"out must be 'fail' or 'clip', got {out!r}")
    s = table.n_cells
    keys = table.keys.astype(np.int64)
    starts = table.indptr[:-1]
    lengths = np.diff(table.indptr)
    k = np.ones(s, bool)
    sweeps = 0
    while True:
        sweeps += 1
        beyond = k if out == "clip" else np.zeros(s, bool)
        member = np.concatenate([k, beyond, np.zeros(N_CODES + table.n_goal, bool)])[keys]
        if mode == "pessimistic":
            ok = np.logical_and.reduceat(member, starts) if keys.size else np.zeros(0, bool)
        else:
            ok = np.logical_or.reduceat(member, starts) if keys.size else np.zeros(0, bool)
        ok = ok & (lengths > 0)
        new = k & ok.reshape(s, table.n_actions).any(axis=1)
        if np.array_equal(new, k):
            return k, sweeps
        k = new


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two bool arrays (1.0 when both are empty)."""
    a, b = np.asarray(a, bool), np.asarray(b, bool)
    union = int(np.sum(a | b))
    return 1.0 if union == 0 else int(np.sum(a & b)) / union
