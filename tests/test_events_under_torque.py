"""Events where they are hardest to get right (issue 10): heel strikes under strong hip torque,
lift-off just before a strike, and states that start exactly on a guard. References: scipy's
solve_ivp with events (``walker_oracle``, independent of the library) and closed forms."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import walker_oracle as oracle
import walker_replay

from jaxbasin.core.system import FAIL, GOAL, RUNNING
from jaxbasin.simulate import decision_step, initial_state, integrate
from jaxbasin.systems.bouncing_ball.dynamics import BouncingBall
from jaxbasin.systems.compass_walker.dynamics import CompassWalker, normal_force

WALKER = CompassWalker()
LEVELS = np.asarray(WALKER.torques)
LOW, HIGH = 0, len(LEVELS) - 1  # torque indices of -15 and +15


def _run(walker, theta, dtheta, actions):
    step = jax.jit(lambda st, a: decision_step(walker, st, a))
    st = initial_state(walker.slice_to_state(jnp.float32(theta), jnp.float32(dtheta)))
    for a in actions:
        st = step(st, a)
        if int(st.status) != RUNNING:
            break
    return st


def test_heel_strike_where_theta_changes_sign_inside_the_step():
    """Torques -15, +15, +15 from (0.560, -0.876): scipy strikes at t = 0.8831 τ with
    θ = -0.0927. Testing θ < 0 at the step's ends lost this strike (θ > 0 at the strike
    step's start) and the foot passed through the slope (FAIL at t = 1.41)."""
    actions = [LOW, HIGH, HIGH, HIGH, HIGH]
    want, t_want = oracle.episode(np.asarray(WALKER.slice_to_state(0.560, -0.876), float),
                                  LEVELS[actions], float(WALKER.interval))
    assert want == GOAL and t_want == pytest.approx(0.8831, abs=1e-4)
    st = _run(WALKER, 0.560, -0.876, actions)
    assert int(st.status) == GOAL
    assert float(st.t) == pytest.approx(t_want, abs=1e-4)
    assert float(st.x[0]) == pytest.approx(0.0927, abs=1e-3)  # θ+ = -θ-


def test_lift_off_just_before_a_strike_is_a_failure():
    """(0.1332, -0.8156), torques -15, +15, +15: scipy lifts off at t = 0.7274 τ, before the
    strike at 0.7806. The strike used to win over the step-end test and count as GOAL."""
    actions = [LOW, HIGH, HIGH, HIGH]
    want, t_want = oracle.episode(np.asarray(WALKER.slice_to_state(0.1332, -0.8156), float),
                                  LEVELS[actions], float(WALKER.interval))
    assert want == FAIL and t_want == pytest.approx(0.7274, abs=1e-3)
    st = _run(WALKER, 0.1332, -0.8156, actions)
    assert int(st.status) == FAIL
    assert float(normal_force(WALKER, st.x)) < 0  # it stopped at the strike it never made
    # Without the lift-off test the same trajectory is a step.
    free = CompassWalker(lift_off=False)
    assert int(_run(free, 0.1332, -0.8156, actions).status) == GOAL


@pytest.mark.parametrize("eps", [0.5, 0.9, 1.0])
def test_ball_on_the_floor_moving_down_bounces(x64, eps):
    """x = 0, x' = -1 is on the guard, moving inward: an impact at once (it used to fall
    through the floor: x = -0.149 after 0.1 s). Closed form after 0.1 s: x = ε t - g t²/2."""
    ball = BouncingBall(restitution=eps, goal_speed=100.0)
    for x0 in (0.0, 1e-12):
        st = integrate(ball, initial_state(jnp.asarray([x0, -1.0])), 0.0, 0.1, 10)
        assert int(st.events) == 1
        t, g = 0.1, ball.gravity
        assert float(st.x[0]) == pytest.approx(eps * t - 0.5 * g * t * t, abs=1e-9)
        assert float(st.x[1]) == pytest.approx(eps - g * t, abs=1e-9)


def test_ball_at_rest_on_the_floor_sticks(x64):
    """x = 0, x' = 0 under gravity accelerates into the floor: an impact at once, whose
    rebound speed is 0, so the ball sticks (FAIL) instead of falling through."""
    ball = BouncingBall(restitution=0.8, goal_speed=100.0)
    st = integrate(ball, initial_state(jnp.asarray([0.0, 0.0])), 0.0, 0.1, 10)
    assert int(st.status) == FAIL and int(st.events) == 1
    assert float(st.x[0]) == 0.0


def test_ball_on_the_floor_moving_up_is_no_event(x64):
    ball = BouncingBall(restitution=0.5, goal_speed=100.0)
    st = integrate(ball, initial_state(jnp.asarray([0.0, 1.0])), 0.0, 0.1, 10)
    assert int(st.events) == 0
    assert float(st.x[0]) == pytest.approx(0.1 - 0.5 * ball.gravity * 0.01, abs=1e-9)


def test_actuated_replay_agrees_with_scipy():
    """200 episodes of quantized PD swing-leg control (``walker_replay``) against scipy with
    events at rtol 1e-10. Before issue 10's fixes about 15 % of scipy's successes came out as
    FAIL or RUNNING on such trajectories (4.7 % of all 1,500 in benchmarks/replay_walker.py)."""
    r = walker_replay.replay(200)
    got, want = r["got"], r["want"]
    assert (want == GOAL).sum() > 50 and (want == FAIL).sum() > 50  # both outcomes tested
    assert np.mean(got == want) >= 0.995, np.flatnonzero(got != want)
