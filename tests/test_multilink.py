"""The four-link and seven-link walkers (thesis §2.3.2–2.3.3, Fig. 2.3–2.4; issue 15 item 3).

References: forward kinematics against points computed by hand with NumPy trigonometry
(which also give every gap the contact checks read); the walkers' ``H = Jᵀ M_bc (J' q' + g)``
against eq. 2.9 by AD (``jaxbasin.mechanics.lagrangian``) in float64; energy in free flight
against its conservation (the scheme's first-order error, float32 against float64);
standing, lying and falling against the contact laws themselves (no drift, gaps, the
friction cone, the solver's residual); vmap against a per-instance loop.

Compilation dominates the cost (each distinct ``ts.simulate`` program takes 5–30 s to
compile on 2 cores), so the tests share compiled programs: ``dt``, the holding gains and
the start state are traced arguments (``_support_run``), so one float32 program of the
support-only four-link walker serves the energy check, standing, falling and the loop of
the vmap check; one float64 program serves the energy reference; the full six-contact model
(lying flat), the seven-link walker and the vmapped batch are one program each.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.system import RUNNING
from jaxbasin.mechanics import lagrangian
from jaxbasin.simulate import timestepping as ts
from jaxbasin.systems.multilink.dynamics import FourLinkWalker, SevenLinkWalker
from jaxbasin.systems.multilink.push_recovery import multilink_settings

N_STEPS = 300  # every simulate below: one static length, so the programs are shared
SUPPORT = FourLinkWalker(hold_stiffness=0.0, hold_damping=0.0, fall_contacts=False)


def _hand_four_link(w, q):
    """Contact points of the four-link walker from the figure's geometry, by hand."""
    s = w.segments()
    x, y, th, h1, h2, k1, k2 = q
    ct, lt = s["torso"].com, s["torso"].length
    hip = np.array([x + ct * np.sin(th), y - ct * np.cos(th)])
    shoulder = hip + lt * np.array([-np.sin(th), np.cos(th)])
    out = {}
    for i, (h, k) in enumerate(((h1, k1), (h2, k2)), start=1):
        knee = hip + s["thigh"].length * np.array([np.sin(th + h), -np.cos(th + h)])
        end = knee + s["shank"].length * np.array([np.sin(th + h + k), -np.cos(th + h + k)])
        out[f"knee{i}"], out[f"foot{i}"] = knee, end
    out["hip"], out["shoulder"] = hip, shoulder
    return out


def _hand_seven_link(w, q7):
    """Contact points of the seven-link walker from the figure's geometry, by hand."""
    s = w.segments()
    hb, tf, ah = s["foot_geometry"]
    x, y, th, h1, h2, k1, k2, a1, a2 = q7
    ct = s["torso"].com
    hip = np.array([x + ct * np.sin(th), y - ct * np.cos(th)])
    pts = {}
    for i, (h, k, a) in enumerate(((h1, k1, a1), (h2, k2, a2)), start=1):
        knee = hip + s["thigh"].length * np.array([np.sin(th + h), -np.cos(th + h)])
        ankle = knee + s["shank"].length * np.array([np.sin(th + h + k), -np.cos(th + h + k)])
        phi = th + h + k + a  # the sole's angle: 0 = flat for an upright stance
        rot = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
        pts[f"heel{i}"] = ankle + rot @ np.array([-hb, -ah])
        pts[f"toe{i}"] = ankle + rot @ np.array([tf, -ah])
        pts[f"knee{i}"] = knee
    pts["hip"] = hip
    pts["shoulder"] = hip + s["torso"].length * np.array([-np.sin(th), np.cos(th)])
    return pts


def _hand_points(w, qs):
    """(T, len(contact_names), 2) hand-computed contact points along a trajectory (T, n)."""
    hand = _hand_seven_link if isinstance(w, SevenLinkWalker) else _hand_four_link
    out = []
    for q in np.asarray(qs, np.float64):
        pts = hand(w, q)
        out.append(np.stack([pts[n] for n in w.contact_names]))
    return np.stack(out)


def test_forward_kinematics_against_hand_computed_points():
    with jax.enable_x64(True):
        _forward_kinematics_checks()


def _forward_kinematics_checks():
    rng = np.random.default_rng(0)
    w4, w7 = FourLinkWalker(), SevenLinkWalker()
    for _ in range(2):
        q = rng.uniform(-1.0, 1.0, 7) + np.array([0, 1.2, 0, 0, 0, 0, 0])
        hand = _hand_four_link(w4, q)
        got = np.asarray(w4.contact_points(jnp.asarray(q, jnp.float64)))
        np.testing.assert_allclose(got, _hand_points(w4, q[None])[0], atol=1e-12)
        # the compact tables agree with the transform-by-transform DH chain too
        frames = w4.frames(jnp.asarray(q))
        np.testing.assert_allclose(np.asarray(frames["shank1"][0]), hand["foot1"], atol=1e-12)

        q7 = np.concatenate([q, rng.uniform(-0.5, 0.5, 2)])
        got7 = np.asarray(w7.contact_points(jnp.asarray(q7, jnp.float64)))
        np.testing.assert_allclose(got7, _hand_points(w7, q7[None])[0], atol=1e-12)
    # the stance has both feet (all four sole points) on the ground
    assert np.allclose(np.asarray(w4.gaps(w4.stance_q(jnp.float64)))[:2], 0.0, atol=1e-12)
    assert np.allclose(np.asarray(w7.contact_points(w7.stance_q(jnp.float64))[:4, 1]), 0.0,
                       atol=1e-12)
    # Winter's segments add up to the stated body
    assert abs(w4.total_mass() - 75.0) < 1e-9 and abs(w7.total_mass() - 75.0) < 1e-9


def test_documented_foot_inertia_and_stance_width():
    """The numbers the docs quote (issue 25, item 5): the seven-link foot's inertia about
    the ankle, by the parallel-axis theorem from the segment table, is the stance's
    ``M[7, 7]`` (AD of the kinematics) and 0.0243 kg m²; the standing four-link feet are
    2 L sin 0.15 = 0.285 m apart."""
    w7 = SevenLinkWalker()
    s = w7.segments()
    _, toe_front, ankle_h = s["foot_geometry"]
    about_ankle = s["foot"].inertia + s["foot"].mass * ((0.5 * toe_front) ** 2
                                                        + (0.5 * ankle_h) ** 2)
    m = np.asarray(w7.mass_matrix(w7.stance_q(jnp.float32)))
    np.testing.assert_allclose(m[7, 7], about_ankle, rtol=1e-5)
    np.testing.assert_allclose(m[8, 8], about_ankle, rtol=1e-5)
    assert round(about_ankle, 4) == 0.0243
    w4 = FourLinkWalker()
    feet = np.asarray(w4.contact_points(w4.stance_q(jnp.float32)))[:2, 0]
    leg = w4.segments()["thigh"].length + w4.segments()["shank"].length
    np.testing.assert_allclose(feet[0] - feet[1], 2 * leg * np.sin(0.15), rtol=1e-5)
    assert round(float(feet[0] - feet[1]), 3) == 0.285


def test_bias_forces_equal_the_lagrangian_of_eq_2_9():
    """``forces`` uses ``H = Jᵀ M_bc (J' q' + g)``; eq. 2.9 by AD must give the same."""
    with jax.enable_x64(True):
        _bias_force_checks()


def _bias_force_checks():
    # one walker: both share ``_Walker.forces``; jitted, as eager nested AD takes a minute
    rng = np.random.default_rng(1)
    w = FourLinkWalker(hold_stiffness=0.0, hold_damping=0.0)
    mb = w.body_mass_diagonal(jnp.float64)

    def both(q, v):
        want = lagrangian.smooth_forces(w.kinematics, mb, q, v,
                                        gravity=w.gravity_vector(jnp.float64))
        return w.forces(q, v), want

    q = jnp.asarray(rng.uniform(-0.8, 0.8, (4, 7)), jnp.float64)
    v = jnp.asarray(rng.uniform(-2.0, 2.0, (4, 7)), jnp.float64)
    got, want = jax.jit(jax.vmap(both))(q, v)
    np.testing.assert_allclose(np.asarray(got), np.asarray(want), rtol=1e-10, atol=1e-9)


def _with_gains(w, kp, kd):
    """A copy of ``w`` with holding gains ``kp``, ``kd`` (arrays, possibly traced: the
    constructor's range checks need concrete values, so the fields are set directly)."""
    w = jax.tree.map(lambda x: x, w)
    object.__setattr__(w, "hold_stiffness", kp)
    object.__setattr__(w, "hold_damping", kd)
    return w


def _support_run(q, v, kp, kd, dt):
    """``N_STEPS`` steps of the support-only four-link walker (feet solved, fall points
    watched) from ``(q, v)`` with gains ``kp``, ``kd`` and step ``dt`` (a Python float).

    Every leaf is traced (gains as arrays of ``q``'s dtype, ``dt`` a weakly typed scalar),
    so all calls of one dtype run one compiled program. Returns the trajectory."""
    dtype = jnp.asarray(q).dtype
    w = _with_gains(SUPPORT, jnp.asarray(kp, dtype), jnp.asarray(kd, dtype))
    return ts.simulate(w, multilink_settings(w, float(dt)), ts.initial_state(w, q, v),
                       N_STEPS)[1]


def _flight_state(dtype):
    q = np.asarray(SUPPORT.stance_q(dtype), np.float64) + np.array([0, 4.0, 0.2, 0.3, -0.5,
                                                                    -0.6, -0.2])
    v = np.array([0.5, 2.0, 1.5, -2.0, 3.0, 1.0, -2.5])
    return jnp.asarray(q, dtype), jnp.asarray(v, dtype)


def test_energy_in_free_flight_is_conserved_to_first_order():
    """No contact, no torque: the midpoint scheme's energy error is O(Δt) (first order:
    ``H`` is taken at the begin velocity), so halving Δt halves it; float32 adds only
    rounding on top of float64's error."""
    w = SUPPORT
    energy = jax.jit(jax.vmap(w.energy))
    errors = {}
    horizon = 0.5 * N_STEPS * 1e-3  # the common interval [0, 0.15 s]
    with jax.enable_x64(True):
        q0, v0 = _flight_state(jnp.float64)
        e0 = float(w.energy(q0, v0))
        for dt in (2e-3, 1e-3):
            tr = _support_run(q0, v0, 0.0, 0.0, dt)
            assert int(tr.closed.max()) == 0  # in flight throughout
            e = np.asarray(energy(tr.q, tr.v))
            steps = int(round(horizon / dt))
            errors[dt] = np.abs(e[:steps] - e0).max() / abs(e0)
            if dt == 1e-3:
                e64 = e
        ratio = errors[2e-3] / errors[1e-3]
        assert 1.6 < ratio < 2.6, (errors, ratio)
    q32, v32 = _flight_state(jnp.float32)
    tr32 = _support_run(q32, v32, 0.0, 0.0, 1e-3)
    e32 = np.asarray(energy(tr32.q, tr32.v), np.float64)
    # float32 rounding (~1e-7 relative per step) is far below the scheme's own error
    assert np.abs(e32 - e64).max() / abs(e64[0]) < 0.1 * errors[1e-3] + 2e-5


def _contact_checks(w, tr, tol_gap):
    """Gaps (hand kinematics) above ``-tol_gap``, impulses non-negative and inside the
    friction cone."""
    gaps = _hand_points(w, tr.q)[:, :w.n_contacts, 1]
    assert gaps.min() > -tol_gap, gaps.min()
    ln, lt = tr.impulse_n, tr.impulse_t
    assert np.all(ln >= 0)
    assert np.all(np.abs(lt) <= float(w.friction) * ln * (1 + 1e-6) + 1e-7)


def test_standing_stays_put():
    """PD-held stance (800 N m/rad, 10 N m s/rad), both feet down: after settling (0.5 s)
    nothing moves, both feet stay closed, no fall point touches the ground, the solver
    converges every step, gaps stay within rounding, the friction impulses are inside the
    cone."""
    w = _with_gains(SUPPORT, 800.0, 10.0)
    q = SUPPORT.stance_q(jnp.float32)
    tr = jax.tree.map(np.asarray, _support_run(q, jnp.zeros_like(q), 800.0, 10.0, 5e-3))
    assert np.all(tr.status == RUNNING) and tr.residual.max() <= 1e-5
    assert np.all(tr.closed == 0b11)
    settle = 100
    drift = np.abs(tr.q[settle:] - tr.q[settle]).max()
    assert drift < 1e-5, drift
    pts = _hand_points(w, tr.q)
    assert pts[:, 2:, 1].min() > 0.05  # knees, hip, shoulder well above the ground
    stance = _hand_points(w, np.asarray(q)[None])[0]
    assert np.abs(pts[:, :2, 0] - stance[None, :2, 0]).max() < 1e-5  # feet do not slide
    _contact_checks(w, tr, tol_gap=1e-6)


def test_passive_fall_reaches_a_fall_point():
    """Passive (zero gains), the torso leant back and the knees bent: the body collapses;
    a fall point (knee, hip or shoulder) reaches the ground, not at once, and ``fallen``
    says so where the hand kinematics do."""
    q = SUPPORT.stance_q(jnp.float32).at[2].set(0.3).at[5].set(-0.3).at[6].set(-0.3)
    tr = jax.tree.map(np.asarray, _support_run(q, jnp.zeros_like(q), 0.0, 0.0, 5e-3))
    hand_fallen = _hand_points(SUPPORT, tr.q)[:, 2:, 1].min(axis=1) <= 0.0
    assert hand_fallen.any() and not hand_fallen[:5].any()
    first = int(np.argmax(hand_fallen))
    assert bool(SUPPORT.fallen(jnp.asarray(tr.q[first])))
    assert not bool(SUPPORT.fallen(jnp.asarray(tr.q[first - 1])))


def test_lying_flat_converges_with_six_closed_contacts():
    """The full model (all six contacts solved, 12 rows) lying flat, passive: all six
    contacts closed at once, the fixed Gauss–Seidel sweeps converge (no UNSOLVED), the
    body rests."""
    w = FourLinkWalker(hold_stiffness=0.0, hold_damping=0.0)
    q = jnp.asarray([w.segments()["torso"].com, 0.0, -0.5 * np.pi, 0.0, 0.0, 0.0, 0.0],
                    jnp.float32)  # hip at x = 0, body along y = 0
    _, tr = ts.simulate(w, multilink_settings(w), ts.initial_state(w, q, jnp.zeros_like(q)),
                        N_STEPS)
    tr = jax.tree.map(np.asarray, tr)
    assert np.all(tr.closed == 0b111111)
    assert np.all(tr.status == RUNNING) and tr.residual.max() <= 1e-5
    assert np.abs(tr.q[-1] - np.asarray(q)).max() < 1e-5
    _contact_checks(w, tr, tol_gap=1e-6)


def test_seven_link_stands_on_four_sole_contacts():
    """Heel and toe of both feet closed, 300 sweeps (``multilink_settings``): converged every
    step, no drift after settling, inside the friction cone."""
    w = SevenLinkWalker(fall_contacts=False)
    q = w.stance_q(jnp.float32)
    _, tr = ts.simulate(w, multilink_settings(w), ts.initial_state(w, q, jnp.zeros_like(q)),
                        N_STEPS)
    tr = jax.tree.map(np.asarray, tr)
    assert np.all(tr.status == RUNNING) and tr.residual.max() <= 1e-5
    assert np.all(tr.closed == 0b1111)
    assert np.abs(tr.q[100:] - tr.q[100]).max() < 1e-5
    _contact_checks(w, tr, tol_gap=1e-6)


def test_vmap_equals_the_per_instance_loop():
    """256 instances (support-only model, 300 steps of 1 ms, random poses and velocities
    in the air, random holding gains): one vmapped call against a Python loop over 32 of
    them (the jitted single-instance program the other tests use), to float32 rounding.

    Why in the air: on pushes from the stance, 10 % of instances differed — a lifting foot
    starts at ``g_N = 0`` and its midpoint gap crosses the solver's ``gap_tolerance``
    (1e-6 m) within rounding, so the two codes (which round differently) take that contact
    decision differently and follow different trajectories, both legitimate."""
    rng = np.random.default_rng(2)
    n, n_loop = 256, 32
    q0 = np.asarray(SUPPORT.stance_q(jnp.float32), np.float64)
    qs = (q0 + np.array([0, 3.0, 0, 0, 0, 0, 0]) + rng.uniform(-0.5, 0.5, (n, 7))).astype(
        np.float32)
    vs = rng.uniform(-2.0, 2.0, (n, 7)).astype(np.float32)
    kps = rng.uniform(0.0, 800.0, n).astype(np.float32)
    kds = rng.uniform(0.0, 10.0, n).astype(np.float32)
    batched = jax.jit(jax.vmap(lambda q, v, kp, kd: _support_run(q, v, kp, kd, 1e-3)))(
        qs, vs, kps, kds)
    batched = jax.tree.map(np.asarray, batched)
    picks = rng.choice(n, n_loop, replace=False)
    looped = [jax.tree.map(np.asarray, _support_run(jnp.asarray(qs[k]), jnp.asarray(vs[k]),
                                                     kps[k], kds[k], 1e-3)) for k in picks]
    assert int(batched.closed.max()) == 0  # in the air throughout
    assert np.all(batched.status == RUNNING)
    np.testing.assert_allclose(batched.q[picks], np.stack([t.q for t in looped]), rtol=0,
                               atol=1e-5)
    np.testing.assert_allclose(batched.v[picks], np.stack([t.v for t in looped]), rtol=0,
                               atol=1e-4)
    # the instances differ (the check compares distinct trajectories, not one repeated)
    assert np.ptp(batched.q[:, -1, 0]) > 0.1
