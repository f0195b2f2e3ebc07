"""The causal-dynamics table: for every (cell, action), what one decision does from points
inside the cell (thesis §7.2, second recommendation: "learn the causal dynamics, i.e. what
actions lead to what state transitions, separately from the reward structure").

For each cell s and action a, ``K`` sample points are drawn inside s (the same points for
every action), each takes one decision through the decision-task contract
(``jaxbasin.tasks.contract``: ``step``, ``status``, ``cell``, ``allowed``, ``goal_cell``)
and its outcome is recorded as a *successor key*:

===========================  ==============================================================
key                          outcome
===========================  ==============================================================
``0 .. S-1``                 still running, in cell ``key``
``S .. 2S-1``                still running but outside the grid; ``key - S`` is the cell the
                             grid clips it to (what the learners use)
``2S + c``, c in 1..7        ended with status ``c`` other than GOAL (FAIL, ZENO, ...;
                             ``NOT_ALLOWED`` = 7: the action is not allowed at the point)
``2S + 8 + g``               ended with GOAL in goal cell ``g`` (``task.goal_cell``; 0 for a
                             task without goal cells)
===========================  ==============================================================

Storage (``TransitionTable``): the unique keys of each (s, a) row with their counts, in CSR
form (``indptr`` (S·A + 1,), ``keys`` (E,) int32, ``counts`` (E,) uint16): 6 bytes per
distinct successor. The alternative, a packed bitset of the n_keys = 2S + 8 + N keys per
row (``bitset_nbytes``), costs S·A·ceil(n_keys/32)·4 bytes, quadratic in S, so it only wins
on very small tables (docs/transitions.md gives both for each system).

Where the sample points come from is a *cell geometry*: an object with ``n_uniforms``,
``state(cell, u)`` (the task's state at the point of the cell given by uniforms u in [0, 1))
and ``outside(state)`` (whether a running state left the grid). ``GridCells`` serves every
task with a ``grid`` over the state's first components and ``at(point)`` (``HybridTask``,
``DiscreteTask``, ``TimeSteppedTask``); a task with other cells supplies its own (the
multi-surface ball's, ``jaxbasin.systems.multi_surface_ball.transitions.SwitchCells``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.pytree import pytree_dataclass
from jaxbasin.core.system import GOAL, RUNNING
from jaxbasin.learn.rng import stream_uniform

#: Status code of a sample at which the action is not allowed (``task.allowed``).
NOT_ALLOWED = 7
#: Terminal codes 0..7 precede the goal cells in the key space.
N_CODES = 8


@pytree_dataclass
class GridCells:
    """Cell geometry of a task whose cells are ``task.grid`` cells over the first
    ``grid.ndim`` components of the state vector, with states made by ``task.at(point)``.

    ``state(cell, u)``: the state at ``lo + u (hi - lo)`` in the cell's box (u (ndim,) in
    [0, 1)); ``outside(state)``: a component of ``state.x`` beyond the sampled region.

    ``outer``: None, or per axis the (low, high) limits of the region the outermost cells
    stand for. The grid's cell map clips (a state beyond the last edge is in the boundary
    cell), so a boundary cell is really unbounded; with ``outer`` its samples are drawn out
    to those limits and only states beyond them are "outside". None: the grid's edges."""

    task: object
    outer: tuple | None = None

    def __post_init__(self):
        if getattr(self.task, "features", None) is not None:
            raise ValueError("GridCells needs cells over the state's first components; a "
                             "task with features(x) needs a cell geometry of its own")
        if self.outer is not None and len(self.outer) != self.task.grid.ndim:
            raise ValueError(f"outer needs one (low, high) per grid axis "
                             f"({self.task.grid.ndim}), got {self.outer!r}")
        if not hasattr(self.task, "grid") or not callable(getattr(self.task, "at", None)):
            raise ValueError(f"GridCells needs a task with a grid and at(point); "
                             f"{type(self.task).__name__} has no "
                             f"{'grid' if not hasattr(self.task, 'grid') else 'at'}")

    @property
    def n_uniforms(self) -> int:
        return self.task.grid.ndim

    def limits(self):
        """(low, high) (ndim,) float32 of the sampled region."""
        grid = self.task.grid
        lo = jnp.stack([jnp.asarray(e, jnp.float32)[0] for e in grid.edges])
        hi = jnp.stack([jnp.asarray(e, jnp.float32)[-1] for e in grid.edges])
        if self.outer is not None:
            lo = jnp.minimum(lo, jnp.asarray([o[0] for o in self.outer], jnp.float32))
            hi = jnp.maximum(hi, jnp.asarray([o[1] for o in self.outer], jnp.float32))
        return lo, hi

    def box(self, cell):
        """Lower and upper corners (ndim,) of flat cell ``cell`` (C order)."""
        grid = self.task.grid
        out_lo, out_hi = self.limits()
        lo, hi, rest = [], [], cell
        for i in reversed(range(grid.ndim)):
            n = grid.shape[i]
            j = rest % n
            rest = rest // n
            e = jnp.asarray(grid.edges[i], jnp.float32)
            lo.append(jnp.where(j == 0, out_lo[i], e[j]))
            hi.append(jnp.where(j == n - 1, out_hi[i], e[j + 1]))
        return jnp.stack(lo[::-1]), jnp.stack(hi[::-1])

    def state(self, cell, u):
        lo, hi = self.box(cell)
        # keep the point strictly inside the cell's half-open box [lo, hi)
        point = jnp.minimum(lo + u * (hi - lo), jnp.nextafter(hi, lo))
        return self.task.at(point)

    def outside(self, state):
        x = state.x[: self.task.grid.ndim]
        lo, hi = self.limits()
        return jnp.any((x < lo.astype(x.dtype)) | (x > hi.astype(x.dtype)))


@dataclass(frozen=True)
class TransitionTable:
    """Successor keys of every (cell, action) row in CSR form (module docstring).

    ``indptr`` (S·A + 1,) int64: row r = s·A + a holds ``keys[indptr[r]:indptr[r+1]]``
    (int32, sorted, unique) seen ``counts[...]`` (uint16) times among the ``samples``
    points of the cell. ``n_goal``: goal cells of the task (1 without ``goal_cell``)."""

    n_cells: int
    n_actions: int
    n_goal: int
    samples: int
    indptr: np.ndarray
    keys: np.ndarray
    counts: np.ndarray
    seconds: float = 0.0
    info: dict = field(default_factory=dict)

    @property
    def n_keys(self) -> int:
        return 2 * self.n_cells + N_CODES + self.n_goal

    @property
    def n_rows(self) -> int:
        return self.n_cells * self.n_actions

    @property
    def nbytes(self) -> int:
        """Bytes of the CSR arrays as stored (indptr int64, keys int32, counts uint16)."""
        return int(self.indptr.nbytes + self.keys.nbytes + self.counts.nbytes)

    def row_of_edge(self) -> np.ndarray:
        """Row (E,) int32 of each stored successor."""
        return np.repeat(np.arange(self.n_rows, dtype=np.int32), np.diff(self.indptr))

    def successors(self, cell: int, action: int) -> dict[int, int]:
        """{key: count} of one row (for inspection and tests)."""
        r = cell * self.n_actions + action
        lo, hi = self.indptr[r], self.indptr[r + 1]
        return dict(zip(self.keys[lo:hi].tolist(), self.counts[lo:hi].tolist(), strict=True))






def outcome_key(task, cells, state, a, nxt):
    """The successor key (() int32) of one decision ``a`` from ``state`` to ``nxt``."""
    s = task.n_cells
    status = task.status(nxt)
    running = status == RUNNING
    key_run = task.cell(nxt) + jnp.where(cells.outside(nxt), s, 0)
    if hasattr(task, "goal_cell"):
        key_goal = 2 * s + N_CODES + task.goal_cell(nxt)
    else:
        key_goal = jnp.asarray(2 * s + N_CODES, jnp.int32)
    key = jnp.where(running, key_run, jnp.where(status == GOAL, key_goal, 2 * s + status))
    if task.allowed is not None:
        key = jnp.where(task.allowed(state)[a], key, 2 * s + NOT_ALLOWED)
    return key.astype(jnp.int32)


def hold_step(task, state, a, hold: int):
    """Decision ``a`` from ``state``, repeated while the state is running and still in its
    first cell, ``hold`` decisions at most (``hold = 1``: one decision). Holding the action
    while in the cell is the cell-feedback policy a(s) = a itself, so every trajectory it
    produces is a trajectory of a controller the table can express."""
    nxt = task.step(state, a)
    if hold == 1:
        return nxt
    first = task.cell(state)

    def body(_, st):
        again = (task.status(st) == RUNNING) & (task.cell(st) == first)
        moved = task.step(st, a)
        return jax.tree.map(lambda n, o: jnp.where(again, n, o), moved, st)

    return jax.lax.fori_loop(0, hold - 1, body, nxt)


def _chunk_keys(task, cells, cell_ids, samples: int, seed, hold: int = 1):
    """Keys (C, A, K) of cells ``cell_ids`` (C,): K points per cell from the counter hash
    (seed, cell, stream k·n_uniforms + i), each stepped by every action (``hold_step``)."""
    nu = cells.n_uniforms
    u = stream_uniform(seed, cell_ids[:, None], jnp.arange(samples * nu)[None, :])
    u = u.reshape(cell_ids.shape[0], samples, nu)
    states = jax.vmap(lambda c, uu: jax.vmap(lambda v: cells.state(c, v))(uu))(cell_ids, u)
    flat = jax.tree.map(lambda leaf: leaf.reshape((-1,) + leaf.shape[2:]), states)

    def per_action(a):
        nxt = jax.vmap(lambda st: hold_step(task, st, a, hold))(flat)
        return jax.vmap(lambda st, n: outcome_key(task, cells, st, a, n))(flat, nxt)

    keys = jax.lax.map(per_action, jnp.arange(task.n_actions, dtype=jnp.int32))  # (A, C·K)
    return keys.reshape(task.n_actions, cell_ids.shape[0], samples).transpose(1, 0, 2)


_chunk_keys_jit = jax.jit(_chunk_keys, static_argnums=(3, 5))


def chunk_cells(task, samples: int, chunk_decisions: int = 1 << 18) -> int:
    """Cells per compiled call of ``sample_keys``: about ``chunk_decisions`` decisions."""
    return max(1, min(task.n_cells, chunk_decisions // (task.n_actions * samples)))


def sample_keys(task, cells, samples: int, seed: int = 0, chunk_decisions: int = 1 << 18,
                hold: int = 1, start: int = 0, stop: int | None = None) -> np.ndarray:
    """Raw successor keys (stop - start, A, K) int32 of cells ``start .. stop - 1`` (default
    every cell; module docstring), computed in chunks of ``chunk_cells`` cells (one compiled
    shape; the last chunk is padded with the cells that follow, modulo S). The points
    depend on (seed, cell, sample) only; a range whose ``start`` is a multiple of
    ``chunk_cells`` makes the very calls the whole build makes, so its keys are the same
    bits (``jaxbasin.transitions.chunks``)."""
    if not isinstance(samples, int) or isinstance(samples, bool) or samples < 1:
        raise ValueError(f"samples must be a positive integer, got {samples!r}")
    if not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise ValueError(f"seed must be an integer in [0, 2^32), got {seed!r}")
    if not isinstance(hold, int) or isinstance(hold, bool) or hold < 1:
        raise ValueError(f"hold must be a positive integer, got {hold!r}")
    s, a = task.n_cells, task.n_actions
    stop = s if stop is None else stop
    if not 0 <= start < stop <= s:
        raise ValueError(f"cell range must satisfy 0 <= start < stop <= {s}, got "
                         f"{start}, {stop}")
    c = chunk_cells(task, samples, chunk_decisions)
    out = np.empty((stop - start, a, samples), np.int32)
    seed32 = jnp.uint32(seed)
    for lo in range(start, stop, c):
        hi = min(lo + c, stop)
        ids = np.arange(lo, lo + c, dtype=np.int32) % s
        out[lo - start:hi - start] = np.asarray(_chunk_keys_jit(
            task, cells, jnp.asarray(ids), samples, seed32, hold))[: hi - lo]
    return out


def _point_keys(task, cells, x, hold: int = 1):
    """Keys (P, A) of one decision by every action (``hold_step``) from the states at x."""
    states = jax.vmap(task.at)(x)

    def per_action(a):
        nxt = jax.vmap(lambda st: hold_step(task, st, a, hold))(states)
        return jax.vmap(lambda st, n: outcome_key(task, cells, st, a, n))(states, nxt)

    return jax.lax.map(per_action, jnp.arange(task.n_actions, dtype=jnp.int32)).T


_point_keys_jit = jax.jit(_point_keys, static_argnums=(3,))


def point_keys(task, cells, points, hold: int = 1, chunk: int = 1 << 14) -> np.ndarray:
    """Successor keys (P, A) int32 of one decision (``hold_step``) by every action from the
    exact points ``points`` (P, n) (states ``task.at(point)``), in the table's key space:
    the read-out's first decision, simulated exactly instead of sampled from the points'
    cells (``reach.point_basins``; docs/transitions.md). Chunks of ``chunk`` points, one
    compiled shape (the last chunk padded)."""
    if not isinstance(hold, int) or isinstance(hold, bool) or hold < 1:
        raise ValueError(f"hold must be a positive integer, got {hold!r}")
    x = np.asarray(points, np.float32)
    if x.ndim != 2 or x.shape[0] == 0:
        raise ValueError(f"points must be a non-empty (P, n) array, got shape {x.shape}")
    n = x.shape[0]
    c = min(chunk, n)
    out = np.empty((n, task.n_actions), np.int32)
    for lo in range(0, n, c):
        hi = min(lo + c, n)
        xs = np.concatenate([x[lo:hi], np.repeat(x[:1], c - (hi - lo), 0)])
        out[lo:hi] = np.asarray(_point_keys_jit(task, cells, jnp.asarray(xs), hold))[: hi - lo]
    return out


def compress(raw: np.ndarray, n_cells: int, n_goal: int, samples: int,
             seconds: float = 0.0, info: dict | None = None) -> TransitionTable:
    """CSR table of unique keys with counts from raw keys (S, A, K) (vectorized NumPy)."""
    s, a, k = raw.shape
    rows = np.sort(raw.reshape(s * a, k), axis=1)
    new = np.ones_like(rows, bool)
    new[:, 1:] = rows[:, 1:] != rows[:, :-1]
    starts = np.flatnonzero(new.ravel())
    keys = rows.ravel()[starts].astype(np.int32)
    ends = np.append(starts[1:], rows.size)
    counts = (ends - starts).astype(np.uint16)
    indptr = np.zeros(s * a + 1, np.int64)
    np.cumsum(new.sum(axis=1), out=indptr[1:])
    return TransitionTable(n_cells, a, n_goal, samples, indptr, keys, counts, seconds,
                           info or {})


def goal_count(task) -> int:
    """Goal cells of ``task`` in the key space (``task.n_goal``; 1 without ``goal_cell``)."""
    return int(getattr(task, "n_goal", 1)) if hasattr(task, "goal_cell") else 1


def build_table(task, cells=None, samples: int = 8, seed: int = 0,
                chunk_decisions: int = 1 << 18, hold: int = 1) -> TransitionTable:
    """The transition table of ``task`` with ``samples`` points per cell (module
    docstring). ``cells``: the cell geometry (default ``GridCells(task)``); ``hold``: a
    transition holds its action while the state stays in its cell, up to ``hold``
    decisions (``hold_step``; 1: one decision, the learners' transition). Cost: S·A·K
    decisions (times up to ``hold``); ``seconds`` on the table is the wall time of
    sampling and compression (compilation included)."""
    if samples > np.iinfo(np.uint16).max:
        raise ValueError(f"samples must be <= 65535 (counts are uint16), got {samples}")
    cells = GridCells(task) if cells is None else cells
    t0 = time.perf_counter()
    raw = sample_keys(task, cells, samples, seed, chunk_decisions, hold)
    table = compress(raw, task.n_cells, goal_count(task), samples)
    return TransitionTable(table.n_cells, table.n_actions, table.n_goal, samples,
                           table.indptr, table.keys, table.counts,
                           time.perf_counter() - t0, {"seed": seed, "hold": hold})


def bitset_rows(table: TransitionTable) -> np.ndarray:
    """The table as packed bitsets over its keys: (S·A, ceil(n_keys / 32)) uint32 (bit
    ``key`` of row r set iff the key was seen; counts are dropped)."""
    w = math.ceil(table.n_keys / 32)
    out = np.zeros((table.n_rows, w), np.uint32)
    rows = table.row_of_edge()
    np.bitwise_or.at(out, (rows, table.keys // 32),
                     (np.uint32(1) << (table.keys % 32).astype(np.uint32)))
    return out


def bitset_nbytes(table: TransitionTable) -> int:
    """Bytes of ``bitset_rows`` (without building it)."""
    return table.n_rows * math.ceil(table.n_keys / 32) * 4


def qtable_nbytes(n_cells: int, n_actions: int, n_tables: int = 1) -> int:
    """Bytes of float32 Q-tables (n_tables, S, A), for comparison."""
    return 4 * n_tables * n_cells * n_actions
