"""The cubic system's exact basins, from its closed form alone, never from a learned
table (thesis §5.3.1; the max-push paths of ``jaxbasin.systems.cubic.dynamics``)."""

from __future__ import annotations

import numpy as np

from .dynamics import CubicLinear, controlled_basin


def cubic_reference(cubic: CubicLinear, x1, x2) -> np.ndarray:
    """Exact basin of the goal square around (a, 0) at points (x1, x2) (broadcast arrays;
    bool of their shape), with the sink square around (-a, 0) as a FAIL terminal set and no
    time limit (``jaxbasin.systems.cubic.dynamics.controlled_basin``; the module docstring there
    derives why the constant push u = max(controls) is optimal). The passive system
    (controls (0,)) gives x1 > 0. Needs min(controls) <= 0 <= max(controls) (ValueError).

    The learning task tests the terminal sets at the end of each RK4 substep
    (interval / substeps = 1/16 time unit), not continuously: a path that cuts the sink's
    corner between two tests is not stopped there. This reference is the continuous-time
    basin (§5.1.1's system as written)."""
    umin, umax = float(min(cubic.controls)), float(max(cubic.controls))
    if not umin <= 0.0 <= umax:
        raise ValueError(f"cubic_reference needs input levels on both sides of 0 "
                         f"(min <= 0 <= max), got {tuple(cubic.controls)}")
    return controlled_basin(float(cubic.a), umax, float(cubic.goal_radius), x1, x2)
