"""The compass walker in NumPy float32 (``jaxbasin.baselines.numpy_q.NumpyTwin``): the
dynamics of ``CompassWalker`` (thesis §2.3.1, eqs. 2.30-2.35; docs/systems.md) on component
arrays for the hand-vectorized Q baseline (``numpy_baseline``, the walker's
``BenchPlan.numpy``).

Heel strike: a sign change of g = 2θ - φ over a substep (g0 > 0 >= g1) with θ < 0, φ < 0
at both ends, located by linear interpolation of g, then (like jaxbasin) the partial step
is re-integrated with one RK4 step and one Newton correction on g. Unlike jaxbasin's
Hermite cubic test this misses heel strikes whose dip lies wholly inside one substep (rare,
at the basin edge; acceptable for a throughput baseline). ``tests/test_baselines.py``
checks the decision against ``jaxbasin.simulate.decision.decision_step``.
"""

from __future__ import annotations

import numpy as np

from jaxbasin.baselines.numpy_q import NumpyTwin, numpy_vectorized, rk4
from jaxbasin.baselines.problem import F32, FAIL, GOAL, RUNNING


def walker_field(x, u, slope):
    """Compass-walker vector field on x (4, n) = (θ, φ, θ', φ'), torques u (n,), slope
    (float32 rad): (4, n)."""
    th, ph, dth, dph = x
    s = np.sin(th - slope)
    c = np.cos(th - slope)
    return np.stack([dth, dph, s, s + np.sin(ph) * (dth * dth - c) + u])


def walker_fallen(x, slope, lift_off):
    """(n,) bool: fallen (|θ| > π/2), over-reached (|φ| > π) or, with ``lift_off``, the
    stance foot lifting off (cos(θ - γ) < θ'^2)."""
    th, ph, dth = x[0], x[1], x[2]
    fail = (np.abs(th) > F32(0.5 * np.pi)) | (np.abs(ph) > F32(np.pi))
    if lift_off:
        fail |= np.cos(th - slope) - dth * dth < 0
    return fail


def walker_heel_strike_reset(x):
    """States just after heel strike (eq. 2.34) from states x (4, n) at the strike."""
    th, dth = x[0], x[2]
    c2 = np.cos(F32(2.0) * th)
    return np.stack([-th, F32(-2.0) * th, c2 * dth, c2 * (F32(1.0) - c2) * dth])


def heel_guard(x):
    """g = 2θ - φ (n,): positive before heel strike."""
    return F32(2.0) * x[0] - x[1]


def heel_strike_crossed(x0, x1):
    """(n,) bool: a heel strike over the substep x0 -> x1 (g0 > 0 >= g1, θ < 0 and φ < 0 at
    both ends)."""
    g0, g1 = heel_guard(x0), heel_guard(x1)
    return ((x0[0] < 0) & (x0[1] < 0) & (x1[0] < 0) & (x1[1] < 0)
            & (g0 > 0) & (g1 <= 0))


def slice_to_state(z):
    """Double-stance slice points z (2, n) = (θ, θ') to full states (4, n) (as
    ``CompassWalker.slice_to_state``)."""
    th, dth = z[0], z[1]
    return np.stack([th, F32(2.0) * th, dth, (F32(1.0) - np.cos(F32(2.0) * th)) * dth])


def walker_numpy_twin(walker) -> NumpyTwin:
    """The ``NumpyTwin`` of a ``CompassWalker`` (its slope and lift-off test)."""
    slope = F32(float(walker.slope))
    lift_off = bool(walker.lift_off)

    def field(x, u):
        return walker_field(x, u, slope)

    def terminal(x):
        return np.where(walker_fallen(x, slope, lift_off), FAIL, RUNNING).astype(np.int32)

    def jump(x0, f0, x1, u, h):
        # locate: linear interpolation of g, an RK4 partial step, one Newton step on g
        g0, g1 = heel_guard(x0), heel_guard(x1)
        tau = h * (g0 / (g0 - g1))
        xe = rk4(lambda xx, uu=u: field(xx, uu), x0, tau, f0)
        fe = field(xe, u)
        ge = heel_guard(xe)
        de = F32(2.0) * fe[0] - fe[1]
        dt = -ge / np.where(de == 0, F32(1.0), de)
        dt = np.where(np.isfinite(dt), dt, F32(0.0))
        xe = xe + dt * fe
        return walker_heel_strike_reset(xe), GOAL

    return NumpyTwin(field=field, terminal=terminal, crossed=heel_strike_crossed, jump=jump,
                     start=slice_to_state)


def numpy_baseline(setup, episodes: int, **kw) -> dict:
    """The walker's ``BenchPlan.numpy``: ``numpy_vectorized`` on ``setup`` with the twin of
    its walker (keywords: batch, seed, q, compact)."""
    return numpy_vectorized(setup, walker_numpy_twin(setup.task.system), episodes, **kw)
