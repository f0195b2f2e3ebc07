"""Moreau midpoint time-stepping and its prox solver (thesis §2.4.1, §2.2.2-2.2.3) against
analytic solutions: resting contact, Coulomb stick and slip, impacts with e_N = 0 and 1, an
unsolved contact problem, the contact-by-contact solve against an enumeration of contact
modes, and the NumPy twin of the benchmark."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbasin.core.system import RUNNING
from jaxbasin.mechanics import ContactLaw, ContactSystem
from jaxbasin.simulate import timestepping as ts
from jaxbasin.systems.two_carts.dynamics import TwoCarts

MASS, G, MU = 2.0, 9.81, 0.4


def _identity(q):
    return q


def _height(q):
    return q[1:2]


def _horizontal(q):
    return q[0:1]


def point_on_floor(restitution=0.0, friction=MU):
    """A point mass (x, y) over the floor y = 0, gravity along -y."""
    return ContactSystem(kinematics=_identity, normal_gaps=_height, tangent_gaps=_horizontal,
                         n_dof=2, n_contacts=1, body_mass=np.array([MASS, MASS]),
                         gravity=np.array([0.0, G]),
                         law=ContactLaw(restitution_n=restitution, friction=friction))


def run(system, settings, q0, v0, n, u=None):
    s0 = ts.initial_state(system, q0, v0)
    return ts.simulate(system, settings, s0, n, u)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_resting_contact_neither_drifts_nor_penetrates(dtype):
    with jax.enable_x64(dtype == "float64"):
        dt = 1e-3
        sys_ = point_on_floor()
        final, traj = run(sys_, ts.TimeStepSettings(dt=dt), jnp.zeros(2, dtype),
                          jnp.zeros(2, dtype), 2000)
        assert np.all(np.asarray(traj.q) == 0.0)  # exactly: ξ_N = 0 keeps γ_N⁺ = 0
        np.testing.assert_allclose(traj.impulse_n, MASS * G * dt, rtol=1e-6)
        assert np.all(np.asarray(traj.closed) == 1)
        assert np.all(np.asarray(traj.status) == RUNNING)
        # coupled contacts (a rod flat on its two ends): rounding must not open them
        system, settings = _rod_on_floor(iterations=50)
        _, traj = run(system, settings, jnp.zeros(3, dtype), jnp.zeros(3, dtype), 2000)
        assert np.all(np.asarray(traj.closed) == 3)
        # what is left is rounding: a velocity error of eps (g dt) per step, accumulated
        # systematically over n steps, moves the rod by at most n^2 dt^2 g eps (4.7e-6 in
        # float32, 8.7e-15 in float64; measured 2.7e-9 rad and 0)
        bound = 2000**2 * dt**2 * G * float(jnp.finfo(dtype).eps)
        assert float(np.abs(np.asarray(traj.q)).max()) <= bound
        np.testing.assert_allclose(traj.impulse_n, 0.5 * G * dt, rtol=1e-5)


@pytest.mark.parametrize("push, sticks", [(0.5, True), (2.0, False)])
def test_coulomb_stick_and_slip(x64, push, sticks):
    """A block pushed by F = push * μ m g: sticks (x stays 0, Λ_T = -F dt) below μ m g, slides
    with x = ½ (F - μ m g)/m t² above it (exact for constant forces: the midpoint rule is
    the trapezoidal rule on a constant acceleration)."""
    dt, n = 1e-3, 1000
    force = push * MU * MASS * G
    u = jnp.array([force, 0.0])
    final, traj = run(point_on_floor(), ts.TimeStepSettings(dt=dt), jnp.zeros(2), jnp.zeros(2),
                      n, u)
    t = n * dt
    np.testing.assert_allclose(traj.q[:, 1], 0.0, atol=1e-15)  # no lift-off, no sinking
    np.testing.assert_allclose(traj.impulse_n, MASS * G * dt, rtol=1e-12)
    assert float(traj.residual.max()) < 1e-12
    if sticks:
        np.testing.assert_allclose(traj.q[:, 0], 0.0, atol=1e-15)
        np.testing.assert_allclose(traj.impulse_t, -force * dt, rtol=1e-12)
    else:
        accel = (force - MU * MASS * G) / MASS
        np.testing.assert_allclose(final.q[0], 0.5 * accel * t**2, rtol=1e-10)
        np.testing.assert_allclose(final.v[0], accel * t, rtol=1e-10)
        np.testing.assert_allclose(traj.impulse_t, -MU * MASS * G * dt, rtol=1e-12)


def _drop(restitution, dt, n, height=0.5):
    sys_ = point_on_floor(restitution=restitution, friction=0.0)
    return run(sys_, ts.TimeStepSettings(dt=dt), jnp.array([0.0, height]), jnp.zeros(2), n)


def test_elastic_impact_e1(x64):
    """e_N = 1: the step with the impact reverses the normal velocity (γ⁺ = -γ⁻ on impulse
    level, ξ_N = 0) and the ball climbs back to its height within O(dt)."""
    dt, height = 1e-3, 0.5
    _, traj = _drop(1.0, dt, 1200, height)
    k = int(np.argmax(np.asarray(traj.impulse_n) > 0))
    v_before, v_after = float(traj.v[k - 1, 1]), float(traj.v[k, 1])
    np.testing.assert_allclose(v_after, -v_before, rtol=1e-12)
    np.testing.assert_allclose(traj.impulse_n[k], 2 * MASS * -v_before + MASS * G * dt,
                               rtol=1e-12)
    v_impact = np.sqrt(2 * G * height)
    assert -float(traj.q[:, 1].min()) <= 0.5 * dt * v_impact + 1e-12  # penetration bound
    assert abs(float(traj.q[k:, 1].max()) - height) < 2 * v_impact * dt


def test_plastic_impact_e0(x64):
    """e_N = 0: the impact stops the ball (γ⁺ = 0) and it rests, without drift, at the depth
    of the impact step's midpoint penetration."""
    dt = 1e-3
    _, traj = _drop(0.0, dt, 600)
    k = int(np.argmax(np.asarray(traj.impulse_n) > 0))
    assert float(traj.v[k, 1]) == pytest.approx(0.0, abs=1e-15)
    y = np.asarray(traj.q[k:, 1])
    assert np.all(y == y[0]) and -y[0] <= 0.5 * dt * np.sqrt(2 * G * 0.5) + 1e-12
    np.testing.assert_allclose(traj.impulse_n[k + 1:], MASS * G * dt, rtol=1e-12)


def _rod_on_floor(iterations, warm_start=True):
    """A rod (x, y, θ), length 1, resting flat on two contacts (its ends): coupled
    contacts, Delassus G = (1/m) [[4, -2], [-2, 4]]."""
    mass, length = 1.0, 1.0

    def body(q):
        return q

    def ends(q):
        s = 0.5 * length * jnp.sin(q[2])
        return jnp.stack([q[1] - s, q[1] + s])

    system = ContactSystem(kinematics=body, normal_gaps=ends, n_dof=3, n_contacts=2,
                           body_mass=np.array([mass, mass, mass * length**2 / 12]),
                           gravity=np.array([0.0, G, 0.0]))
    settings = ts.TimeStepSettings(dt=1e-3, iterations=iterations, warm_start=warm_start)
    return system, settings


def test_coupled_contacts_converge_or_report_unsolved(x64):
    system, settings = _rod_on_floor(iterations=50)
    _, traj = run(system, settings, jnp.zeros(3), jnp.zeros(3), 50)
    np.testing.assert_allclose(traj.impulse_n, 0.5 * G * 1e-3, rtol=1e-10)
    assert np.all(np.asarray(traj.closed) == 3)
    assert float(traj.residual.max()) < 1e-10
    np.testing.assert_allclose(traj.q, 0.0, atol=1e-15)
    # one Gauss-Seidel sweep from zero cannot solve the coupled problem: marked, frozen
    system, settings = _rod_on_floor(iterations=1, warm_start=False)
    _, traj = run(system, settings, jnp.zeros(3), jnp.zeros(3), 5)
    assert float(traj.residual[0]) > settings.tolerance
    assert np.all(np.asarray(traj.status) == ts.UNSOLVED)
    np.testing.assert_array_equal(traj.q[1:], traj.q[:1].repeat(4, 0))


def test_frictionless_system_skips_tangential_rows(x64):
    """A ``frictionless`` system (no tangent gaps, W_T = 0) leaves the tangential rows out of
    the contact problem; with W_T given and μ = 0 the tangential impulses are clipped to
    [-0, 0] and the normal rows see the same sums, so both runs agree to rounding."""
    system, settings = _rod_on_floor(iterations=50)

    def ends_x(q):
        c = 0.5 * jnp.cos(q[2])
        return jnp.stack([q[0] - c, q[0] + c])

    with_rows = ContactSystem(kinematics=system.kinematics, normal_gaps=system.normal_gaps,
                              tangent_gaps=ends_x, n_dof=3, n_contacts=2,
                              body_mass=system.body_mass, gravity=system.gravity)
    assert system.frictionless and not with_rows.frictionless
    q0, v0 = jnp.array([0.0, 0.02, 0.1]), jnp.array([0.3, -0.5, 0.0])
    _, skip = run(system, settings, q0, v0, 300)
    _, full = run(with_rows, settings, q0, v0, 300)
    assert np.all(np.asarray(skip.closed) == np.asarray(full.closed))
    assert np.asarray(skip.closed).max() == 3  # both ends hit the floor
    for name in ("q", "v", "impulse_n"):
        np.testing.assert_allclose(getattr(skip, name), getattr(full, name), rtol=1e-13,
                                   atol=1e-15)
    assert np.all(np.asarray(skip.impulse_t) == 0) and np.all(np.asarray(full.impulse_t) == 0)


def test_small_dot_is_matmul(x64):
    rng = np.random.default_rng(5)
    a, b, x = rng.normal(size=(3, 4)), rng.normal(size=(4, 2)), rng.normal(size=4)
    np.testing.assert_allclose(ts.small_dot(jnp.asarray(a), jnp.asarray(b)), a @ b,
                               rtol=1e-14)
    np.testing.assert_allclose(ts.small_dot(jnp.asarray(a), jnp.asarray(x)), a @ x,
                               rtol=1e-14)
    big = rng.normal(size=(2, ts.UNROLLED_SOLVE_MAX_N + 1))
    y = rng.normal(size=ts.UNROLLED_SOLVE_MAX_N + 1)
    np.testing.assert_allclose(ts.small_dot(jnp.asarray(big), jnp.asarray(y)), big @ y,
                               rtol=1e-14)


def test_step_vmaps_and_jits():
    carts = TwoCarts()
    settings = ts.TimeStepSettings(dt=2e-3)
    rng = np.random.default_rng(3)
    q = jnp.asarray(rng.uniform(0.0, 0.3, (8, 2)), jnp.float32)
    v = jnp.asarray(rng.uniform(-0.3, 0.3, (8, 2)), jnp.float32)
    states = jax.vmap(lambda q, v: ts.initial_state(carts, q, v))(q, v)
    step = jax.jit(jax.vmap(ts.make_step(carts, settings), in_axes=(0, None)))
    batch = step(states, None)
    for i in range(3):
        one = ts.moreau_step(carts, settings, ts.initial_state(carts, q[i], v[i]))
        np.testing.assert_allclose(batch.q[i], one.q, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(batch.impulse_n[i], one.impulse_n, rtol=1e-6, atol=1e-7)


def test_settings_validation():
    with pytest.raises(ValueError, match="dt"):
        ts.TimeStepSettings(dt=0.0)
    with pytest.raises(ValueError, match="relaxation"):
        ts.TimeStepSettings(relaxation=2.0)
    with pytest.raises(ValueError, match="iterations"):
        ts.TimeStepSettings(iterations=0)
    with pytest.raises(ValueError, match="shape"):
        ts.initial_state(TwoCarts(), jnp.zeros(3), jnp.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        ts.initial_state(TwoCarts(), jnp.array([np.nan, 0.0]), jnp.zeros(2))


def test_numpy_twin_matches_jax_stepper():
    """The benchmark's hand-vectorized NumPy stepper computes the JAX stepper's states."""
    from jaxbasin.systems.two_carts import numpy_twin as bench

    carts = TwoCarts()
    q0, v0 = bench.initial_batch(256, seed=1)
    settings = ts.TimeStepSettings(dt=1e-3, iterations=bench.ITERATIONS)
    final, _ = jax.vmap(lambda q, v: ts.simulate(carts, settings, ts.initial_state(carts, q, v),
                                                 400))(jnp.asarray(q0), jnp.asarray(v0))
    twin = bench.NumpyTwoCarts(carts, 1e-3, bench.ITERATIONS)
    q, v, impulse = twin.run(q0.astype(np.float64), v0.astype(np.float64), 400)
    np.testing.assert_allclose(final.q, q, atol=2e-5)
    np.testing.assert_allclose(final.v, v, atol=2e-4)


# -- the contact-by-contact solve ----------------------------------------------------------

def exact_frictional_impulses(g, c, mu):
    """Every solution of the planar frictional contact problem ``ξ = G Λ + c`` (ordering
    ``[N_0.., T_0..]``), by enumerating each contact's mode (open, stick, slide ±) and
    solving the linear equations of the combination with NumPy: the reference."""
    nc = len(mu)
    solutions = []
    for modes in itertools.product(range(4), repeat=nc):
        a, b = [], []
        for i, mode in enumerate(modes):
            n_row, t_row = i, nc + i
            if mode == 0:  # open: Λ_N = Λ_T = 0
                a += [np.eye(2 * nc)[n_row], np.eye(2 * nc)[t_row]]
                b += [0.0, 0.0]
            elif mode == 1:  # stick: ξ_N = ξ_T = 0
                a += [g[n_row], g[t_row]]
                b += [-c[n_row], -c[t_row]]
            else:  # slide: ξ_N = 0, Λ_T = s μ Λ_N
                s = 1.0 if mode == 2 else -1.0
                row = np.eye(2 * nc)[t_row] - s * mu[i] * np.eye(2 * nc)[n_row]
                a += [g[n_row], row]
                b += [-c[n_row], 0.0]
        try:
            lam = np.linalg.solve(np.array(a), np.array(b))
        except np.linalg.LinAlgError:
            continue
        if prox_residual(g, c, mu, lam) < 1e-9:
            solutions.append(lam)
    return solutions


def prox_residual(g, c, mu, lam):
    """max over rows of ``|Λ - prox(Λ - ξ / G_ii)| G_ii`` (velocity units), NumPy."""
    nc = len(mu)
    xi = g @ lam + c
    d = np.diag(g)
    ln, lt = lam[:nc], lam[nc:]
    rn = np.abs(ln - np.maximum(ln - xi[:nc] / d[:nc], 0.0)) * d[:nc]
    rt = np.abs(lt - np.clip(lt - xi[nc:] / d[nc:], -mu * ln, mu * ln)) * d[nc:]
    return max(rn.max(), rt.max())


def test_one_contact_solve_is_exact(x64):
    """``coulomb_contact_solve`` on 2000 random positive definite blocks, offsets and μ
    (open, sticking and both sliding modes all occur): the prox equations hold to rounding
    and the impulses equal the enumerated reference, which is unique here."""
    from jaxbasin.mechanics.contacts import coulomb_contact_solve

    rng = np.random.default_rng(3)
    n = 2000
    w = rng.normal(size=(n, 3, 2))  # W (n_dof = 3, N and T) of one contact
    mass = rng.uniform(0.2, 5.0, size=(n, 3))
    g = np.einsum("kia,ki,kib->kab", w, 1.0 / mass, w)
    c = rng.normal(size=(n, 2))
    mu = rng.uniform(0.0, 2.0, size=n)
    ln, lt = coulomb_contact_solve(g[:, 0, 0], g[:, 0, 1], g[:, 1, 1], c[:, 0], c[:, 1], mu)
    ln, lt = np.asarray(ln), np.asarray(lt)
    modes = set()
    for k in range(n):
        lam = np.array([ln[k], lt[k]])
        assert prox_residual(g[k], c[k], mu[k:k + 1], lam) < 1e-12
        ref = exact_frictional_impulses(g[k], c[k], mu[k:k + 1])
        assert any(np.allclose(lam, r, atol=1e-10) for r in ref)
        modes.add("open" if ln[k] == 0 else "stick" if abs(lt[k]) < mu[k] * ln[k] * (1 - 1e-9)
                  else "slide+" if lt[k] > 0 else "slide-")
    assert modes == {"open", "stick", "slide+", "slide-"}


def test_friction_cone_projection(x64):
    """``project_friction_cone``: in the cone, and the variational inequality of a
    projection ``(x - p)·(y - p) <= 0`` against 500 points ``y`` of the cone."""
    from jaxbasin.mechanics.contacts import project_friction_cone

    rng = np.random.default_rng(4)
    x = rng.normal(size=(300, 2))
    mu = rng.uniform(0.0, 2.0, size=300)
    pn, pt = map(np.asarray, project_friction_cone(x[:, 0], x[:, 1], mu))
    assert np.all(pn >= 0) and np.all(np.abs(pt) <= mu * pn + 1e-15)
    yn = rng.uniform(0, 3, size=500)
    for k in range(300):
        yt = rng.uniform(-1, 1, size=500) * mu[k] * yn
        inner = (x[k, 0] - pn[k]) * (yn - pn[k]) + (x[k, 1] - pt[k]) * (yt - pt[k])
        assert inner.max() <= 1e-12


#: A four-link walker's foot landing with friction (push of 0.1 rad, 0.3 m/s, step 287,
#: both feet closed, μ = 0.8): the Delassus matrix and offset in the solver's ordering
#: [N_0, N_1, T_0, T_1]. Row-by-row Gauss–Seidel sweeps cycle with period 2 here (the
#: landing foot's Λ_N alternated between 0.0206 and 0, residual 5.2e-4 m/s, docs/multilink.md).
LANDING_G = np.array([
    [2.5051951007212688e-02, 1.2212525322969008e-02, 7.7873599760656359e-02,
     1.3761433559736501e-03],
    [1.2212525322969009e-02, 2.7086784494239836e-02, -1.0923730183615434e-03,
     -8.3952423014083816e-02],
    [7.7873599760656345e-02, -1.0923730183615417e-03, 5.5664959642836775e-01,
     1.9740734899116678e-04],
    [1.3761433559736668e-03, -8.3952423014083816e-02, 1.9740734899121977e-04,
     5.5478961784946157e-01]])
LANDING_C = np.array([-0.04602799410360449, -0.06604503351331842, -0.23887748308766216,
                      0.08603956970287296])


def test_landing_with_friction_converges_to_the_exact_impulses(x64):
    """The sweeps, contact by contact, on the landing where row-by-row sweeps cycled:
    the residual falls below 1e-12 m/s in 40 sweeps from zero and the impulses are the
    problem's only solution (landing foot sliding forward, stance foot sticking)."""
    mu = np.array([0.8, 0.8])
    (ref,) = exact_frictional_impulses(LANDING_G, LANDING_C, mu)
    zeros = jnp.zeros(2)
    ln, lt, res = ts.solve_contact_impulses(jnp.asarray(LANDING_G), jnp.asarray(LANDING_C),
                                            jnp.array([True, True]), jnp.asarray(mu), 1.0,
                                            40, zeros, zeros)
    assert float(res) < 1e-12
    np.testing.assert_allclose(np.concatenate([ln, lt]), ref, rtol=1e-10, atol=1e-14)
    assert abs(ref[2] - 0.8 * ref[0]) < 1e-14 and abs(ref[3]) < 0.8 * ref[1]
