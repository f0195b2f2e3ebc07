"""Events where they are hardest to get right (issue 10): heel strikes under strong hip torque,
lift-off just before a strike, and states that start exactly on a guard. References: scipy's
solve_ivp with events (``walker_oracle``, independent of the library) and closed forms."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import walker_oracle as oracle

from jaxbasin.simulate import decision_step, initial_state, integrate
from jaxbasin.systems import FAIL, GOAL, RUNNING, BouncingBall, CompassWalker
from jaxbasin.systems.compass_walker import normal_force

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


def _pd_indices(x, gain, ref, xp):
    """Quantized PD swing-leg torque: nearest of the 19 levels to K(φ_ref - φ) - 2√K φ'."""
    torque = gain * (ref - x[..., 1]) - 2.0 * xp.sqrt(gain) * x[..., 3]
    return xp.clip(xp.round((torque - LEVELS[0]) / (LEVELS[1] - LEVELS[0])), 0,
                   len(LEVELS) - 1).astype(xp.int32)


def test_actuated_replay_agrees_with_scipy():
    """200 episodes of quantized PD swing-leg control (gains 10..200, so the torque often
    saturates at ±15: the strong torques where strikes were lost) from random slice points,
    at learning settings (decisions of 0.3132 τ, four RK4 steps each, float32), against
    scipy with events at rtol 1e-10. Before issue 10's fixes about 15 % of scipy's successes
    came out as FAIL or RUNNING on such trajectories."""
    n, horizon = 200, 10
    rng = np.random.default_rng(2)
    theta, dtheta = rng.uniform(0.05, 0.8, n), rng.uniform(-1.2, 0.0, n)
    gain, ref = rng.uniform(10.0, 200.0, n), rng.uniform(-0.7, -0.2, n)
    x0 = np.asarray(WALKER.slice_to_state(jnp.asarray(theta, jnp.float32),
                                          jnp.asarray(dtheta, jnp.float32)))

    @jax.jit
    def run(x0, gain, ref):
        def one(x, k, r):
            def body(st, _):
                return decision_step(WALKER, st, _pd_indices(st.x, k, r, jnp)), None
            return jax.lax.scan(body, initial_state(x), None, length=horizon)[0].status
        return jax.vmap(one)(x0, gain, ref)

    got = np.asarray(run(jnp.asarray(x0), jnp.asarray(gain, jnp.float32),
                         jnp.asarray(ref, jnp.float32)))
    want = np.zeros(n, int)
    for i in range(n):
        y = x0[i].astype(float)
        for _ in range(horizon):
            status, y, _ = oracle.decision(y, LEVELS[_pd_indices(y, gain[i], ref[i], np)],
                                           float(WALKER.interval))
            if status != RUNNING:
                break
        want[i] = status
    assert (want == GOAL).sum() > 50 and (want == FAIL).sum() > 50  # both outcomes tested
    assert np.mean(got == want) >= 0.995, np.flatnonzero(got != want)
