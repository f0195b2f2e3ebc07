"""Equations of motion by AD (thesis Algorithm 2.1) against textbook closed forms, and the
contact helpers (thesis §2.2.2-2.2.3)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbasin.mechanics import contacts as ct
from jaxbasin.mechanics import lagrangian as lg
from jaxbasin.simulate.hybrid import rk4_step

M1, M2, L1, L2, G = 1.3, 0.7, 0.9, 1.1, 9.81


def pendulum_points(q):
    """Two point masses; q = absolute angles from the downward vertical (rad)."""
    x1, y1 = L1 * jnp.sin(q[0]), -L1 * jnp.cos(q[0])
    return jnp.stack([x1, y1, x1 + L2 * jnp.sin(q[1]), y1 - L2 * jnp.cos(q[1])])


# NumPy float64 here: a jnp array made at import would be float32 (x64 is off then)
BODY_MASS = np.array([M1, M1, M2, M2])
GRAVITY = np.array([0.0, G, 0.0, G])


def textbook_double_pendulum(q, dq):
    """M and H (M q'' + H = 0) of the planar double pendulum, written out by hand."""
    c, s = np.cos(q[0] - q[1]), np.sin(q[0] - q[1])
    mass = np.array([[(M1 + M2) * L1**2, M2 * L1 * L2 * c], [M2 * L1 * L2 * c, M2 * L2**2]])
    h = np.array([M2 * L1 * L2 * s * dq[1] ** 2 + (M1 + M2) * G * L1 * np.sin(q[0]),
                  -M2 * L1 * L2 * s * dq[0] ** 2 + M2 * G * L2 * np.sin(q[1])])
    return mass, h


def test_double_pendulum_matches_textbook(x64):
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (20, 2))
    dq = rng.uniform(-3, 3, (20, 2))
    u = rng.uniform(-1, 1, (20, 2))

    @jax.jit
    @jax.vmap
    def model(q, dq, u):
        return (lg.mass_matrix(pendulum_points, BODY_MASS, q),
                lg.bias_forces(pendulum_points, BODY_MASS, q, dq, gravity=GRAVITY),
                lg.smooth_forces(pendulum_points, BODY_MASS, q, dq, gravity=GRAVITY,
                                 applied=u))

    mass, h, f = model(q, dq, u)
    for i in range(q.shape[0]):
        mass_ref, h_ref = textbook_double_pendulum(q[i], dq[i])
        np.testing.assert_allclose(mass[i], mass_ref, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(h[i], h_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(f[i], u[i] - h_ref, rtol=1e-12, atol=1e-12)


def test_rotational_inertia_of_a_rod(x64):
    """A rod pivoted at one end: body coordinates (x_c, y_c, θ), M_bc = diag(m, m, I_c);
    M = m (l/2)^2 + I_c = m l^2 / 3, H = m g (l/2) sin θ."""
    m, length = 2.0, 1.5

    def rod(q):
        return jnp.stack([0.5 * length * jnp.sin(q[0]), -0.5 * length * jnp.cos(q[0]), q[0]])

    body = jnp.array([m, m, m * length**2 / 12])
    q, dq = jnp.array([0.4]), jnp.array([1.7])
    mass, h = jax.jit(lambda q, dq: (
        lg.mass_matrix(rod, body, q),
        lg.bias_forces(rod, body, q, dq, gravity=jnp.array([0.0, G, 0.0]))))(q, dq)
    np.testing.assert_allclose(mass, [[m * length**2 / 3]], rtol=1e-14)
    np.testing.assert_allclose(h, [m * G * 0.5 * length * np.sin(0.4)], rtol=1e-14)


def test_double_pendulum_conserves_energy(x64):
    """Free motion integrated with RK4 (h = 1 ms, 5 s, a chaotic swing): energy from the AD
    model stays constant to RK4's error (relative drift measured ~1e-10; bound 1e-8)."""

    def f(x):
        q, dq = x[:2], x[2:]
        return jnp.concatenate([dq, lg.accelerations(pendulum_points, BODY_MASS, q, dq,
                                                     gravity=GRAVITY)])

    def energy(x):
        q, dq = x[:2], x[2:]
        return (lg.kinetic_energy(pendulum_points, BODY_MASS, q, dq)
                + lg.potential_energy(pendulum_points, BODY_MASS, q, gravity=GRAVITY))

    x0 = jnp.array([2.0, -1.0, 0.0, 1.0])

    @jax.jit
    def run(x):
        def body(x, _):
            x = rk4_step(f, x, 1e-3)
            return x, energy(x)
        return jax.lax.scan(body, x, None, length=5000)[1]

    e = np.asarray(run(x0))
    e0 = float(energy(x0))
    assert np.max(np.abs(e - e0)) / abs(e0) < 1e-8


def test_contact_directions_by_ad(x64):
    """W_N of the double pendulum's tip touching the floor y = -1.5 is ∂y_tip/∂q."""

    def gap(q):
        return pendulum_points(q)[3:4] + 1.5

    q = jnp.array([0.3, -0.8])
    w = ct.contact_directions(gap, q)
    assert w.shape == (2, 1)
    np.testing.assert_allclose(w[:, 0], [L1 * np.sin(0.3), L2 * np.sin(-0.8)], rtol=1e-14)
    v = jnp.array([0.2, 0.5])
    np.testing.assert_allclose(ct.contact_velocity(w, v),
                               jax.jvp(gap, (q,), (v,))[1], rtol=1e-14)


def test_prox_and_bitmask():
    np.testing.assert_array_equal(ct.prox_nonnegative(jnp.array([-1.0, 0.0, 2.0])),
                                  [0.0, 0.0, 2.0])
    np.testing.assert_array_equal(ct.prox_interval(jnp.array([-3.0, 0.5, 3.0]), 1.0),
                                  [-1.0, 0.5, 1.0])
    assert int(ct.contact_bitmask(jnp.array([True, False, True]))) == 5
    assert int(ct.contact_bitmask(jnp.array([False]))) == 0
    # the prox update is a fixed point exactly at complementarity: Λ = 0, ξ > 0 or ξ = 0, Λ > 0
    assert float(ct.normal_prox_update(0.0, 0.3, 1.0)) == 0.0
    assert float(ct.normal_prox_update(0.75, 0.0, 1.0)) == 0.75
    np.testing.assert_allclose(ct.newton_xi(jnp.array(0.25), jnp.array(-0.5), 0.5), 0.0)


def test_contact_law_validation():
    with pytest.raises(ValueError, match="restitution_n"):
        ct.ContactLaw(restitution_n=1.5)
    with pytest.raises(ValueError, match="friction"):
        ct.ContactLaw(friction=-0.1)
    with pytest.raises(ValueError, match="n_contacts"):
        ct.ContactSystem(kinematics=lambda q: q, normal_gaps=lambda q: q[:1], n_dof=1,
                         n_contacts=0, body_mass=jnp.ones(1))
    with pytest.raises(ValueError, match="body_mass"):
        ct.ContactSystem(kinematics=lambda q: q, normal_gaps=lambda q: q[:1], n_dof=1,
                         n_contacts=1)
