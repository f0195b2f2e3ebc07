"""The hybrid integrator against closed forms: bouncing-ball impacts, apexes, Zeno, dips."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbasin.core.system import HALT, ZENO
from jaxbasin.simulate import IntegratorSettings, initial_state, integrate, integrate_until_stop
from jaxbasin.simulate.hybrid import first_downward_root
from jaxbasin.systems.bouncing_ball.dynamics import BouncingBall
from jaxbasin.systems.multi_surface_ball.dynamics import MultiSurfaceBall

G = 9.81


def impact_times(h0, eps, n):
    """Closed form: first fall sqrt(2 h0/g), then flights of 2 v_k / g with v_k = ε^k v0."""
    v = math.sqrt(2 * G * h0)
    t = math.sqrt(2 * h0 / G)
    times = [t]
    for _ in range(n - 1):
        v *= eps
        t += 2 * v / G
        times.append(t)
    return np.array(times)


def apex_heights(ball, h0, surface, n, locate="rk4", h=1e-2):
    """Apex heights of a multi-surface ball left alone on one surface, by simulation."""
    settings = IntegratorSettings(locate=locate)
    run = jax.jit(lambda st: integrate_until_stop(ball, st, 0.0, h, 100_000, settings))
    st = initial_state(jnp.asarray([h0, 0.0]), mode=surface)
    heights = []
    for _ in range(n):
        st = run(st)
        assert int(st.status) == HALT
        heights.append(float(st.x[0]))
        st = st.__class__(st.x, st.mode, jnp.asarray(0, jnp.int32), st.t, st.events)
    return np.array(heights)


@pytest.mark.parametrize("surface", [0, 1, 2])
def test_apex_heights_follow_eps_squared(x64, surface):
    ball = MultiSurfaceBall()
    eps = ball.restitutions[surface]
    got = apex_heights(ball, 5.0, surface, 4)
    want = 5.0 * eps ** (2 * np.arange(1, 5))
    # Ballistic flight is a quadratic in t, which RK4 and the cubic event model reproduce
    # exactly: what is left is float64 round-off, far below the 1e-6 the issue asks for.
    np.testing.assert_allclose(got, want, rtol=1e-6)


@pytest.mark.parametrize("h0", [1e-6, 1e-5, 1e-3, 1e-2])
def test_bounce_and_apex_inside_the_first_step(h0):
    """A ball dropped from rest just above the floor bounces and peaks within one step of
    0.05 s (the connect experiment's flights start at rest). With a secant start the
    cubic's root lay far from the impact and the next apex came out 20× too high from
    1e-5 m; the quadratic-model start is exact for this guard (float32, default settings)."""
    ball = MultiSurfaceBall()
    for surface in range(3):
        (height,) = apex_heights(ball, h0, surface, 1, h=0.05)
        want = ball.restitutions[surface] ** 2 * h0
        assert height == pytest.approx(want, rel=1e-4), (surface, height / want)


def test_without_location_apex_error_is_order_h(x64):
    """Contrast: applying events at the end of the detecting step costs O(h) in the apex."""
    ball = MultiSurfaceBall()
    got = apex_heights(ball, 5.0, 0, 4, locate="off")
    want = 5.0 * 0.64 ** np.arange(1, 5)
    rel = np.abs(got - want) / want
    assert rel.max() > 1e-3  # orders of magnitude worse than located events (1e-6 above)


def collect_impacts(ball, h0, t_end, h, locate):
    """Impact times from a record of the event counter along a fine output grid."""
    settings = IntegratorSettings(locate=locate)
    state = initial_state(jnp.asarray([h0, 0.0]))
    step = jax.jit(lambda s: integrate(ball, s, 0.0, h, 1, settings))
    times, n = [], 0
    while float(state.t) < t_end - 1e-12:
        state = step(state)
        if int(state.events) > n:
            # The impact instant from the state after it (exact for ballistic flight):
            # rebound speed v+ = sqrt(v^2 + 2 g x), and t - t_imp = (v+ - v) / g.
            x, v = float(state.x[0]), float(state.x[1])
            times.append(float(state.t) - (math.sqrt(v * v + 2 * G * x) - v) / G)
            n = int(state.events)
    return np.array(times)


def test_impact_times_match_closed_form(x64):
    ball = BouncingBall(restitution=0.9, goal_speed=math.inf)
    got = collect_impacts(ball, 1.0, 3.0, 1e-2, "rk4")
    want = impact_times(1.0, 0.9, len(got))
    assert len(got) >= 4
    np.testing.assert_allclose(got, want, rtol=1e-6)  # located: round-off only


def test_event_time_error_shrinks_like_rk4_not_h(x64):
    """A nonlinear guard (pendulum crossing an angle): event time error vs step size.

    The compass walker's θ'' = sin(θ - γ) is a pendulum; the first time θ reaches -0.3 from
    rest at 0.2 is compared with a scipy reference. Located events converge at RK4's own
    order (log-log slope ~4: measured 3.8 and 4.0), so the location adds no error beyond the
    integrator's; events taken at step ends are off by up to a step."""
    from scipy.integrate import solve_ivp

    from jaxbasin.systems.compass_walker.dynamics import CompassWalker

    walker = CompassWalker(torques=(0.0,), slope=0.0, lift_off=False)
    theta0, target = 0.2, -0.05

    class Pendulum:
        n_state = 4
        terminal_events = (True,)

        def vector_field(self, x, u, mode):
            return walker.vector_field(x, u, mode)

        def guards(self, x, mode):
            return jnp.stack([x[0] - target])

        def guard_enabled(self, x, mode):
            return jnp.stack([jnp.asarray(True)])

        def reset(self, x, mode, event):
            return x, mode, jnp.asarray(1, jnp.int32)

        def terminal(self, x, mode):
            return jnp.asarray(0, jnp.int32)

    jax.tree_util.register_static(Pendulum)
    x0 = np.array([theta0, 0.0, -0.5, 0.0])
    ev = lambda t, y: y[0] - target  # noqa: E731
    ev.terminal = True
    ref = solve_ivp(lambda t, y: np.asarray(walker.vector_field(jnp.asarray(y), 0.0, 0)),
                    (0, 5), x0, events=ev, rtol=1e-12, atol=1e-12).t_events[0][0]
    errs = {}
    for locate in ("rk4", "off"):
        errs[locate] = []
        for h in (0.2, 0.1, 0.05):
            st = integrate_until_stop(Pendulum(), initial_state(jnp.asarray(x0)), 0.0, h, 1000,
                                      IntegratorSettings(locate=locate))
            errs[locate].append(abs(float(st.t) - ref))
    order = lambda e: (np.log2(e[0] / e[1]), np.log2(e[1] / e[2]))  # noqa: E731
    assert min(order(errs["rk4"])) > 3.5, errs
    assert max(errs["rk4"]) < 1e-5
    assert max(errs["off"]) > 1e-3


def test_dip_inside_one_step_is_detected():
    """A guard positive at both ends of a step but negative in between is an event."""
    # g(t) = (t - 0.5)^2 - 0.01 on [0, 1]: roots 0.4 and 0.6; g(0), g(1) > 0.
    g = lambda t: (t - 0.5) ** 2 - 0.01  # noqa: E731
    dg = lambda t: 2 * (t - 0.5)  # noqa: E731
    found, s = first_downward_root(g(0.0), dg(0.0), g(1.0), dg(1.0), 1.0)
    assert bool(found)
    assert abs(float(s) - 0.4) < 1e-6  # the cubic model is exact for a quadratic
    found, _ = first_downward_root(1.0, 0.0, 1.0, 0.0, 1.0)
    assert not bool(found)
    # An upward crossing is not an event, a downward one after it is.
    found, _ = first_downward_root(-1.0, 0.0, -1.0, 0.0, 1.0)
    assert not bool(found)


def test_zeno_accumulation_stops_with_status(x64):
    eps = 0.5
    ball = BouncingBall(restitution=eps, goal_speed=math.inf)
    st = integrate_until_stop(ball, initial_state(jnp.asarray([1.0, 0.0])), 0.0, 1e-2, 10_000,
                              IntegratorSettings(max_events=8))
    assert int(st.status) == ZENO
    # Accumulation time of the bounces: t1 + (2 v1 / g) ε / (1 - ε).
    t_inf = math.sqrt(2 / G) + 2 * math.sqrt(2 * G) / G * eps / (1 - eps)
    assert abs(float(st.t) - t_inf) < 2e-2  # stopped within ~one step of the accumulation
