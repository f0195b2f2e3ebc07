"""Cubic-linear system (thesis §5.1.1, eqs. 5.1–5.2, Fig. 5.1–5.3).

    x1' = -x1 (x1 + a)(x1 - a) + u,     x2' = -x2

Stable nodes (±a, 0), a saddle at the origin. The goal G is a square neighbourhood of
(a, 0) with half-width ``goal_radius``; the sink is the same neighbourhood of (-a, 0) (status
FAIL). Without control (simulation 1) the goal's basin is x1 > 0. With a constant input u the
x1 flow -x1³ + a² x1 + u has its local minimum -2a³/(3√3) + u at x1 = -a/√3, so:

- if umax > 2a³/(3√3) (≈ 0.385 for a = 1) every x1 can be driven to a: the basin is the
  whole window;
- otherwise the best controller (u = umax left of a) is blocked at the largest root x_c < 0
  of -x³ + a² x + umax = 0 and the basin is x1 > x_c (see ``controlled_basin_edge``).

x2 decays on its own and does not enter the basin. Our defaults (the thesis gives none):
a = 1, decision interval 0.25, 4 RK4 steps, goal radius 0.15, five input levels on
[-0.5, 0.5]; ``controls=(0.0,)`` is simulation 1.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jaxbasin.pytree import pytree_dataclass, static_field
from jaxbasin.systems.base import FAIL, GOAL, RUNNING, check_positive_int, check_range, levels


@pytree_dataclass
class CubicLinear:
    """Cubic-linear system parameters (a pytree).

    Args:
      a: equilibrium offset, > 0.
      controls: input levels (static); ``(0.0,)`` for the passive system.
      goal_radius: half-width of the square goal (and sink) neighbourhoods, in (0, a).
      interval, substeps: decision interval and RK4 steps per decision (static).
    """

    a: float = 1.0
    goal_radius: float = 0.15
    interval: float = 0.25
    controls: tuple[float, ...] = static_field(levels(-0.5, 0.5, 5))
    substeps: int = static_field(4)

    n_state = 2
    state_names = ("x1", "x2")
    terminal_events = ()

    def __post_init__(self):
        check_range("a", self.a, 0.0, 100.0, low_open=True)
        check_range("goal_radius", self.goal_radius, 0.0, self.a, low_open=True, high_open=True)
        check_range("interval", self.interval, 0.0, 100.0, low_open=True)
        check_positive_int("substeps", self.substeps)
        if len(self.controls) < 1:
            raise ValueError("controls must hold at least one level, got ()")
        for u in self.controls:
            check_range("controls", u, -1e6, 1e6)

    @property
    def actions(self):
        return jnp.asarray(self.controls)

    def vector_field(self, x, u, mode):
        x1, x2 = x[0], x[1]
        return jnp.stack([-x1 * (x1 + self.a) * (x1 - self.a) + u, -x2])

    def guards(self, x, mode):
        return jnp.zeros((0,), x.dtype)

    def guard_enabled(self, x, mode):
        return jnp.zeros((0,), bool)

    def reset(self, x, mode, event):
        return x, mode, jnp.asarray(RUNNING, jnp.int32)

    def terminal(self, x, mode):
        near = lambda c: (jnp.abs(x[0] - c) < self.goal_radius) & (  # noqa: E731
            jnp.abs(x[1]) < self.goal_radius
        )
        return jnp.where(near(self.a), GOAL, jnp.where(near(-self.a), FAIL, RUNNING)).astype(
            jnp.int32
        )


def controlled_basin_edge(a: float, umax: float) -> float:
    """x_c such that the goal (a, 0) is reachable exactly from x1 > x_c with |u| <= umax.

    Returns -inf when umax exceeds the flow's dip 2a³/(3√3) (then every x1 is in the basin).
    Derived from the 1-D x1 dynamics (module docstring); used as the analytic reference.
    """
    if umax <= 0:
        return 0.0
    if umax > 2 * a**3 / (3 * np.sqrt(3)):
        return -np.inf
    roots = np.roots([-1.0, 0.0, a * a, umax])
    real = roots[np.abs(roots.imag) < 1e-9].real
    return float(np.max(real[real < 0]))
