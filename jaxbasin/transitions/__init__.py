"""Causal-dynamics tables (thesis §7.2): sample what every action does from every cell once
(``table``), then answer the basin of any goal, optimistic and pessimistic, read by cells or
at exact points (their first decision simulated once, ``point_keys``), the controller
behind a basin and M-tables by backward reachability without simulating again (``reach``);
tables on disk (``io``); the registered problems' tables and the witnessed basin
(``problems``); viability kernels of grid maps as vibly computes them, and of cell tables
(``viability``, docs/viability.md). docs/transitions.md."""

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
from jaxbasin.transitions.viability import (
    Conventions,
    GridMap,
    ViabilityKernel,
    cell_table,
    grid_map,
    viability_kernel,
    viable_cells,
)

__all__ = ["Basins", "Conventions", "Goal", "GridCells", "GridMap", "TransitionTable",
           "ViabilityKernel", "backward_reach", "basins", "bitset_nbytes", "bitset_rows",
           "build_table", "cell_table", "grid_map", "mtable_fixed_point", "point_basins",
           "point_keys", "qtable_nbytes", "reach_policy", "viability_kernel",
           "viable_cells"]
