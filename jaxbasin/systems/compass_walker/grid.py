"""The thesis's grid of the compass walker's state space (thesis §5.2.1)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from jaxbasin.core.grid import Grid, graded_grid

#: Thesis discretization of the compass walker (§5.2.1): θ 24 cells on ±7π/12, φ 24 on
#: ±7π/6, θ' and φ' 17 on ±1.5.
THESIS_WALKER_COUNTS = (24, 24, 17, 17)


THESIS_WALKER_HALF_WIDTHS = (7 * np.pi / 12, 7 * np.pi / 6, 1.5, 1.5)


def thesis_walker_grid(counts: Sequence[int] = THESIS_WALKER_COUNTS) -> Grid:
    """The thesis's compass-walker grid (ranges and counts; spacing by ``graded_grid``)."""
    return graded_grid(THESIS_WALKER_HALF_WIDTHS, counts)
