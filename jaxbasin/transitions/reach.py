"""Basins and M-tables from a transition table, by backward reachability on its graph
(thesis §7.2; §5.1 Def. 5.1 for the basin of a goal, §6.1.2 for M-tables;
docs/transitions.md).

A **goal** (``Goal``) is a set of cells, a set of terminal statuses (GOAL by default) and,
for GOAL, a set of goal cells. Backward reachability from it, with ``B_0`` the goal's cells:

    optimistic   B_{k+1} = B_0 ∪ {s : ∃a ∃ successor of (s, a) in B_k or the goal}
    pessimistic  B_{k+1} = B_0 ∪ {s : ∃a ∀ successors of (s, a) in B_k or the goal}

``horizon`` H stops after H steps (the goal within H decisions: the compass walker's task is
a heel strike within 10 decisions), ``None`` runs to the fixed point. Both sequences grow
monotonically. The optimistic basin is what Q- and M-learning estimate (a cell is credited
as soon as *some* point of it was seen to get through); the pessimistic one credits a cell
only when one action takes *every* sampled point of it into the set, so up to the sampling
(K points per cell, not every point) it lies inside the true basin. Their gap is the
discretization error.

What a successor outside the grid counts as (``out``): ``"clip"`` its clipped boundary cell
(what the learners do; the optimistic default), ``"fail"`` a failure (the pessimistic
default: the grid says nothing about where it is), ``"goal"`` a success. Terminal outcomes
other than the goal's, and actions not allowed at a sample, are failures in both.

Read-outs: ``basins`` gives the cells' verdicts; ``point_basins`` reads exact points
(a slice) with their first decision simulated exactly and the later ones from the cells;
``reach_policy`` gives the cell-feedback controller behind a basin (each cell's level and
an action that leads its samples a level down).

Array operations only (no loop over cells): a reverse index (key -> rows) lets each step
add the keys of the cells that joined in the previous step to per-row counts
(``np.bincount``), so a query costs O(rows) per step plus O(stored successors) in all.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from jaxbasin.core.system import GOAL, STATUS_NAMES
from jaxbasin.learn.bitset import np_pack
from jaxbasin.transitions.table import N_CODES, NOT_ALLOWED, TransitionTable

OUT_RULES = ("clip", "fail", "goal")


@dataclass(frozen=True)
class Goal:
    """What counts as reached: ``cells`` (S,) bool or None (no cells), ``statuses`` (terminal
    status codes; default GOAL) and ``goal_cells`` (N,) bool or None (every goal cell of a
    GOAL outcome)."""

    cells: np.ndarray | None = None
    statuses: tuple[int, ...] = (GOAL,)
    goal_cells: np.ndarray | None = None
    name: str = "goal"

    def terminal_members(self, table: TransitionTable) -> np.ndarray:
        """Membership (N_CODES + N,) of the terminal keys 2S .. n_keys - 1."""
        codes = np.zeros(N_CODES, bool)
        for c in self.statuses:
            if c != GOAL:
                if not 1 <= int(c) < N_CODES or int(c) == NOT_ALLOWED:
                    raise ValueError(f"goal statuses must be terminal codes "
                                     f"{sorted(STATUS_NAMES)[1:]}, got {c}")
                codes[int(c)] = True
        goals = np.zeros(table.n_goal, bool)
        if GOAL in self.statuses:
            goals[:] = True if self.goal_cells is None else np.asarray(self.goal_cells, bool)
        return np.concatenate([codes, goals])

    def cell_mask(self, table: TransitionTable) -> np.ndarray:
        if self.cells is None:
            return np.zeros(table.n_cells, bool)
        cells = np.asarray(self.cells, bool)
        if cells.shape != (table.n_cells,):
            raise ValueError(f"goal cells must be a ({table.n_cells},) bool mask, got shape "
                             f"{cells.shape}")
        return cells


@dataclass(frozen=True)
class Basins:
    """Optimistic and pessimistic basins (S,) bool of one goal, the steps each took (the
    horizon, or the step at which the fixed point was reached), and the wall time."""

    optimistic: np.ndarray
    pessimistic: np.ndarray
    steps: tuple[int, int]
    seconds: float
    settings: dict = field(default_factory=dict)

    @property
    def gap(self) -> int:
        """Cells in the optimistic basin but not the pessimistic one."""
        return int(np.sum(self.optimistic & ~self.pessimistic))


def _check_out(out: str) -> None:
    if out not in OUT_RULES:
        raise ValueError(f"out must be one of {OUT_RULES}, got {out!r}")


class ReverseIndex:
    """The table's reverse index (which rows hold each key), built once per table: a
    query then touches each stored successor once, when its key joins the set."""

    def __init__(self, table: TransitionTable, rows: np.ndarray | None = None):
        self.table = table
        if rows is None:  # rows of the stored successors in key order
            rows = table.row_of_edge()[np.argsort(table.keys, kind="stable")]
        self.rows = rows
        self.indptr = np.zeros(table.n_keys + 1, np.int64)
        np.cumsum(np.bincount(table.keys, minlength=table.n_keys), out=self.indptr[1:])
        self.lengths = np.diff(table.indptr).astype(np.int32)

    def rows_of(self, keys) -> np.ndarray:
        """Rows holding any of ``keys`` (each once per key), vectorized range gather."""
        lo, hi = self.indptr[keys], self.indptr[np.asarray(keys) + 1]
        n = hi - lo
        total = int(n.sum())
        if total == 0:
            return np.zeros(0, np.int32)
        offsets = np.repeat(lo - np.concatenate([[0], np.cumsum(n)[:-1]]), n)
        return self.rows[offsets + np.arange(total)]


def backward_reach(table: TransitionTable, goal: Goal, mode: str, horizon: int | None = None,
                   out: str | None = None, graph: ReverseIndex | None = None
                   ) -> tuple[np.ndarray, int]:
    """One basin (S,) bool of ``goal`` (``mode`` "optimistic" or "pessimistic"; module
    docstring) and the number of steps taken. ``out`` None: "clip" (optimistic) or "fail"
    (pessimistic).

    Level by level: each row counts its member keys; the keys of the cells that joined at
    step k are added at step k + 1 (with their out-of-grid twins under "clip"), a row is
    satisfied when its count is >= 1 (optimistic) or equals its number of keys
    (pessimistic), and a cell joins when one of its rows is satisfied."""
    b, k, _, _ = _reach(table, goal, mode, horizon, out, graph)
    return b, k


def reach_policy(table: TransitionTable, goal: Goal | None = None, mode: str = "pessimistic",
                 horizon: int | None = None, out: str | None = None,
                 graph: ReverseIndex | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The cell-feedback controller behind a basin: ``level`` (S,) int32, the step at which
    each cell joined (0: a goal cell, -1: not in the basin), and ``action`` (S,) int32, an
    action whose row was satisfied when the cell joined (-1 for goal cells and cells
    outside). Pessimistic: from every sampled point of a cell at level j, ``action`` leads
    into the goal or a cell of level < j, so following it reaches the goal within j
    decisions, up to the sampling (``problems.witnessed_basin`` checks it by simulation)."""
    goal = Goal() if goal is None else goal
    _, _, level, action = _reach(table, goal, mode, horizon, out, graph)
    return level, action


def _reach(table, goal, mode, horizon, out, graph):
    if mode not in ("optimistic", "pessimistic"):
        raise ValueError(f"mode must be 'optimistic' or 'pessimistic', got {mode!r}")
    if horizon is not None and (isinstance(horizon, bool) or
                                not isinstance(horizon, int | np.integer) or horizon < 0):
        raise ValueError(f"horizon must be a non-negative integer or None, got {horizon!r}")
    out = ("clip" if mode == "optimistic" else "fail") if out is None else out
    _check_out(out)
    graph = graph or ReverseIndex(table)
    s, n_actions = table.n_cells, table.n_actions
    b = goal.cell_mask(table).copy()
    first = [2 * s + np.flatnonzero(goal.terminal_members(table))]
    if out == "goal":
        first.append(s + np.arange(s))
    frontier = np.flatnonzero(b)
    count = np.zeros(table.n_rows, np.int32)
    new_keys = np.concatenate(first + [frontier] + ([s + frontier] if out == "clip" else []))
    limit = s + 1 if horizon is None else int(horizon)
    level = np.where(b, 0, -1).astype(np.int32)
    action = np.full(s, -1, np.int32)
    k = 0
    while k < limit:
        hit = graph.rows_of(new_keys)
        if hit.size:
            count += np.bincount(hit, minlength=table.n_rows).astype(np.int32)
        sat = count > 0 if mode == "optimistic" else count == graph.lengths
        k += 1
        sat = sat.reshape(s, n_actions)
        joined = sat.any(axis=1) & ~b
        if not joined.any():  # a fixed point: later steps change nothing
            break
        b |= joined
        frontier = np.flatnonzero(joined)
        level[frontier] = k
        action[frontier] = np.argmax(sat[frontier], axis=1)
        new_keys = np.concatenate([frontier] + ([s + frontier] if out == "clip" else []))
    return b, k, level, action


def basins(table: TransitionTable, goal: Goal | None = None, horizon: int | None = None,
           out_optimistic: str = "clip", out_pessimistic: str = "fail",
           graph: ReverseIndex | None = None) -> Basins:
    """Both basins of ``goal`` (default: status GOAL, any goal cell) within ``horizon``
    decisions (None: to the fixed point). Answered from the table alone, no simulation;
    ``graph``: the table's query index (``load_table`` returns it; built here otherwise)."""
    goal = Goal() if goal is None else goal
    t0 = time.perf_counter()
    graph = graph or ReverseIndex(table)
    opt, k_opt = backward_reach(table, goal, "optimistic", horizon, out_optimistic, graph)
    pes, k_pes = backward_reach(table, goal, "pessimistic", horizon, out_pessimistic, graph)
    return Basins(opt, pes, (k_opt, k_pes), time.perf_counter() - t0,
                  {"goal": goal.name, "horizon": horizon, "out_optimistic": out_optimistic,
                   "out_pessimistic": out_pessimistic})


def mtable_fixed_point(table: TransitionTable, out: str = "clip", max_steps: int | None = None
                       ) -> tuple[np.ndarray, int]:
    """The M-table of the table's task as the least fixed point of M-learning's update
    (thesis §6.1.2; docs/mtables.md) over the sampled transitions:

        M(s, a) = ∪ over successors k of (s, a):  {g}                 if k is GOAL in cell g
                                                  ∪_a' M(k, a')       if k is a cell
                                                  ∅                   otherwise (a failure)

    (``out`` as in ``backward_reach``; "clip" is what the M engine does). Iterated from the
    empty table until nothing changes (at most S + 1 steps, or ``max_steps``). Returns the
    packed table (S, A, ceil(N/32)) uint32 in ``jaxbasin.learn.mtable``'s layout and the
    steps taken."""
    _check_out(out)
    s, a, n = table.n_cells, table.n_actions, table.n_goal
    keys = table.keys.astype(np.intp)
    starts = table.indptr[:-1]
    fixed = np.concatenate([np.zeros((N_CODES, n), bool), np.eye(n, dtype=bool)])
    union = np.zeros((s, n), bool)  # ∪_a M(s, a)
    m = np.zeros((s * a, n), bool)
    limit = s + 1 if max_steps is None else int(max_steps)
    k = 0
    while k < limit:
        beyond = union if out == "clip" else np.full((s, n), out == "goal")
        member = np.concatenate([union, beyond, fixed])
        m = np.logical_or.reduceat(member[keys], starts, axis=0)
        nxt = m.reshape(s, a, n).any(axis=1)
        k += 1
        if np.array_equal(nxt, union):
            break
        union = nxt
    return np_pack(m.reshape(s, a, n)), k


def key_members(table: TransitionTable, member_cells: np.ndarray, goal: Goal, out: str
                ) -> np.ndarray:
    """Membership (n_keys,) bool of every successor key in ``member_cells`` (S,) or the
    goal: a cell key is its cell's, an outside key follows ``out`` (module docstring), a
    terminal key is the goal's (``Goal.terminal_members``)."""
    _check_out(out)
    s = table.n_cells
    cells = np.asarray(member_cells, bool)
    beyond = cells if out == "clip" else np.full(s, out == "goal")
    return np.concatenate([cells, beyond, goal.terminal_members(table)])


def point_basins(table: TransitionTable, keys: np.ndarray, goal: Goal | None = None,
                 horizon: int | None = None, point_cells: np.ndarray | None = None,
                 out_optimistic: str = "clip", out_pessimistic: str = "fail",
                 graph: ReverseIndex | None = None) -> Basins:
    """Both basins of ``goal`` at exact points, their first decision simulated exactly.

    ``keys`` (P, A) int: the successor key of every action from every point
    (``table.point_keys``: one decision from the point itself, not from samples of its
    cell). A point is in a basin within ``horizon`` decisions when it lies in a goal cell
    (``point_cells`` (P,), its cells; None: goal cells are not checked) or some action's
    successor is in the goal or in that basin's cells within ``horizon - 1`` (None: the
    fixed points). The first decision is thus exact; only the later cells are sampled
    (docs/transitions.md, "the slice read-out")."""
    goal = Goal() if goal is None else goal
    if horizon is not None and (isinstance(horizon, bool) or
                                not isinstance(horizon, int | np.integer) or horizon < 1):
        raise ValueError(f"horizon must be a positive integer or None for a point read-out, "
                         f"got {horizon!r}")
    keys = np.asarray(keys)
    if keys.ndim != 2 or keys.shape[1] != table.n_actions:
        raise ValueError(f"keys must be (P, {table.n_actions}), got shape {keys.shape}")
    if keys.size and (keys.min() < 0 or keys.max() >= table.n_keys):
        raise ValueError(f"keys must lie in 0..{table.n_keys - 1}")
    t0 = time.perf_counter()
    graph = graph or ReverseIndex(table)
    rest = None if horizon is None else int(horizon) - 1
    own = np.zeros(keys.shape[0], bool)
    if point_cells is not None and goal.cells is not None:
        own = goal.cell_mask(table)[np.asarray(point_cells)]
    out = []
    steps = []
    for mode, rule in (("optimistic", out_optimistic), ("pessimistic", out_pessimistic)):
        cells, k = backward_reach(table, goal, mode, rest, rule, graph)
        out.append(own | key_members(table, cells, goal, rule)[keys].any(axis=1))
        steps.append(k + 1)
    return Basins(out[0], out[1], tuple(steps), time.perf_counter() - t0,
                  {"goal": goal.name, "horizon": horizon, "out_optimistic": out_optimistic,
                   "out_pessimistic": out_pessimistic, "readout": "points"})
