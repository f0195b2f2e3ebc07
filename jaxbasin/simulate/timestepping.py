"""Moreau's midpoint time-stepping with a fixed-iteration prox solver (thesis §2.4.1).

A time-stepper integrates impulses, not forces: over a step the contact forces, finite or
impulsive, enter as impulses ``Λ``, so impacts, accumulations of impacts (Zeno) and resting
contact need no event detection (thesis §2.4.1–2.4.2). One step of size ``Δt`` from the
begin state ``(q_A, v_A)`` (Moreau's midpoint rule, the scheme the thesis uses with an
augmented-Lagrangian contact solver, its ref. [22]):

1. midpoint ``q_M = q_A + ½Δt v_A``; which contacts are closed is decided there:
   ``g_N(q_M) <= 0`` (eq. 2.18; in practice ``<= gap_tolerance``, a margin of 1e-6 m by
   default against rounding, see ``TimeStepSettings``); only closed contacts may carry
   impulses;
2. at ``q_M``: ``M``, ``h = S u - H(q_M, v_A)`` and the directions ``W_N``, ``W_T``
   (``jaxbasin.mechanics``); then
   ``M (v_E - v_A) = h Δt + W_N Λ_N + W_T Λ_T``;
3. the impulses solve, per closed contact, Newton's law and Coulomb's law on impulse level
   (eqs. 2.20–2.23, 2.27–2.30) with ``γ⁻ = Wᵀ v_A``, ``γ⁺ = Wᵀ v_E``:
   ``Λ_N = prox_{R⁺}(Λ_N - r_N ξ_N)``, ``Λ_T = prox_{[-μΛ_N, μΛ_N]}(Λ_T - r_T ξ_T)``;
4. end ``q_E = q_M + ½Δt v_E``.

The solver works in contact space: ``ξ = G Λ + c`` with the Delassus matrix
``G = Wᵀ M⁻¹ W`` and ``c = Wᵀ(v_A + Δt M⁻¹ h) + e ⊙ Wᵀ v_A`` (``W = [W_N W_T]``). It runs a
*fixed* number of Gauss–Seidel sweeps over the contacts, so the step has one static shape
and jits and vmaps. Each sweep visits the contacts in turn and solves one contact's normal
and tangential impulse *together*, exactly, with the others held
(``jaxbasin.mechanics.contacts.coulomb_contact_solve``: open, sticking or sliding, each a
closed form on the contact's 2×2 block of ``G``). Updating the normal and the tangential
row one after the other instead, each a prox step with ``r_i = 1 / G_ii``, is the textbook
projected Gauss–Seidel; it cycled with period 2 at the four-link walker's foot landings
(the landing foot's ``Λ_N`` alternating between two values, residual 5e-4 m/s, in float64
too), and the contact-by-contact solve converges there (``docs/timestepping.md``). The
relaxation ``α`` moves each contact's impulses by ``α`` times the step to its solution and
projects them back on the friction cone (``α = 1``: the solution itself). A system that
declares itself ``frictionless`` (``W_T = 0``, a static flag) has ``Λ_T = 0``: its
tangential rows are left out at trace time, ``W = W_N``, and a contact's update is the prox
step ``Λ_N <- max(0, Λ_N - (α / G_ii) ξ_N)``, exact for one contact at ``α = 1``. After the
sweeps the residual of the prox equations is measured in velocity units,
``max_i |Λ_i - prox(Λ_i - r_i ξ_i)| / r_i`` with ``r_i = 1 / G_ii`` (m/s for lengths in m),
which is zero exactly at a solution. A step whose residual is above ``tolerance`` (or not finite)
sets the status ``UNSOLVED``: the step is still taken, with the last iterate, but the
trajectory is marked and frozen from then on, like any terminal status of
``jaxbasin.simulate.hybrid``. A step from a state whose status is not ``RUNNING`` returns it
unchanged.

Accuracy: the scheme is first order in ``Δt`` for motions with impacts (an impact is
resolved at the step where the midpoint has penetrated, so the impact time has an O(Δt)
error and positions may penetrate by up to ``½Δt |γ_N⁻|``); resting contacts do not drift
(``ξ_N = 0`` keeps ``γ_N⁺ = 0``). Measured on the two carts against the exact solution, see
``docs/timestepping.md``. In float32 the residual is rounding-limited at ~1e-7 × the
velocity scale, which is why the default tolerance is 1e-5 (m/s).

The system is any object with the methods of ``ComplementaritySystem`` (for example
``jaxbasin.mechanics.ContactSystem`` or ``jaxbasin.systems.two_carts.dynamics.TwoCarts``).

Example::

    from jaxbasin.systems.two_carts.dynamics import TwoCarts
    carts = TwoCarts()
    settings = TimeStepSettings(dt=1e-3)
    s0 = initial_state(carts, carts.initial_q(), carts.initial_v())
    final, traj = simulate(carts, settings, s0, 60_000)   # traj.q: (60000, 2)
"""

from __future__ import annotations

from functools import partial
from typing import Protocol

import jax
import jax.numpy as jnp
import jax.scipy.linalg  # noqa: F401  (jax.scipy.linalg.cho_solve)

from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import RUNNING, UNSOLVED, check_positive_int, check_range
from jaxbasin.mechanics import contacts as ct


class ComplementaritySystem(Protocol):
    """What the time-stepper asks of a system (thesis eq. 2.1); shapes for one instance.

    ``n_dof`` = n, ``n_contacts`` = nc (static ints); ``law``: a ``ContactLaw``;
    ``mass_matrix(q) -> (n, n)``; ``forces(q, v, u) -> (n,)`` (``M q'' = forces`` without
    contacts, ``u`` the control); ``gaps(q) -> (nc,)``; ``normal_directions(q)`` and
    ``tangent_directions(q) -> (n, nc)``. Optional: ``frictionless`` (static bool, default
    False), True when ``W_T = 0`` for every ``q``, so that the solver skips the tangential
    rows."""

    n_dof: int
    n_contacts: int
    frictionless: bool

    def mass_matrix(self, q): ...

    def forces(self, q, v, u): ...

    def gaps(self, q): ...

    def normal_directions(self, q): ...

    def tangent_directions(self, q): ...


@pytree_dataclass
class TimeStepSettings:
    """How to time-step.

    Args:
      dt: step ``Δt`` in the system's time unit (s), in (0, 10].
      iterations: projected Gauss–Seidel sweeps per step (static), >= 1. Default 50.
      tolerance: largest accepted prox residual (velocity units, m/s), > 0. Default 1e-5.
      relaxation: ``α`` in (0, 2): each contact's impulses move by ``α`` times the step to
        their exact solution with the other contacts held (1: the solution itself).
      warm_start: start the sweeps from the previous step's impulses (static).
      gap_tolerance: a contact counts as closed when ``g_N(q_M) <= gap_tolerance`` (length
        units, m), in [0, 1]. Default 1e-6. With 0 (eq. 2.18 literally) a resting body whose
        impulses leave a rounding-sized upward velocity (1e-18 m/s for a rod on two
        contacts in float64) sees its contacts open for a step, falls for it and sinks by
        ``g Δt²``: a drift a step at a time. The margin is far below the scheme's O(Δt)
        position error (it moves impacts by at most this distance).
    """

    dt: float = 1e-3
    tolerance: float = 1e-5
    relaxation: float = 1.0
    gap_tolerance: float = 1e-6
    iterations: int = static_field(50)
    warm_start: bool = static_field(True)

    def __post_init__(self):
        check_range("dt", self.dt, 0.0, 10.0, low_open=True)
        check_range("tolerance", self.tolerance, 0.0, 1.0, low_open=True)
        check_range("relaxation", self.relaxation, 0.0, 2.0, low_open=True, high_open=True)
        check_range("gap_tolerance", self.gap_tolerance, 0.0, 1.0)
        check_positive_int("iterations", self.iterations)


@pytree_dataclass
class TimeStepState:
    """State after a step (or the initial state), with what the step found.

    q, v: ``(n,)`` coordinates and velocities at the step end; t: ``()`` time;
    status: ``()`` int32 (``RUNNING``, ``UNSOLVED``, ...); impulse_n, impulse_t: ``(nc,)``
    the step's impulses Λ_N, Λ_T (N s; zero for open contacts); closed: ``()`` int32 bitmask
    of the contacts closed at the step's midpoint; residual: ``()`` the prox residual (m/s).
    """

    q: jax.Array
    v: jax.Array
    t: jax.Array
    status: jax.Array
    impulse_n: jax.Array
    impulse_t: jax.Array
    closed: jax.Array
    residual: jax.Array


def initial_state(system: ComplementaritySystem, q, v, t=0.0) -> TimeStepState:
    """A running state at time ``t`` with no impulses; ``q``, ``v`` of shape ``(n,)``."""
    q = jnp.asarray(q)
    if not jnp.issubdtype(q.dtype, jnp.floating):
        q = q.astype(jnp.float32)
    v = jnp.asarray(v, q.dtype)
    n, nc = system.n_dof, system.n_contacts
    if q.shape != (n,) or v.shape != (n,):
        raise ValueError(f"q and v must have shape ({n},), got {q.shape} and {v.shape}")
    if not isinstance(q, jax.core.Tracer):
        if not bool(jnp.all(jnp.isfinite(q)) & jnp.all(jnp.isfinite(v))):
            raise ValueError(f"initial q and v must be finite, got {q} and {v}")
    zeros = jnp.zeros((nc,), q.dtype)
    return TimeStepState(q=q, v=v, t=jnp.asarray(t, q.dtype),
                         status=jnp.asarray(RUNNING, jnp.int32), impulse_n=zeros,
                         impulse_t=zeros, closed=jnp.zeros((), jnp.int32),
                         residual=jnp.zeros((), q.dtype))


#: Largest n for which ``spd_solve`` unrolls its Cholesky factorization into array ops.
UNROLLED_SOLVE_MAX_N = 8


def spd_solve(a, b):
    """``a⁻¹ b`` for a symmetric positive definite ``a`` (n, n) and ``b`` (n, k).

    For n <= ``UNROLLED_SOLVE_MAX_N`` the Cholesky factorization and both triangular solves
    are unrolled into elementwise array operations. Under ``vmap`` those stay one fused
    loop over the batch; the LAPACK custom calls of ``jax.scipy.linalg.cho_solve`` (and
    ``jnp.linalg.solve``) run matrix by matrix instead and made the vmapped two-cart step
    ~8x slower than NumPy (benchmarks/RESULTS.md). Larger n uses ``cho_solve``.
    """
    n = a.shape[0]
    if n > UNROLLED_SOLVE_MAX_N:
        return jax.scipy.linalg.cho_solve((jnp.linalg.cholesky(a), True), b)
    low = [[None] * n for _ in range(n)]
    for j in range(n):
        d = a[j, j] - sum(low[j][k] * low[j][k] for k in range(j))
        low[j][j] = jnp.sqrt(d)
        for i in range(j + 1, n):
            low[i][j] = (a[i, j] - sum(low[i][k] * low[j][k] for k in range(j))) / low[j][j]
    y = [None] * n
    for i in range(n):  # L y = b
        y[i] = (b[i] - sum(low[i][k] * y[k] for k in range(i))) / low[i][i]
    x = [None] * n
    for i in reversed(range(n)):  # Lᵀ x = y
        x[i] = (y[i] - sum(low[k][i] * x[k] for k in range(i + 1, n))) / low[i][i]
    return jnp.stack(x)


def small_dot(a, b):
    """``a @ b`` for ``a`` (r, k) and ``b`` (k,) or (k, c).

    For k <= ``UNROLLED_SOLVE_MAX_N`` the product is written out as k broadcast
    multiply-adds. Under ``vmap`` those fuse with the elementwise code around them; a
    ``dot`` of a small unbatched matrix (``W``, ``M⁻¹ W`` of the two carts) with a batched
    vector stays a separate library call per step, 20–40 µs each at a batch of 4096 on 2
    CPU cores (``benchmarks/probes/timestepping_profile.py``). Larger k uses ``a @ b``.
    """
    k = a.shape[1]
    if k > UNROLLED_SOLVE_MAX_N:
        return a @ b
    terms = [a[:, i] * b[i] if b.ndim == 1 else a[:, i, None] * b[i] for i in range(k)]
    return sum(terms[1:], terms[0])


def solve_contact_impulses(delassus, offset, closed, friction, relaxation, iterations: int,
                           impulse_n0, impulse_t0):
    """Gauss–Seidel sweeps over the contacts on the impulse laws (eqs. 2.23, 2.30), fixed
    count (module docstring).

    Contact space is ordered ``[N_0 .. N_{nc-1}, T_0 .. T_{nc-1}]`` (``m = 2 nc`` rows), or
    ``[N_0 .. N_{nc-1}]`` alone (``m = nc``) for a frictionless system, whose ``W_T = 0``
    leaves ``Λ_T = 0``: ``ξ = G Λ + c``. With friction each contact's ``(Λ_N, Λ_T)`` is
    solved exactly with the others held (``contacts.coulomb_contact_solve``), then relaxed
    by ``α`` and projected on the cone; without, ``Λ_N <- max(0, Λ_N - (α / G_ii) ξ_N)``.
    The impulses are carried as ``m`` separate arrays and each row product ``G_i Λ`` is
    written out as a sum, so under ``vmap`` a sweep is elementwise arithmetic over the batch
    that XLA fuses into one loop (a vector updated by scatters and row dots made each update
    its own batched loop plus a BLAS call). The sweeps are a rolled ``fori_loop``, one fused
    loop per sweep: unrolled, XLA fused the whole chain of sweeps into each consumer of the
    impulses (the step's outputs), doing it five times over, and a partial unroll was slower
    still (``benchmarks/RESULTS.md``).

    Args:
      delassus: ``G = Wᵀ M⁻¹ W``, ``(m, m)``.
      offset: ``c``, ``(m,)`` (ξ at zero impulse).
      closed: ``(nc,)`` bool; open contacts keep zero impulses.
      friction: ``μ``, ``(nc,)`` (unused when ``m = nc``).
      relaxation: ``α`` in (0, 2).
      iterations: number of sweeps (static).
      impulse_n0, impulse_t0: ``(nc,)`` starting impulses (zeroed where open; ``impulse_t0``
        unused when ``m = nc``).

    Returns:
      ``(Λ_N (nc,), Λ_T (nc,), residual ())``, the residual in velocity units (max over
      closed contacts of ``|Λ - prox(Λ - r ξ)| / r``, ``r = 1 / G_ii``); ``Λ_T = 0`` when
      ``m = nc``.
    """
    nc, m = closed.shape[0], delassus.shape[0]
    tangential = m == 2 * nc
    diag = jnp.diagonal(delassus)
    tiny = jnp.finfo(delassus.dtype).tiny
    r = relaxation / jnp.maximum(diag, tiny)
    start = jnp.concatenate([impulse_n0, impulse_t0]) if tangential else impulse_n0
    lam = [jnp.where(closed[i % nc], start[i], 0.0) for i in range(m)]
    # The entries the sweeps read, as separate arrays taken before the loop: under vmap
    # each is then a contiguous (batch,) operand of the loop; read inside it from the
    # batched (batch, m, m) matrix they were strided loads (the compass walker's sweeps
    # took 1.5x as long, benchmarks/RESULTS.md "Walker throughput").
    g = [[delassus[i, k] for k in range(m)] for i in range(m)]
    off = [offset[i] for i in range(m)]
    shut = [closed[i] for i in range(nc)]
    mu = [friction[i] for i in range(nc)] if tangential else None
    r_sweep = [r[i] for i in range(nc)]

    def xi(i, lam):
        return sum(g[i][k] * lam[k] for k in range(m)) + off[i]

    def sweep(_, lam):
        lam = list(lam)
        for i in range(nc):  # Gauss-Seidel: each update sees the ones before it
            if not tangential:
                lam[i] = jnp.where(shut[i],
                                   ct.normal_prox_update(lam[i], xi(i, lam), r_sweep[i]), 0.0)
                continue
            j = nc + i
            g_nn, g_nt, g_tt = g[i][i], g[i][j], g[j][j]
            # ξ of this contact with its own impulses taken out
            c_n = xi(i, lam) - g_nn * lam[i] - g_nt * lam[j]
            c_t = xi(j, lam) - g_nt * lam[i] - g_tt * lam[j]
            lam_n, lam_t = ct.coulomb_contact_solve(g_nn, g_nt, g_tt, c_n, c_t, mu[i])
            # relaxation: α = 1 takes the block's solution; else step towards it and
            # project back on the friction cone
            lam_n, lam_t = ct.project_friction_cone(
                lam[i] + relaxation * (lam_n - lam[i]),
                lam[j] + relaxation * (lam_t - lam[j]), mu[i])
            lam[i] = jnp.where(shut[i], lam_n, 0.0)
            lam[j] = jnp.where(shut[i], lam_t, 0.0)
        return lam

    lam = jax.lax.fori_loop(0, iterations, sweep, lam)
    r = 1.0 / jnp.maximum(diag, tiny)  # the residual's scale, whatever α
    lam_n = jnp.stack(lam[:nc])
    xi_n = jnp.stack([xi(i, lam) for i in range(nc)])
    r_n = r[:nc]
    res = jnp.abs(lam_n - ct.prox_nonnegative(lam_n - r_n * xi_n)) / r_n
    if tangential:
        lam_t = jnp.stack(lam[nc:])
        xi_t = jnp.stack([xi(j, lam) for j in range(nc, m)])
        r_t = r[nc:]
        res_t = jnp.abs(lam_t - ct.prox_interval(lam_t - r_t * xi_t, friction * lam_n)) / r_t
        # a null tangential direction (G_TT = 0, W_T = 0) has nothing to solve
        res = jnp.maximum(res, jnp.where(diag[nc:] > 0, res_t, 0.0))
    else:
        lam_t = jnp.zeros_like(lam_n)
    residual = jnp.max(jnp.where(closed, res, 0.0))
    return lam_n, lam_t, residual


def moreau_step(system: ComplementaritySystem, settings: TimeStepSettings,
                state: TimeStepState, u=None, dt=None) -> TimeStepState:
    """One Moreau midpoint step (module docstring); ``u`` is the system's control (held
    over the step; None for no control). Pure; jit and vmap over ``state`` (and ``u``).

    ``dt``: the step's length instead of ``settings.dt`` (a traced () value allowed, >= 0;
    not checked): a part of a step, to end it at an event located inside it. ``dt = 0`` is
    the step's limit as ``Δt -> 0``, a pure impact ``M (v_E - v_A) = W Λ`` at ``q_A``
    (thesis §2.4.1: the impact law on velocity level, no finite forces).

    ``M⁻¹ W`` is solved apart from ``M⁻¹ h``: where ``M`` and ``W`` do not depend on ``q``
    (the two carts) they, ``M⁻¹ W`` and the Delassus matrix stay unbatched under ``vmap``,
    computed once for the whole batch (and hoisted by XLA out of a loop over steps)."""
    dt = jnp.asarray(settings.dt if dt is None else dt, state.q.dtype)
    q_a, v_a = state.q, state.v
    q_m = q_a + 0.5 * dt * v_a
    nc = system.n_contacts
    frictionless = getattr(system, "frictionless", False)

    mass = system.mass_matrix(q_m)
    force = system.forces(q_m, v_a, u)
    w = system.normal_directions(q_m)
    if not frictionless:
        w = jnp.concatenate([w, system.tangent_directions(q_m)], axis=1)
    v_free = v_a + spd_solve(mass, (dt * force)[:, None])[:, 0]
    minv_w = spd_solve(mass, w)
    delassus = small_dot(w.T, minv_w)
    e_n, e_t, mu = system.law.per_contact(nc, q_a.dtype)
    restitution = e_n if frictionless else jnp.concatenate([e_n, e_t])
    offset = small_dot(w.T, v_free) + restitution * small_dot(w.T, v_a)

    closed = ct.closed_contacts(system.gaps(q_m) - settings.gap_tolerance)
    if settings.warm_start:
        lam_n0, lam_t0 = state.impulse_n, state.impulse_t
    else:
        lam_n0 = lam_t0 = jnp.zeros((nc,), q_a.dtype)
    lam_n, lam_t, residual = solve_contact_impulses(
        delassus, offset, closed, mu, jnp.asarray(settings.relaxation, q_a.dtype),
        settings.iterations, lam_n0, lam_t0)
    lam = lam_n if frictionless else jnp.concatenate([lam_n, lam_t])
    v_e = v_free + small_dot(minv_w, lam)
    q_e = q_m + 0.5 * dt * v_e

    solved = residual <= settings.tolerance  # False for NaN too
    status = jnp.where(solved, RUNNING, UNSOLVED).astype(jnp.int32)
    new = TimeStepState(q=q_e, v=v_e, t=state.t + dt, status=status, impulse_n=lam_n,
                        impulse_t=lam_t, closed=ct.contact_bitmask(closed),
                        residual=residual)
    running = state.status == RUNNING
    return jax.tree_util.tree_map(lambda a, b: jnp.where(running, a, b), new, state)


def make_step(system: ComplementaritySystem, settings: TimeStepSettings):
    """``step(state, u) -> state``: ``moreau_step`` with the system and settings bound."""
    return partial(moreau_step, system, settings)


@partial(jax.jit, static_argnames=("n_steps",))
def simulate(system: ComplementaritySystem, settings: TimeStepSettings,
             state: TimeStepState, n_steps: int, u=None):
    """``n_steps`` Moreau steps in one ``lax.scan`` (jitted; vmap over ``state`` for a batch).

    Returns:
      ``(final, trajectory)``: the last state and every step's state stacked along a new
      leading axis of length ``n_steps`` (``trajectory.q``: ``(n_steps, n)``; the initial
      state is not included).
    """

    def body(s, _):
        s = moreau_step(system, settings, s, u)
        return s, s

    return jax.lax.scan(body, state, None, length=n_steps)
