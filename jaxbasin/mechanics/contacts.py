"""Unilateral contacts, Newton impact and Coulomb friction in prox form (thesis §2.2.2–2.2.3).

A contact ``i`` has a normal gap ``g_N,i(q)`` (m; ``g_N > 0`` open, ``g_N <= 0`` closed,
eq. 2.18) and, in the plane, one tangential coordinate ``g_T,i(q)`` whose rate is the
sliding velocity. Their Jacobians give the force directions (eqs. 2.15, 2.25)::

    W_N = (∂g_N/∂q)ᵀ  (n, nc),   W_T = (∂g_T/∂q)ᵀ  (n, nc),
    γ_N = W_Nᵀ q' (+ w_N),       γ_T = W_Tᵀ q' (+ w_T)

(``w = ∂g/∂t`` is zero for the fixed surfaces used here), both by ``jax.jacfwd`` of the
user's gap functions.

On impulse level (what a time-stepper solves, §2.4.1) the laws are, per closed contact:

- Newton's impact law with Signorini's condition (eqs. 2.20–2.23): ``ξ_N = γ_N⁺ + e_N γ_N⁻``,
  ``0 <= ξ_N ⊥ Λ_N >= 0``, i.e. ``Λ_N = prox_{C_N}(Λ_N - r ξ_N)`` with ``C_N = R⁺``;
- Coulomb friction (eqs. 2.27–2.30): ``ξ_T = γ_T⁺ + e_T γ_T⁻``,
  ``Λ_T = prox_{C_T}(Λ_T - r ξ_T)`` with ``C_T = [-μ Λ_N, μ Λ_N]``.

``prox_C(z)`` is the point of the convex set ``C`` closest to ``z`` (thesis Def. A.5): for
``R⁺`` it is ``max(z, 0)``, for an interval a clip. Any ``r > 0`` gives the same solutions;
``r`` only sets how fast a fixed-point iteration on these equations converges (the solver in
``jaxbasin.simulate.timestepping`` takes ``r_i = α / G_ii`` from the Delassus matrix).

``ContactSystem`` combines a multibody model (``jaxbasin.mechanics.lagrangian``) with gap
functions into what the time-stepper needs; systems whose parameters must be traced (the
two carts) implement the same methods themselves.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import check_range
from jaxbasin.mechanics import lagrangian

GapFunction = Callable[[jax.Array], jax.Array]

#: Largest number of contacts the closed-contact bitmask (int32) can hold.
MAX_CONTACTS = 31


def contact_directions(gap: GapFunction, q: jax.Array) -> jax.Array:
    """``W = (∂g/∂q)ᵀ``, shape ``(n, nc)``, of a gap function ``g: (n,) -> (nc,)`` (eq. 2.15)."""
    return jax.jacfwd(gap)(q).T


def contact_velocity(directions: jax.Array, v: jax.Array) -> jax.Array:
    """``γ = Wᵀ q'``, shape ``(nc,)`` (eqs. 2.15, 2.25, scleronomic contacts: ``w = 0``)."""
    return directions.T @ v


def closed_contacts(gaps: jax.Array) -> jax.Array:
    """Closed contacts ``g_N <= 0`` (eq. 2.18), ``(nc,)`` bool."""
    return gaps <= 0


def contact_bitmask(closed: jax.Array) -> jax.Array:
    """The closed contacts as an int32 bitmask: bit ``i`` set when contact ``i`` is closed."""
    closed = jnp.asarray(closed)
    weights = jnp.left_shift(jnp.int32(1), jnp.arange(closed.shape[-1], dtype=jnp.int32))
    return jnp.sum(jnp.where(closed, weights, 0), axis=-1).astype(jnp.int32)


def newton_xi(gamma_end: jax.Array, gamma_start: jax.Array, restitution) -> jax.Array:
    """``ξ = γ⁺ + e γ⁻`` (eqs. 2.20, 2.27): zero when the impact law holds with equality."""
    return gamma_end + restitution * gamma_start


def prox_nonnegative(z: jax.Array) -> jax.Array:
    """``prox_{R⁺}(z) = max(z, 0)``: the admissible normal impulses ``C_N`` (eq. 2.23)."""
    return jnp.maximum(z, 0.0)


def prox_interval(z: jax.Array, bound: jax.Array) -> jax.Array:
    """``prox_{[-b, b]}(z)``: the admissible friction impulses ``C_T`` with ``b = μ Λ_N``
    (eq. 2.30)."""
    return jnp.clip(z, -bound, bound)


def normal_prox_update(impulse_n, xi_n, r):
    """One fixed-point update of eq. 2.23: ``Λ_N <- prox_{R⁺}(Λ_N - r ξ_N)``."""
    return prox_nonnegative(impulse_n - r * xi_n)




def coulomb_contact_solve(g_nn, g_nt, g_tt, c_n, c_t, friction):
    """The exact impulses ``(Λ_N, Λ_T)`` of one planar contact with the others held fixed.

    Solves Signorini's and Coulomb's laws on impulse level (eqs. 2.20–2.23, 2.27–2.30) for
    the contact's own 2×2 block of the Delassus matrix, ``ξ_N = g_nn Λ_N + g_nt Λ_T + c_n``,
    ``ξ_T = g_nt Λ_N + g_tt Λ_T + c_t`` (``c``: ξ with this contact's impulses at zero),
    by trying the contact's modes in turn, each a closed form:

    - open: ``c_n >= 0`` gives ``Λ = 0``;
    - sticking: ``ξ = 0``, valid when ``Λ_N >= 0`` and ``|Λ_T| <= μ Λ_N``;
    - sliding with ``Λ_T = s μ Λ_N`` (``s = ±1``): ``ξ_N = 0`` gives
      ``Λ_N = -c_n / (g_nn + s μ g_nt)``, valid when that denominator is positive and
      ``s ξ_T <= 0`` (the impulse opposes the slip).

    A null tangential direction (``g_tt <= 0``: ``W_T = 0`` there) gets ``Λ_T = 0``. Where
    rounding leaves no mode valid (at the borders between modes) the sliding candidate
    whose slip ``ξ_T`` is nearer to zero is taken. Solving the normal and tangential
    rows of a contact together is what makes the block Gauss–Seidel sweeps of
    ``jaxbasin.simulate.timestepping`` converge where row-by-row sweeps cycle (a foot
    landing with friction, docs/timestepping.md). All arguments broadcast elementwise;
    ``g_nn > 0``.
    """
    tiny = jnp.finfo(jnp.result_type(g_nn, jnp.float32)).tiny
    # sticking by the Schur complement (exactly -c_n / g_nn, -c_t / g_tt when g_nt = 0)
    inv_nn = 1.0 / jnp.maximum(g_nn, tiny)
    schur = g_tt - g_nt * g_nt * inv_nn
    stick_t = (g_nt * c_n * inv_nn - c_t) / jnp.where(schur > 0, schur, 1.0)
    stick_n = -(c_n + g_nt * stick_t) * inv_nn
    stick_ok = (schur > 0) & (stick_n >= 0) & (jnp.abs(stick_t) <= friction * stick_n)
    den_p = g_nn + friction * g_nt  # Λ_T = +μ Λ_N, needs ξ_T <= 0
    den_m = g_nn - friction * g_nt  # Λ_T = -μ Λ_N, needs ξ_T >= 0
    slide_p = -c_n / jnp.maximum(den_p, tiny)
    slide_m = -c_n / jnp.maximum(den_m, tiny)
    xi_tp = (g_nt + friction * g_tt) * slide_p + c_t
    xi_tm = (g_nt - friction * g_tt) * slide_m + c_t
    ok_p = (den_p > 0) & (xi_tp <= 0)
    ok_m = (den_m > 0) & (xi_tm >= 0)
    # no mode passed (rounding at a mode border): the candidate with the smaller slip
    prefer_p = ok_p | (~ok_m & (jnp.abs(xi_tp) <= jnp.abs(xi_tm)) & (den_p > 0))
    prefer_p = prefer_p | (den_m <= 0)
    slide_n = jnp.where(prefer_p, slide_p, slide_m)
    slide_t = jnp.where(prefer_p, friction, -friction) * slide_n
    lam_n = jnp.where(stick_ok, stick_n, slide_n)
    lam_t = jnp.where(stick_ok, stick_t, slide_t)
    null_t = g_tt <= 0
    lam_n = jnp.where(null_t, -c_n * inv_nn, lam_n)
    lam_t = jnp.where(null_t, 0.0, lam_t)
    open_ = c_n >= 0
    return jnp.where(open_, 0.0, lam_n), jnp.where(open_, 0.0, lam_t)


def project_friction_cone(impulse_n, impulse_t, friction):
    """The point of the cone ``{Λ_N >= 0, |Λ_T| <= μ Λ_N}`` nearest to ``(Λ_N, Λ_T)``
    (elementwise; Euclidean in the impulse plane)."""
    inside = jnp.abs(impulse_t) <= friction * impulse_n
    s = jnp.where(impulse_t >= 0, 1.0, -1.0)
    # onto the edge ray (1, s μ): length (Λ_N + μ|Λ_T|) / (1 + μ²), clipped at 0
    along = jnp.maximum(impulse_n + friction * jnp.abs(impulse_t), 0.0) / (1.0 + friction ** 2)
    return (jnp.where(inside, impulse_n, along),
            jnp.where(inside, impulse_t, s * friction * along))


@pytree_dataclass
class ContactLaw:
    """Impact and friction coefficients, each a scalar (all contacts) or ``(nc,)``.

    Args:
      restitution_n: ``e_N`` in [0, 1], Newton's normal restitution (eq. 2.19).
      restitution_t: ``e_T`` in [0, 1], tangential restitution (eq. 2.27; usually 0).
      friction: ``μ`` >= 0, Coulomb's friction coefficient (eq. 2.24); 0 is frictionless.
    """

    restitution_n: float = 0.0
    restitution_t: float = 0.0
    friction: float = 0.0

    def __post_init__(self):
        for name, low, high in (("restitution_n", 0.0, 1.0), ("restitution_t", 0.0, 1.0),
                                ("friction", 0.0, 1e3)):
            value = getattr(self, name)
            if isinstance(value, jax.core.Tracer):  # built inside a trace: checked before
                continue
            for v in np.ravel(np.asarray(value)).tolist():  # NumPy: jnp would trace
                check_range(name, v, low, high)

    def per_contact(self, n_contacts: int, dtype=None):
        """``(e_N, e_T, μ)``, each broadcast to ``(n_contacts,)``."""
        return tuple(jnp.broadcast_to(jnp.asarray(v, dtype), (n_contacts,))
                     for v in (self.restitution_n, self.restitution_t, self.friction))


@pytree_dataclass
class ContactSystem:
    """A planar multibody model with unilateral contacts (thesis eq. 2.1), as the
    time-stepper (``jaxbasin.simulate.timestepping``) uses it.

    Args:
      kinematics: ``f_fk: q (n,) -> x (nx,)``, body coordinates (m, rad) (static).
      normal_gaps: ``g_N: q (n,) -> (nc,)`` (m), open when positive (static).
      tangent_gaps: ``g_T: q (n,) -> (nc,)`` (m), the contact points' tangential
        coordinates; None for frictionless contacts (then ``W_T = 0``) (static).
      n_dof, n_contacts: ``n`` and ``nc`` (static).
      body_mass: ``M_bc`` (kg, kg m²), ``(nx,)`` diagonal or ``(nx, nx)``.
      gravity: ``(nx,)`` gravitational acceleration per body coordinate (m/s²) or None.
      law: the ``ContactLaw``.
      potential: extra potential ``P(q)`` in J (springs), or None (static).

    The control ``u`` of the time-stepper is a generalized force ``(n,)`` (``S F_app``).
    """

    kinematics: Callable = static_field()
    normal_gaps: Callable = static_field()
    n_dof: int = static_field()
    n_contacts: int = static_field()
    body_mass: jax.Array = None
    gravity: jax.Array | None = None
    law: ContactLaw = ContactLaw()
    tangent_gaps: Callable | None = static_field(None)
    potential: Callable | None = static_field(None)

    def __post_init__(self):
        if not isinstance(self.n_contacts, int) or not 1 <= self.n_contacts <= MAX_CONTACTS:
            raise ValueError(f"n_contacts must be an integer in [1, {MAX_CONTACTS}], "
                             f"got {self.n_contacts!r}")
        if not isinstance(self.n_dof, int) or self.n_dof < 1:
            raise ValueError(f"n_dof must be a positive integer, got {self.n_dof!r}")
        if self.body_mass is None:
            raise ValueError("body_mass must be given (the diagonal (nx,) or (nx, nx))")

    def mass_matrix(self, q):
        """``M(q)`` (n, n)."""
        return lagrangian.mass_matrix(self.kinematics, self.body_mass, q)

    def forces(self, q, v, u):
        """``h = S F_app - H(q, q')`` (n,) with ``u`` the generalized applied force."""
        return lagrangian.smooth_forces(self.kinematics, self.body_mass, q, v,
                                        gravity=self.gravity, potential=self.potential,
                                        applied=u)

    def gaps(self, q):
        """``g_N(q)`` (nc,)."""
        return self.normal_gaps(q)

    def normal_directions(self, q):
        """``W_N`` (n, nc)."""
        return contact_directions(self.normal_gaps, q)

    @property
    def frictionless(self) -> bool:
        """No ``tangent_gaps``, so ``W_T = 0`` (static): the time-stepper then leaves the
        tangential rows out of its contact problem at trace time."""
        return self.tangent_gaps is None

    def tangent_directions(self, q):
        """``W_T`` (n, nc); zeros for frictionless contacts."""
        if self.tangent_gaps is None:
            return jnp.zeros((q.shape[0], self.n_contacts), q.dtype)
        return contact_directions(self.tangent_gaps, q)

    def energy(self, q, v):
        """Kinetic plus potential energy (J)."""
        return (lagrangian.kinetic_energy(self.kinematics, self.body_mass, q, v)
                + lagrangian.potential_energy(self.kinematics, self.body_mass, q,
                                              gravity=self.gravity, potential=self.potential))
