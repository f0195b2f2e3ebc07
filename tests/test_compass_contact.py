"""The three-contact compass walker (jaxbasin.systems.compass_contact.dynamics) against independent
references: hand-computed kinematics, the ODE walker's equations integrated by scipy, energy
conservation, the statics of a walker standing on flat ground, and a per-instance loop.

The float64 simulations all go through one jitted batch runner of 8 instances
(``run_until_event``), so they share one compilation."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from jaxbasin.core.numerics import loglog_slope
from jaxbasin.core.system import FAIL, GOAL, RUNNING
from jaxbasin.simulate import timestepping as ts
from jaxbasin.systems.compass_contact.dynamics import HIP_BIT, STANCE_BIT, SWING_BIT, CompassContact
from jaxbasin.systems.compass_contact.gait import (
    contact_step_map,
    located_step_map,
    run_until_event,
)
from jaxbasin.systems.compass_contact.problem import contact_walker_setup
from jaxbasin.systems.compass_contact.simulate import simulate_contact_walker
from jaxbasin.systems.compass_contact.stepper import (
    WalkerState,
    contact_walker_settings,
    walker_step,
)
from jaxbasin.systems.compass_walker.dynamics import CompassWalker
from jaxbasin.tasks.contract import check_task

BATCH = 8  # every float64 run is padded to this batch: one compilation for the file


def _run(q, v, walker=None, dt=1e-3, **kw):
    q, v = np.atleast_2d(q), np.atleast_2d(v)
    n = len(q)
    pad = lambda a: np.concatenate([a, np.repeat(a[:1], BATCH - n, axis=0)])  # noqa: E731
    armed = kw.pop("armed", None)
    if armed is not None:
        armed = pad(np.broadcast_to(np.asarray(armed, bool), (n,)).copy())
    out = run_until_event(pad(q), pad(v), walker, contact_walker_settings(dt=dt), armed=armed, **kw)
    return {k: a[:n] for k, a in out.items()}


def _slice(theta, dtheta):
    with jax.enable_x64(True):
        q, v = CompassContact.slice_to_state(jnp.asarray(theta, jnp.float64),
                                             jnp.asarray(dtheta, jnp.float64))
        return np.asarray(q), np.asarray(v)


# -- kinematics --------------------------------------------------------------------------


def test_forward_kinematics_against_hand_computed_points():
    w = CompassContact()
    x, y, a, b = 0.3, -0.1, 0.4, -0.2
    hip, stance, swing = (np.asarray(p) for p in w.points(jnp.asarray([x, y, a, b])))
    hip_hand = (x - math.sin(a), y + math.cos(a))
    np.testing.assert_allclose(stance, (x, y), atol=1e-7)
    np.testing.assert_allclose(hip, hip_hand, atol=1e-6)
    np.testing.assert_allclose(swing, (hip_hand[0] + math.sin(b), hip_hand[1] - math.cos(b)),
                               atol=1e-6)
    # on the slice both feet touch the slope, the swing foot behind by 2 sin θ
    q, v = _slice(0.3, -0.4)
    heights = np.asarray(w.contact_heights(jnp.asarray(q)))
    np.testing.assert_allclose(heights, (0.0, 0.0, math.cos(0.3)), atol=1e-7)
    np.testing.assert_allclose(np.asarray(w.contact_abscissae(jnp.asarray(q))),
                               (0.0, -2 * math.sin(0.3), -math.sin(0.3)), atol=1e-7)


def test_reduced_coordinates_are_the_ode_walkers_slice():
    theta, dtheta = 0.27, -0.31
    q, v = _slice(theta, dtheta)
    ode = np.asarray(CompassWalker().slice_to_state(theta, dtheta))
    np.testing.assert_allclose(np.asarray(CompassContact.reduced(q, v)), ode, atol=1e-7)


def test_mass_matrix_and_torque_against_hand_derivation():
    w = CompassContact(leg_mass=0.01)
    with jax.enable_x64(True):
        rng = np.random.default_rng(1)
        q, v = rng.normal(size=4), rng.normal(size=4)
        kinetic = 0.5 * v @ np.asarray(w.mass_matrix(jnp.asarray(q))) @ v
        # hand: v_stance = base rate; v_hip = v_stance - θ1' (cos θ1, sin θ1); swing adds
        # θ2' (cos θ2, sin θ2)
        v_st = v[:2]
        v_hip = v_st - v[2] * np.array([math.cos(q[2]), math.sin(q[2])])
        v_sw = v_hip + v[3] * np.array([math.cos(q[3]), math.sin(q[3])])
        hand = 0.5 * (v_hip @ v_hip + 0.01 * (v_st @ v_st + v_sw @ v_sw))
        assert kinetic == pytest.approx(hand, rel=1e-12)
        # the torque does work T β dφ with φ = θ_st - θ_sw
        u = np.asarray(w.hip_torque(3.0, jnp.float64))
        dq = rng.normal(size=4)
        assert u @ dq == pytest.approx(3.0 * 0.01 * (dq[2] - dq[3]), rel=1e-12)


def test_bad_parameters_raise():
    with pytest.raises(ValueError, match="slope"):
        CompassContact(slope=0.5)
    with pytest.raises(ValueError, match="leg_mass"):
        CompassContact(leg_mass=0.0)
    with pytest.raises(ValueError, match="contact_frame"):
        CompassContact(contact_frame="world")


# -- mechanics ---------------------------------------------------------------------------


def test_energy_conserved_in_stance_and_in_flight():
    """Without impacts and torque no work is done: in stance the pinned (sticking) stance
    foot's impulse acts at a point at rest, so the two-leg pendulum on it conserves energy;
    in flight no contact acts at all. Moreau's midpoint rule then drifts at second order."""
    w = CompassContact()
    q_st, v_st = _slice([0.2, 0.25], [-0.2, -0.25])
    q = np.vstack([q_st, [[0.0, 3.0, 0.3, -0.4]]])
    v = np.vstack([v_st, [[0.1, 0.5, 0.3, -0.8]]])
    with jax.enable_x64(True):
        e0 = np.asarray(jax.vmap(w.energy)(jnp.asarray(q), jnp.asarray(v)))
    drift = []
    for dt in (2e-3, 1e-3):
        r = _run(q, v, w, dt=dt, max_time=2.5, armed=False, stop=False)
        assert np.all(r["status"] == RUNNING)
        np.testing.assert_array_equal(r["closed"], [STANCE_BIT, STANCE_BIT, 0])
        drift.append(np.abs(r["energy"] - e0))
    assert np.max(drift[1]) < 1e-7  # energies are ~1 (M g l)
    ratio = drift[0] / drift[1]
    assert np.all((ratio > 3.0) & (ratio < 5.0)), ratio


def test_standing_on_flat_ground_stays_put():
    """A walker standing on both feet on flat ground, legs at ±0.3 rad, at rest: nothing
    moves (float64), no foot sinks, and the impulses are the statics of an A-frame: each
    foot carries half the hip's weight plus its own, along its (massless) leg, so the
    tangential part is tan(0.3) of the normal one, inside the friction cone."""
    w = CompassContact(slope=0.0)
    q0 = np.array([[0.0, 0.0, -0.3, 0.3]])
    dt = 1e-3
    r = _run(q0, np.zeros((1, 4)), w, dt=dt, max_time=2.0, armed=True, stop=False)
    assert r["status"][0] == RUNNING
    assert r["closed"][0] == STANCE_BIT | SWING_BIT
    # the 20 Gauss-Seidel sweeps leave each step's contact velocities at the residual
    # (~1e-7 of the 1e-5 tolerance at the first, cold step, far less warm-started): the
    # walker may creep by at most t * tolerance; it moves by ~1e-10
    moved = np.max(np.abs(r["q"][0] - q0[0]))
    assert moved <= 2.0 * contact_walker_settings().tolerance
    assert moved < 1e-9
    np.testing.assert_allclose(r["v"][0], 0.0, atol=1e-12)
    heights = np.asarray(w.contact_heights(jnp.asarray(q0[0])))
    assert heights.min() >= -1e-12
    with jax.enable_x64(True):
        p = np.asarray(w.impulse_vectors(jnp.asarray(r["q"][0]), jnp.asarray(r["impulse_n"][0]),
                                         jnp.asarray(r["impulse_t"][0])))
    beta = w.leg_mass
    np.testing.assert_allclose(p[:2, 1], (0.5 + beta) * dt, rtol=1e-4)  # normal: weight
    np.testing.assert_allclose(p[:2, 0], [0.5 * dt * math.tan(0.3), -0.5 * dt * math.tan(0.3)],
                               rtol=1e-3)  # pushed apart along the legs
    assert np.all(np.abs(p[:2, 0]) <= w.friction * p[:2, 1])
    # in the solver's own (leg) frame the tangential impulses are inside the cone too
    assert np.all(np.abs(r["impulse_t"][0]) <= w.friction * r["impulse_n"][0] + 1e-15)


def test_passive_fall_lifts_off_then_closes_the_hip_contact():
    """Leaning back the passive walker falls backwards (the ODE walker's fall, no swing-leg
    control can prevent it, §3.2.1). As in the ODE walker its stance leg goes into tension
    first: with energy conservation, θ'² = θ0'² + 2 (cos(θ0 - γ) - cos(θ - γ)), the leg
    force cos(θ - γ) - θ'² vanishes at cos(θ_L - γ) = (2 cos(θ0 - γ) + θ0'²) / 3, where
    the one-step outcome is FAIL (lift-off). Simulated on without stopping, the hip then
    hits the slope: the hip contact closes."""
    gamma = 0.009
    theta0, dtheta0 = np.array([0.3, 0.05, 0.6]), np.array([0.0, 0.0, 0.1])
    q, v = _slice(theta0, dtheta0)
    walker = CompassContact(slope=gamma)
    r = _run(q, v, walker, armed=False)
    np.testing.assert_array_equal(r["status"], FAIL)
    assert not np.any(r["closed"] & HIP_BIT)
    theta_lift = gamma + np.arccos((2 * np.cos(theta0 - gamma) + dtheta0 ** 2) / 3)
    np.testing.assert_allclose(r["q"][:, 2], theta_lift, atol=5e-3)  # dt = 1e-3, θ' ~ 1
    assert np.all(r["t"] > 0.5)  # a fall, not a failure at the start
    on = _run(q, v, walker, armed=False, stop=False, max_time=float(r["t"].max()) + 3.0)
    assert np.all(on["closed"] & HIP_BIT)


@pytest.mark.parametrize("torque", [-15.0, 0.0, 15.0])
def test_lift_off_is_the_ode_walkers(torque):
    """Lift-off is Garcia's: the stance leg would pull, cos(θ - γ) - θ'² < 0 (the ODE
    walker's normal force, independent of the hip torque for massless legs). From slice
    states clearly beyond that edge the first steps FAIL, under any torque; from states
    clearly inside it (margin >= 0.14) the walker is still standing after 0.02 τ. The first
    two beyond the edge (θ = 0.6 and 0.7) keep their gap closed while the leg carries
    nothing, which a test of the gap alone missed."""
    gamma = 0.009
    theta = np.array([0.6, 0.7, 0.3, 0.75, 0.6, 0.3, 0.7, 0.2])
    dtheta = np.array([-1.1, -1.05, -1.05, -0.95, -0.8, -0.9, -0.75, -0.2])
    force = np.cos(theta - gamma) - dtheta ** 2
    beyond = force < 0
    assert np.all(np.abs(force) > 0.13) and beyond.sum() == 4
    q, v = _slice(theta, dtheta)
    r = _run(q, v, CompassContact(slope=gamma), armed=False, torque=torque, max_time=0.02)
    np.testing.assert_array_equal(r["status"][beyond], FAIL)
    assert np.all(r["t"][beyond] <= 2.5e-3)
    np.testing.assert_array_equal(r["status"][~beyond], RUNNING)


# -- the step map against the ODE walker (thesis §2.3.1) ------------------------------


def _ode_map_scipy(theta, dtheta, slope=0.009):
    """The ODE walker (docs/systems.md, corrected eqs. 2.31-2.34) by scipy, located
    strikes (φ - 2θ crossing upwards with θ < 0), lift-off and falls as failures."""

    def f(t, x):
        th, ph, dth, dph = x
        s, c = math.sin(th - slope), math.cos(th - slope)
        return [dth, dph, s, s + math.sin(ph) * (dth * dth - c)]

    def crossing(t, x):  # φ - 2θ upwards; a strike only where θ < 0 (tested below)
        return x[1] - 2 * x[0]

    crossing.direction = 1

    def normal_force(t, x):
        return math.cos(x[0] - slope) - x[2] ** 2

    normal_force.direction = -1

    def fall(t, x):
        return 0.5 * math.pi - abs(x[0])

    fall.terminal = True
    x0 = [theta, 2 * theta, dtheta, (1 - math.cos(2 * theta)) * dtheta]
    sol = solve_ivp(f, (0, 20), x0, events=[crossing, normal_force, fall], rtol=1e-11,
                    atol=1e-12, max_step=0.01)
    strikes = [(t, x) for t, x in zip(sol.t_events[0], sol.y_events[0], strict=True)
               if x[0] < 0]
    if not strikes:
        return None
    t_strike, (th, _, dth, _) = strikes[0]
    lifted = [t for t in sol.t_events[1] if t <= t_strike]
    if lifted or math.cos(th - slope) - dth**2 < 0:  # the stance foot left the ground
        return None
    return -th, math.cos(2 * th) * dth, t_strike


def test_step_map_converges_to_the_ode_walkers_at_first_order():
    """From the same double-stance states both models strike (or fail) alike, and the
    post-strike (θ, θ') differ by O(dt) (the leg masses β = 1e-5 add O(β), far below)."""
    rng = np.random.default_rng(0)
    theta = rng.uniform(0.12, 0.3, BATCH)
    dtheta = -theta * rng.uniform(0.85, 1.15, BATCH)
    ref = [_ode_map_scipy(a, b) for a, b in zip(theta, dtheta, strict=True)]
    strikes = np.array([r is not None for r in ref])
    assert 2 <= strikes.sum() < BATCH  # both outcomes represented
    ref_z = np.array([r[:2] for r in ref if r is not None])
    errors = []
    dts = (4e-3, 2e-3, 1e-3)
    for dt in dts:
        m = contact_step_map(theta, dtheta, settings=contact_walker_settings(dt=dt))
        np.testing.assert_array_equal(m["status"] == GOAL, strikes)
        z = np.stack([m["theta"], m["dtheta"]], axis=1)[strikes]
        errors.append(np.mean(np.abs(z - ref_z).sum(axis=1)))
    assert errors[-1] < 1e-3
    assert 0.7 < loglog_slope(dts, errors) < 1.3, errors


def test_located_strike_makes_the_step_map_continuous():
    """Where the plain map's strike moves to the next time step its image jumps by O(dt)
    (issue 25); the map with the strike located inside its step (``located_step_map``)
    changes there by no more than the ODE walker's slope (scipy's map, central
    differences) allows, twice over. dt = 4e-3; 8 starts 8e-6 apart along θ span a step
    boundary (the period changes by ~80 τ per rad of θ here)."""
    from walker_oracle import passive_step_map

    dt, spacing = 4e-3, 8e-6
    theta = 0.2003 + spacing * np.arange(BATCH)
    dtheta = np.full(BATCH, -0.1998)
    plain = contact_step_map(theta, dtheta, settings=contact_walker_settings(dt=dt))
    assert np.all(plain["status"] == GOAL)
    k = int(np.argmax(np.abs(np.diff(plain["period"])) > 0.5 * dt))
    assert abs(plain["period"][k + 1] - plain["period"][k]) > 0.5 * dt  # a boundary
    h = 1e-5
    z0 = np.array([theta[k], dtheta[k]])
    slope = np.max(np.abs(passive_step_map(z0 + [h, 0], rtol=1e-12)[0]
                          - passive_step_map(z0 - [h, 0], rtol=1e-12)[0])) / (2 * h)
    bound = 2 * slope * spacing
    jump = lambda m: np.max(np.abs([m["theta"][1] - m["theta"][0],  # noqa: E731
                                    m["dtheta"][1] - m["dtheta"][0]]))
    assert jump({key: plain[key][k:k + 2] for key in ("theta", "dtheta")}) > bound
    pick = [k, k + 1, k + 1, k + 1]
    located = located_step_map(theta[pick], dtheta[pick], settings=contact_walker_settings(dt=dt))
    assert np.all(located["status"] == GOAL)
    assert jump(located) <= bound
    # the strike lies inside the step now: the period is no multiple of dt
    assert np.min(np.abs(located["period"] / dt - np.round(located["period"] / dt))) > 1e-6


# -- contact configuration, vmap, task ---------------------------------------------------


def test_walking_reports_contacts_every_step():
    """Walking on along the passive gait: the stance contact (bit 0) is closed at every
    step (the base sits at the stance foot, so it never flickers), the swing contact only
    at the strikes (where the legs are relabelled), the hip never."""
    run = simulate_contact_walker(0.2003, -0.1998, t_final=8.0,
                                  settings=contact_walker_settings(dt=2e-3), dtype="float64")
    modes = run["modes"][1:]
    assert np.all(modes & STANCE_BIT)
    assert not np.any(modes & HIP_BIT)
    strikes = run["strikes"]
    np.testing.assert_array_equal(np.nonzero(modes & SWING_BIT)[0] + 1, np.nonzero(strikes)[0])
    assert strikes.sum() == 2  # the passive gait's period is 3.81 τ
    assert run["contacts"].shape == (len(run["t"]), 3)
    assert np.all(run["status"] == RUNNING)


def test_vmap_over_thousands_equals_the_per_instance_loop():
    """2048 walkers, 5 steps, random torques, a third of them in the air: vmap against a
    loop over the instances (``lax.map``), in float64. (In float32 the two programs may
    order operations differently, XLA fusing the batched one its own way, and the light
    feet, β = 1e-5 with M's condition ~1e5, amplify that rounding to ~5e-6 in the base
    position, itself below float32's error against float64, 3e-5.)"""
    with jax.enable_x64(True):
        w = CompassContact()
        settings = contact_walker_settings(dt=5e-3)
        n = 2048
        rng = np.random.default_rng(3)
        theta = rng.uniform(0.05, 0.5, n)
        q, v = w.slice_to_state(jnp.asarray(theta),
                                jnp.asarray(-theta * rng.uniform(0.5, 1.5, n)))
        q = q.at[:, 2].add(-jnp.asarray(rng.uniform(0, 0.6, n)))  # some past apex
        q = q.at[::3, 1].add(0.004)  # every third in the air: lands within the 5 steps or not
        torque = jnp.asarray(rng.uniform(-10, 10, n))

        def one(q_, v_, t_):
            s = WalkerState(ts.initial_state(w, q_, v_), jnp.asarray(True))
            u = w.hip_torque(t_, q_.dtype)
            s = jax.lax.fori_loop(0, 5, lambda _, s: walker_step(w, settings, s, u)[0], s)
            return s.ts.q, s.ts.v, s.ts.closed, s.ts.impulse_n

        @jax.jit
        def both(q, v, t):
            return jax.vmap(one)(q, v, t), jax.lax.map(lambda a: one(*a), (q, v, t))

        batched, looped = both(q, v, torque)
        assert batched[0].dtype == jnp.float64
    for a, b in zip(batched, looped, strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-9, atol=1e-10)
    assert len(np.unique(np.asarray(batched[2]))) > 1  # several contact modes in the batch


def test_learning_task_meets_the_contract():
    setup = contact_walker_setup(counts=(6, 6, 5, 5), batch=64, episodes=64, points=4)
    check_task(setup.task)
    assert setup.task.n_cells == 6 * 6 * 5 * 5
    assert setup.slice_states.shape == (16, 8)
    assert setup.reference.shape == (4, 4)
