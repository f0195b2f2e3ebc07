"""Cubic-linear system (thesis §5.1.1, eqs. 5.1–5.2, Fig. 5.1–5.3).

    x1' = -x1 (x1 + a)(x1 - a) + u,     x2' = -x2

Stable nodes (±a, 0), a saddle at the origin. The goal G is the open square of half-width
r = ``goal_radius`` around (a, 0), |x1 - a| < r and |x2| < r (status GOAL); the sink is the
same square around (-a, 0) (status FAIL). Both end an episode. Without control
(simulation 1) the goal's basin is x1 > 0.

The exact controlled basin (``controlled_basin``). Write f(x1) = -x1³ + a² x1. Levels
u in [umin, umax] with umin <= 0 <= umax; no time limit (the learned basin has almost none:
bootstrapping at truncation carries values across episodes, and with the discount 0.95 of
``jaxbasin.systems.cubic.problem`` a reward is still above eps ~90 decisions away, beyond the
27 the slowest basin points need). x2(t) = x2(0) e^{-t} does not depend on u, so the terminal
squares can be entered only after T0 = max(0, ln(|x2(0)| / r)), and |x2| < r ever after.

1. After T0 the question is one-dimensional: reach (a - r, a + r) without crossing the
   sink's interval (-a - r, -a + r). From x1 >= a + r the input umin <= 0 gives
   x1' = f + umin < 0 (f < 0 for x1 > a): x1 falls into the goal. From x1 < a - r the state
   must move right, which needs f + umax > 0 on the way; f + umax has its local minimum
   -2a³/(3√3) + umax at x1 = -a/√3, so rightward motion is blocked at the largest negative
   root x_c of f + umax = 0 (``controlled_basin_edge``; none, x_c = -inf, when umax exceeds
   the dip 2a³/(3√3) ≈ 0.385 for a = 1), and the sink blocks at -a + r. Reachable set after
   T0: x1 > L with L = max(x_c, -a + r).
2. Before T0 no terminal set can be entered, and what matters is x1(T0) > L. The x1 flow
   is scalar and increasing in u, so by the comparison theorem for scalar ODEs the constant
   maximum push u = umax gives the largest x1(T0) of every admissible input (piecewise
   constant or not); and umax is itself a level held over whole decisions. Hence **u = umax
   is optimal** up to T0, and the basin is the set of x(0) whose max-push path has
   x1(T0) >= L (and x1(0) > x_c). Leaving the window [-2, 2]² of the experiments ends
   nothing (the grid clips states to its boundary cells), so the paths are not cut there.

For umax <= 0.385 the sink lies left of x_c and the basin is the half-plane x1 > x_c. Above
it the basin is x1 > -a + r less the sink's *shadow*: the points left of -a + r whose
max-push path has not got past -a + r by the time |x2| falls below r,
t(x1 -> -a + r) > T0 (``max_push_time``, in closed form). At a = 1, r = 0.15, umax = 0.5
that is 95.25 % of the 80 × 80 raster of ``cubic_setup``.

Our defaults (the thesis gives none): a = 1, decision interval 0.25, 4 RK4 steps, goal
radius 0.15, five input levels on [-0.5, 0.5]; ``controls=(0.0,)`` is simulation 1.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import (
    FAIL,
    GOAL,
    RUNNING,
    check_positive_int,
    check_range,
    control_levels,
)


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
    controls: tuple[float, ...] = static_field(control_levels(-0.5, 0.5, 5))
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
    """x_c: where rightward motion under the largest input is blocked, the largest negative
    root of -x³ + a² x + umax = 0 (0 when umax <= 0: the saddle). Returns -inf when umax
    exceeds the flow's dip 2a³/(3√3): then the flow never blocks, but the sink still does
    (the basin is ``controlled_basin``, not the whole window)."""
    if umax <= 0:
        return 0.0
    if umax > 2 * a**3 / (3 * np.sqrt(3)):
        return -np.inf
    roots = np.roots([-1.0, 0.0, a * a, umax])
    real = roots[np.abs(roots.imag) < 1e-9].real
    return float(np.max(real[real < 0]))


def max_push_time(a: float, umax: float, x_from, x_to) -> np.ndarray:
    """Time for x1' = -x1³ + a² x1 + umax to carry x1 from ``x_from`` up to ``x_to``
    (broadcast arrays, x_from <= x_to; time units of the system), in closed form:

        t = ∫ dx / (-(x - ρ1)(x - ρ2)(x - ρ3)) = -Σ_k c_k [log(x - ρ_k)],
        c_k = 1 / Π_{j≠k} (ρ_k - ρ_j),

    with ρ_k the roots of x³ - a² x - umax (partial fractions). The principal complex log
    is continuous along a real segment with no root on it (a complex root's x - ρ keeps its
    imaginary part; a real one's keeps its sign), so the sum is exact. Requires
    f + umax > 0 on [x_from, x_to] (no root there; ValueError otherwise) and distinct roots
    (umax != 2a³/(3√3)). Independent of the library's integrator."""
    x_from, x_to = np.broadcast_arrays(np.asarray(x_from, float), np.asarray(x_to, float))
    if np.any(x_from > x_to):
        raise ValueError("max_push_time needs x_from <= x_to")
    rho = np.roots([1.0, 0.0, -a * a, -umax]).astype(complex)
    for k, r in enumerate(rho):
        if abs(r.imag) < 1e-12 and np.any((x_from <= r.real) & (r.real <= x_to)):
            raise ValueError(f"the max-push flow stops at x1 = {r.real:.6g} inside the "
                             "segment: the time is infinite")
        if np.min(np.abs(np.delete(rho, k) - r)) < 1e-9:
            raise ValueError("max_push_time needs distinct roots (umax at the dip)")
    t = np.zeros(x_from.shape, complex)
    for k in range(3):
        c = 1.0 / np.prod([rho[k] - rho[j] for j in range(3) if j != k])
        t -= c * (np.log(x_to - rho[k] + 0j) - np.log(x_from - rho[k] + 0j))
    return t.real


def controlled_basin(a: float, umax: float, goal_radius: float, x1, x2) -> np.ndarray:
    """Exact basin of the goal square (bool, broadcast shape of ``x1``, ``x2``) for inputs
    on [umin, umax] with umin <= 0 <= umax, no time limit (module docstring): the max-push
    path must have x1 >= L = max(x_c, -a + r) by T0 = max(0, ln(|x2| / r)), the time |x2|
    falls below r, and start right of x_c. umax = 0 gives x1 > 0 (simulation 1)."""
    x1, x2 = np.broadcast_arrays(np.asarray(x1, float), np.asarray(x2, float))
    r = float(goal_radius)
    x_c = controlled_basin_edge(a, umax)
    lo = max(x_c, -a + r)
    if lo == x_c:  # the sink lies behind the blocking point: a half-plane
        return x1 > x_c
    t0 = np.log(np.maximum(np.abs(x2), r) / r)
    behind = x1 < lo
    moving = behind & (x1 > x_c)
    t = np.full(x1.shape, np.inf)
    t[moving] = max_push_time(a, umax, x1[moving], lo)
    return (x1 > x_c) & (~behind | (t <= t0))
