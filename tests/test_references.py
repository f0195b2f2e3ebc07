"""The controlled cubic reference (sink as a terminal set) against independent scipy
computations: quadrature of the max-push time, per-point solve_ivp with terminal events for
the goal and sink squares, and other inputs than the max push from inside the sink's shadow."""

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from jaxbasin.systems.cubic.dynamics import (
    CubicLinear,
    controlled_basin,
    controlled_basin_edge,
    max_push_time,
)
from jaxbasin.systems.cubic.problem import cubic_setup
from jaxbasin.systems.cubic.reference import cubic_reference

A, R = 1.0, 0.15


def _crossings():
    """Smooth event functions whose zeros are where a path can enter a square: |x2| = R
    (x2² - R², falling), and the four lines x1 = ±A ± R. x1 is monotone on a constant-input
    segment (a scalar autonomous ODE) and x2² decreases, so each is crossed at most once per
    segment and solve_ivp's sign test finds it. (A Chebyshev-distance event misses short
    passages through a corner: it dips below zero and back inside one step.)"""
    def band(t, z):
        return z[1] * z[1] - R * R
    band.direction = -1
    lines = []
    for c in (-A - R, -A + R, A - R, A + R):
        def line(t, z, c=c):
            return z[0] - c
        lines.append(line)
    return [band, *lines]


def _inside(y, centre):
    return abs(y[0] - centre) < R and abs(y[1]) < R


def _run(y, t, u, t_end, rtol, stop_at=None, chunk=3.0):
    """Integrate one constant-input segment, ``chunk`` time units at a time. Returns
    (outcome, t, y): 'goal' / 'sink' at the first entry of a square, else None with the
    state at ``t_end`` or where x1 reaches ``stop_at`` (rising)."""
    events = _crossings()
    if stop_at is not None:
        def reach(t, z):
            return z[0] - stop_at
        reach.terminal, reach.direction = True, 1
        events.append(reach)
    while t < t_end:
        sol = solve_ivp(lambda _t, z: [-z[0] ** 3 + A * A * z[0] + u, -z[1]],
                        (t, min(t + chunk, t_end)), y, rtol=rtol, atol=1e-12, events=events)
        hits = sorted((te, k, tuple(ye)) for k in range(5) for te, ye in
                      zip(sol.t_events[k], sol.y_events[k], strict=True))
        for te, k, ye in hits:
            # On the crossed line itself, test the other coordinate (strictly inside).
            if k == 0 and (abs(ye[0] - A) < R or abs(ye[0] + A) < R):
                return ("goal" if abs(ye[0] - A) < R else "sink"), te, ye
            if k > 0 and abs(ye[1]) < R:
                return ("goal" if k > 2 else "sink"), te, ye
        t, y = sol.t[-1], sol.y[:, -1]
        if sol.status == 1:  # reached stop_at
            break
    return None, t, y


def _start(y):
    return "goal" if _inside(y, A) else "sink" if _inside(y, -A) else None


def scipy_status(x0, inputs, interval=0.25, t_end=40.0, rtol=1e-10):
    """'goal' / 'sink' / 'running' of x1' = -x1³ + x1 + u, x2' = -x2 from x0 under the
    piecewise-constant ``inputs`` (one per ``interval``, the last one held to ``t_end``),
    by solve_ivp with the entry events of ``_crossings``, one segment per input."""
    y, t = np.asarray(x0, float), 0.0
    if _start(y):
        return _start(y)
    for k, u in enumerate(inputs):
        stop = t_end if k == len(inputs) - 1 else t + interval
        out, t, y = _run(y, t, u, stop, rtol)
        if out:
            return out
    return "running"


def push_then_hold(x0, umax, t_end=40.0, rtol=1e-8):
    """The controller of the derivation: u = umax until x1 reaches a, then u = 0 (x1 then
    relaxes to a inside the goal's x1 range while x2 decays). Needed because the constant
    max push settles at x1 = 1.19 > a + r and can pass the goal before |x2| < r."""
    y, t = np.asarray(x0, float), 0.0
    if _start(y):
        return _start(y)
    if y[0] < A:
        out, t, y = _run(y, t, umax, t_end, rtol, stop_at=A)
        if out:
            return out
        if y[0] < A - 1e-9:
            return "running"
    out, _, _ = _run(y, t, 0.0, t_end, rtol)
    return out or "running"


@pytest.mark.parametrize("x0, x1", [(-2.0, -0.85), (-1.5, -1.1), (-0.9, -0.85), (0.3, 0.85)])
def test_max_push_time_matches_quadrature(x0, x1):
    want, err = quad(lambda x: 1.0 / (-x ** 3 + x + 0.5), x0, x1, epsabs=1e-13, epsrel=1e-13)
    assert err < 1e-10
    np.testing.assert_allclose(max_push_time(A, 0.5, x0, x1), want, rtol=1e-10)


def test_max_push_time_refuses_a_blocked_segment():
    xc = controlled_basin_edge(A, 0.3)  # the flow stops at x_c < 0
    with pytest.raises(ValueError, match="infinite"):
        max_push_time(A, 0.3, -0.9, 0.0)
    assert max_push_time(A, 0.3, xc + 0.01, 0.0) > 0


def test_controlled_reference_matches_per_point_solve_ivp():
    """The setup's reference (80 x 80 raster) against a plain scipy loop under the
    derivation's controller (``push_then_hold``): every point outside the reference, every
    point next to one (the shadow's edge, both sides), and every 10th point of the rest."""
    setup = cubic_setup(passive=False, episodes=1)
    ref = setup.reference
    x1, x2 = setup.axes["x1"], setup.axes["x2"]
    umax = max(setup.task.system.controls)
    outside = ~ref
    picked = outside.copy()
    for di in (-1, 0, 1):  # the ring of neighbours around the outside points
        for dj in (-1, 0, 1):
            picked |= np.roll(np.roll(outside, di, 0), dj, 1)
    picked[::10, ::10] = True
    for i, j in np.argwhere(picked):
        got = push_then_hold((x1[i], x2[j]), umax)
        assert (got == "goal") == ref[i, j], (x1[i], x2[j], got)
    # The audit's count (issue 10): 95.25 % of the raster.
    assert outside.sum() == 304 and ref.mean() == 0.9525
    # Not the old "whole window": the sink and its shadow are out.
    assert not ref[np.abs(x1 + A) < R][:, np.abs(x2) < R].any()


@pytest.mark.parametrize("x0", [(-1.975, 0.025), (-1.5, -0.2), (-1.2, 0.1), (-1.9, 0.3)])
def test_shadow_points_reach_no_goal_under_any_input(x0):
    """Inside the shadow: the max push ends in the sink (FAIL); every constant level and
    random level sequences (0.25 s decisions) never reach the goal; a max-push path from
    the same x1 with |x2| large enough to clear the sink does reach it."""
    cubic = CubicLinear()
    assert not cubic_reference(cubic, x0[0], x0[1])
    assert push_then_hold(x0, max(cubic.controls)) == "sink"
    for u in cubic.controls:
        assert scipy_status(x0, [u]) != "goal", u
    rng = np.random.default_rng(abs(hash(x0)) % 2**32)
    for _ in range(6):
        seq = list(rng.choice(cubic.controls, 40)) + [max(cubic.controls)]
        assert scipy_status(x0, seq) != "goal"
    far = (x0[0], 2.0)
    assert cubic_reference(cubic, *far) and push_then_hold(far, max(cubic.controls)) == "goal"


def test_passive_and_weak_control_are_half_planes_and_bad_levels_are_refused():
    x1, x2 = np.meshgrid(np.linspace(-2, 2, 41), np.linspace(-2, 2, 41), indexing="ij")
    np.testing.assert_array_equal(cubic_reference(CubicLinear(controls=(0.0,)), x1, x2),
                                  x1 > 0)
    weak = CubicLinear(controls=(-0.3, 0.0, 0.3))  # below the dip 0.385: blocked at x_c
    xc = controlled_basin_edge(A, 0.3)
    np.testing.assert_array_equal(cubic_reference(weak, x1, x2), x1 > xc)
    for x in ((xc + 0.02, 0.0), (xc + 0.02, 1.9)):  # just right of x_c: the push gets there
        assert scipy_status(x, [0.3], t_end=200.0) == "goal"
    assert scipy_status((xc - 0.02, 1.9), [0.3], t_end=200.0) != "goal"
    with pytest.raises(ValueError, match="both sides of 0"):
        cubic_reference(CubicLinear(controls=(0.1, 0.5)), x1, x2)
    assert controlled_basin(A, 0.5, R, 0.0, 0.0)  # broadcasting scalars
