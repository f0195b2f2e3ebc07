"""Basins from tables, comparisons, and references computed independently of learning."""

from jaxbasin.basins.basin import (
    BasinComparison,
    basin_at_points,
    basin_from_q,
    cells_at,
    compare_masks,
)

__all__ = ["BasinComparison", "basin_at_points", "basin_from_q", "cells_at", "compare_masks"]
