"""Balance queries on learned subtask tables (thesis §6.3, Algorithms 6.1/6.2; docs/balance.md).

- ``subtask_basins``: per subtask i -> j, the base cells from which j can be reached next
  (``mbasin.basin`` of its M-table over all its goal cells);
- ``next_configurations``: single-transition balance of a state: the non-fall
  configurations reachable next from its cell, the current one included when it can be
  kept (Proposition 6.1: balanced in one transition iff this is not empty);
- ``check_configurations``: whether a configuration sequence (a step xxo -> oxo -> xxo, a
  run, a backward step, standing) is possible and from which cells, by Algorithm 6.1 (or
  6.2 for a cycle) of ``jaxbasin.basins.connectivity`` on the subtasks of its consecutive
  pairs. The goal cells of a subtask are base cells, so every goal-cell map is the
  identity (``jaxbasin.balance.subtasks``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jaxbasin.balance.subtasks import SubtaskTables
from jaxbasin.basins import connectivity, mbasin


def subtask_basins(tables: SubtaskTables) -> np.ndarray:
    """(K, n_base) bool: cells in the basin of subtask k (some action's M is not empty)."""
    task = tables.task
    full = mbasin.full_region(task.n_goal)
    return np.stack([np.asarray(mbasin.basin(tables.m_of(k), full))
                     for k in range(task.n_subtasks)])


def next_configurations(tables: SubtaskTables, config: int, base_cell: int,
                        basins: np.ndarray | None = None) -> tuple:
    """The configurations j (bitmasks, increasing) with ``base_cell`` in the basin of
    subtask ``config -> j`` (j = config: it can be kept)."""
    task = tables.task
    basins = subtask_basins(tables) if basins is None else basins
    return tuple(j for k, (i, j) in enumerate(task.pairs)
                 if i == int(config) and bool(basins[k, int(base_cell)]))


def subtask_list(tables: SubtaskTables, ks) -> list:
    """``connectivity.Subtask`` of each subtask index in ``ks``."""
    task = tables.task
    return [connectivity.Subtask(tables.m_of(k), task.n_goal,
                                 name=task.space.transition_label(k)) for k in ks]


@dataclass
class SequenceAnswer:
    """A configuration sequence's verdict: ``sequence`` (labels), ``subtasks`` (indices),
    ``possible`` (True / False / None: undecided), ``cells``: base cells of the first
    configuration from which it is possible (the first subtask's reduced basin), and the
    connectivity result (reduced goals and basins per subtask)."""

    sequence: tuple
    subtasks: tuple
    possible: bool | None
    cells: np.ndarray
    result: connectivity.ConnectivityResult
    cyclic: bool = False

    def goal_red(self, n: int):
        """Reduced goal of the n-th subtask of the sequence, as a packed bitset."""
        return mbasin.region_from_mask(self.result.goal_red[n])


def check_configurations(tables: SubtaskTables, sequence, cyclic: bool = False
                         ) -> SequenceAnswer:
    """Is the configuration ``sequence`` (labels ``'xxo,oxo,xxo'``, or bitmasks) possible,
    and from which cells? Algorithm 6.1 on the subtasks of consecutive pairs (identity
    goal-cell maps); with ``cyclic`` the sequence is a cycle (its last configuration must
    equal its first) checked by Algorithm 6.2."""
    space = tables.task.space
    seq = space.parse_sequence(sequence)
    ks = space.sequence_subtasks(seq)
    subs = subtask_list(tables, ks)
    ident = np.arange(tables.task.n_goal, dtype=np.int32)
    if cyclic:
        if seq[0] != seq[-1]:
            raise ValueError("a cyclic sequence must end in the configuration it starts in")
        res = connectivity.check_cycle(subs, [ident] * len(subs))
    else:
        res = connectivity.check_sequence(subs, [ident] * (len(subs) - 1))
    cells = np.flatnonzero(res.basin_red[0]) if res.possible else np.zeros(0, np.int64)
    return SequenceAnswer(tuple(space.label(b) for b in seq), ks, res.possible, cells, res,
                          cyclic)
