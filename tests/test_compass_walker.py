"""Compass walker against Garcia et al. (1998) and an independent scipy integration."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from walker_oracle import passive_step_map

from jaxbasin.core.system import FAIL, GOAL
from jaxbasin.simulate import initial_state, integrate, integrate_until_stop
from jaxbasin.systems.compass_walker.dynamics import CompassWalker, normal_force
from jaxbasin.systems.compass_walker.gait import find_period_one_gait, step_map

GAMMA = 0.009


def scipy_step(z, gamma=GAMMA):
    """Reference step map written independently of the library: solve_ivp, rtol 1e-11,
    max_step 0.01 (``walker_oracle.passive_step_map``)."""
    return passive_step_map(z, gamma, rtol=1e-11, max_step=0.01)


@pytest.fixture(scope="module")
def gait():
    with jax.enable_x64(True):
        yield find_period_one_gait(CompassWalker(slope=GAMMA, torques=(0.0,)), h=0.01)


def test_gait_matches_garcia_and_spec(gait):
    # Garcia et al. 1998 print θ* = 0.2003, θ'* = -0.1998 (4 digits); docs/systems.md gives the
    # scipy 1e-12 values to 10 digits. RK4 at h = 0.01 has global error ~h^4 = 1e-8.
    assert abs(gait.theta - 0.2003) < 5e-5 and abs(gait.dtheta + 0.1998) < 5e-5
    assert abs(gait.theta - 0.2003109005) < 1e-8
    assert abs(gait.dtheta + 0.1998324730) < 1e-8
    assert abs(gait.state[3] + 0.0158230) < 1e-7  # φ'* = (1 - cos 2θ*) θ'*
    assert abs(gait.period - 3.8824638) < 1e-6


def test_gait_is_a_fixed_point_of_the_scipy_map(gait):
    z_next, period = scipy_step((gait.theta, gait.dtheta))
    np.testing.assert_allclose(z_next, [gait.theta, gait.dtheta], atol=1e-8)
    assert abs(period - gait.period) < 1e-7


def test_gait_eigenvalues(gait):
    """Exact eigenvalues -0.19010 ± 0.55760i (docs/systems.md), and a central-difference Jacobian of
    the scipy map (step 1e-5, so accurate to ~1e-6 given the 1e-11 integration)."""
    ev = np.sort_complex(gait.eigenvalues)
    np.testing.assert_allclose(ev, [-0.19010 - 0.55760j, -0.19010 + 0.55760j], atol=2e-5)
    d = 1e-5
    z = np.array([gait.theta, gait.dtheta])
    jac = np.column_stack([(scipy_step(z + d * e)[0] - scipy_step(z - d * e)[0]) / (2 * d)
                           for e in np.eye(2)])
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(jac)), ev, atol=1e-5)


def test_step_map_float32_agrees_with_float64():
    """float32 (the default, used for learning) keeps the step map to ~1e-5: far below the
    thesis grid's cell size (~0.1), so cells are assigned the same."""
    walker = CompassWalker(torques=(0.0,))
    z32, t32, _ = jax.jit(lambda z: step_map(walker, z, 0.05))(jnp.asarray([0.25, -0.3]))
    with jax.enable_x64(True):
        z64, t64, _ = jax.jit(lambda z: step_map(walker, z, 0.05))(
            jnp.asarray([0.25, -0.3], jnp.float64))
    np.testing.assert_allclose(np.asarray(z32), np.asarray(z64), atol=2e-5)
    assert abs(float(t32) - float(t64)) < 1e-4


def test_heel_strike_maps_onto_the_double_stance_slice():
    walker = CompassWalker(torques=(0.0,))
    z, _, status = step_map(walker, jnp.asarray([0.2, -0.2]), 0.05)
    assert int(status) == GOAL
    st = integrate_until_stop(walker, initial_state(walker.slice_to_state(0.2, -0.2)),
                              0.0, 0.05, 1000)
    x = np.asarray(st.x)
    np.testing.assert_allclose(x[1], 2 * x[0], atol=1e-6)  # φ+ = 2θ+
    np.testing.assert_allclose(x[3], (1 - np.cos(2 * x[0])) * x[2], atol=1e-6)


def test_lift_off_switch():
    """A fast stance leg (θ'^2 > cos(θ - γ)) runs: FAIL with lift_off, not without."""
    x0 = CompassWalker().slice_to_state(0.3, -1.2)  # 1.44 > cos(0.291) = 0.958
    for lift_off, expected_fail in ((True, True), (False, False)):
        walker = CompassWalker(torques=(0.0,), lift_off=lift_off)
        st = integrate_until_stop(walker, initial_state(x0), 0.0, 0.05, 1)  # one step
        assert (int(st.status) == FAIL) == expected_fail


def test_near_edge_heel_strike_is_not_missed_with_coarse_steps(x64):
    """Near the basin edge φ - 2θ dips below zero for < 0.1 τ; a coarse step (0.15 τ) that
    spans the whole dip must still find the strike, at the time scipy finds it."""
    walker = CompassWalker(torques=(0.0,))
    # Found by a scipy scan: from (0.32, -0.3451) φ - 2θ (θ, φ < 0) dips below zero for about
    # 0.065 τ before the strike at t ≈ 2.631; 0.0001 further out there is no strike at all.
    z = (0.32, -0.3451)
    z_ref, t_ref = scipy_step(z)
    z_next, t, status = step_map(walker, jnp.asarray(z, jnp.float64), 0.15)
    assert int(status) == GOAL
    # h = 0.15 RK4 is accurate to ~1e-4 here (the h = 0.01 run agrees with scipy to 1e-7).
    assert abs(float(t) - t_ref) < 1e-3
    np.testing.assert_allclose(np.asarray(z_next), z_ref, atol=1e-3)


def test_lift_off_at_the_start_is_not_escaped():
    """(0.3, -1.0) unloads the stance foot at once (1.0 > cos(0.291) = 0.958); one RK4 step
    later the normal force is positive again, so a check at step ends alone would miss it."""
    walker = CompassWalker(torques=(0.0,))
    x0 = walker.slice_to_state(0.3, -1.0)
    assert float(normal_force(walker, x0)) < 0
    st = integrate(walker, initial_state(x0), 0.0, walker.interval / 4, 1)
    assert int(st.status) == FAIL
    assert float(st.t) == 0.0  # failed before moving
