"""Causal-dynamics tables (thesis §7.2): sample what every action does from every cell once
(``table``), then answer the basin of any goal, optimistic and pessimistic, read by cells or
at exact points (their first decision simulated once, ``point_keys``), the controller
behind a basin and M-tables by backward reachability without simulating again (``reach``);
tables on disk (``io``); the registered problems' tables and the witnessed basin
(``problems``). docs/transitions.md."""

from jaxbasin.transitions.reach import (
    Basins,
    Goal,
    backward_reach,
    basins,
    mtable_fixed_point,
    point_basins,
    reach_policy,
)
from jaxbasin.transitions.table import (
    GridCells,
    TransitionTable,
    bitset_nbytes,
    bitset_rows,
    build_table,
    point_keys,
    qtable_nbytes,
)

__all__ = ["Basins", "Goal", "GridCells", "TransitionTable", "backward_reach", "basins",
           "bitset_nbytes", "bitset_rows", "build_table", "mtable_fixed_point",
           "point_basins", "point_keys", "qtable_nbytes", "reach_policy"]
