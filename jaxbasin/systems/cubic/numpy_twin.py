"""The cubic-linear system in NumPy float32 (``jaxbasin.baselines.numpy_q.NumpyTwin``):
x1' = -x1 (x1 + a)(x1 - a) + u, x2' = -x2, goal and sink squares of half-width r around
(a, 0) and (-a, 0) (thesis §5.1.1; ``CubicLinear``), for the hand-vectorized Q baseline
(``numpy_baseline``, the cubic problem's ``BenchPlan.numpy``). No events.
"""

from __future__ import annotations

import numpy as np

from jaxbasin.baselines.numpy_q import NumpyTwin, numpy_vectorized
from jaxbasin.baselines.problem import F32, FAIL, GOAL, RUNNING


def cubic_field(x, u, a):
    """The vector field on x (2, n) under controls u (n,), a float32: (2, n)."""
    x1, x2 = x
    return np.stack([-x1 * (x1 + a) * (x1 - a) + u, -x2])


def cubic_status(x, a, r):
    """Status (n,) int32 of states x (2, n): GOAL in the square of half-width r around
    (a, 0), FAIL in the one around (-a, 0), else RUNNING."""
    near = lambda c: (np.abs(x[0] - c) < r) & (np.abs(x[1]) < r)  # noqa: E731
    return np.where(near(a), GOAL, np.where(near(-a), FAIL, RUNNING)).astype(np.int32)


def cubic_numpy_twin(cubic) -> NumpyTwin:
    """The ``NumpyTwin`` of a ``CubicLinear`` (its a and goal radius)."""
    a, r = F32(float(cubic.a)), F32(float(cubic.goal_radius))

    def field(x, u):
        return cubic_field(x, u, a)

    def terminal(x):
        return cubic_status(x, a, r)

    return NumpyTwin(field=field, terminal=terminal)


def numpy_baseline(setup, episodes: int, **kw) -> dict:
    """The cubic problem's ``BenchPlan.numpy``: ``numpy_vectorized`` on ``setup`` with the
    twin of its system (keywords: batch, seed, q, compact)."""
    return numpy_vectorized(setup, cubic_numpy_twin(setup.task.system), episodes, **kw)
