"""Equations of motion of a multibody system by automatic differentiation (thesis §2.2.1).

Thesis Algorithm 2.1 derives the equations of motion ``M(q) q'' + H(q, q') = F`` from the
forward kinematics of the bodies and their mass matrix; the thesis did this symbolically.
Here every derivative is taken by JAX (``jax.jacfwd``, ``jax.jvp``, ``jax.grad``) on the
user's kinematics function, so nothing is derived by hand:

1. ``J(q) = ∂f_fk/∂q``, the Jacobian of the body coordinates ``x = f_fk(q)`` (eq. 2.5);
2. ``M(q) = Jᵀ M_bc J`` (eq. 2.6), with ``M_bc`` the body mass matrix: for each body
   coordinate its mass (translations) or rotational inertia (rotation angles), so that the
   kinetic energy is ``K = ½ x'ᵀ M_bc x'`` (eq. 2.4);
3. ``H(q, q') = M'(q, q') q' - ½ ∂(q'ᵀ M(q) q')/∂q + ∂P/∂q`` (eq. 2.9), where
   ``M' = dM/dt = ∂M/∂q · q'`` is a ``jvp`` of ``M`` along ``q'`` and the middle term is the
   gradient of twice the kinetic energy at fixed ``q'``.

Sign convention (the thesis's): ``H`` is on the *left*, ``M q'' + H = F_nc``. It holds the
Coriolis and centrifugal terms and the gradient of the potential ``P`` (gravity, springs).
``smooth_forces`` returns ``h = F_nc - H``, the force vector on the *right* of
``M q'' = h``, which is what the time-stepper integrates (``jaxbasin.simulate.timestepping``).

Potential (Algorithm 2.1, line 4): gravity ``P_g(q) = f_fk(q)ᵀ M_bc g``, with ``g`` a
vector in body-coordinate space holding the gravitational acceleration (m/s², positive) at
each body's *vertical* coordinate and zero elsewhere, so ``P_g = Σ m_i 9.81 y_i``; any
further potential (springs) is a function ``P_extra(q)`` added to it.

All functions are pure and trace under ``jit`` and ``vmap``. The kinematics must be a JAX
function ``q (n,) -> x (nx,)``; ``body_mass`` is ``(nx, nx)`` (or ``(nx,)``, its diagonal).

Example (a planar pendulum of length 1 m, mass 2 kg, angle from the downward vertical)::

    fk = lambda q: jnp.stack([jnp.sin(q[0]), -jnp.cos(q[0])])
    mb = jnp.array([2.0, 2.0])
    g = jnp.array([0.0, 9.81])
    M = mass_matrix(fk, mb, q)                   # [[2.0]]
    H = bias_forces(fk, mb, q, dq, gravity=g)   # [2 * 9.81 * sin(q0)]
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
import jax.scipy.linalg  # noqa: F401  (jax.scipy.linalg.cho_solve)

Kinematics = Callable[[jax.Array], jax.Array]
Potential = Callable[[jax.Array], jax.Array]


def _body_mass_matrix(body_mass: jax.Array) -> jax.Array:
    """``M_bc`` as a square matrix (a 1-D argument is its diagonal)."""
    body_mass = jnp.asarray(body_mass)
    return jnp.diag(body_mass) if body_mass.ndim == 1 else body_mass


def kinematics_jacobian(kinematics: Kinematics, q: jax.Array) -> jax.Array:
    """``J = ∂f_fk/∂q`` (eq. 2.5), shape ``(nx, n)``, by forward-mode AD."""
    return jax.jacfwd(kinematics)(q)


def mass_matrix(kinematics: Kinematics, body_mass: jax.Array, q: jax.Array) -> jax.Array:
    """Generalized mass matrix ``M(q) = Jᵀ M_bc J`` (eq. 2.6), shape ``(n, n)``.

    Args:
      kinematics: ``f_fk``, ``q (n,) -> x (nx,)`` body coordinates (m, rad).
      body_mass: ``M_bc``, ``(nx, nx)`` or its diagonal ``(nx,)`` (kg, kg m²).
      q: generalized coordinates, ``(n,)``.
    """
    jac = kinematics_jacobian(kinematics, q)
    return jac.T @ _body_mass_matrix(body_mass) @ jac


def gravity_potential(kinematics: Kinematics, body_mass: jax.Array, gravity: jax.Array,
                      q: jax.Array) -> jax.Array:
    """``P_g(q) = f_fk(q)ᵀ M_bc g`` (Algorithm 2.1, line 4), in J; ``gravity`` is ``(nx,)``."""
    return kinematics(q) @ (_body_mass_matrix(body_mass) @ jnp.asarray(gravity))


def kinetic_energy(kinematics: Kinematics, body_mass: jax.Array, q: jax.Array,
                   dq: jax.Array) -> jax.Array:
    """``K = ½ q'ᵀ M(q) q'`` (eq. 2.4), in J."""
    return 0.5 * dq @ mass_matrix(kinematics, body_mass, q) @ dq


def potential_energy(kinematics: Kinematics, body_mass: jax.Array, q: jax.Array, *,
                     gravity: jax.Array | None = None,
                     potential: Potential | None = None) -> jax.Array:
    """``P(q) = P_g(q) + P_extra(q)`` in J (either part may be absent: then it is 0)."""
    total = jnp.zeros((), jnp.result_type(q))
    if gravity is not None:
        total = total + gravity_potential(kinematics, body_mass, gravity, q)
    if potential is not None:
        total = total + potential(q)
    return total


def bias_forces(kinematics: Kinematics, body_mass: jax.Array, q: jax.Array, dq: jax.Array,
                *, gravity: jax.Array | None = None,
                potential: Potential | None = None) -> jax.Array:
    """``H(q, q') = M' q' - ½ ∂(q'ᵀ M q')/∂q + ∂P/∂q`` (eq. 2.9), shape ``(n,)``.

    On the left-hand side: ``M q'' + H = F_nc`` (thesis sign). ``M' q'`` is the ``jvp`` of
    ``q ↦ M(q) q'`` (``q'`` held fixed) along ``q'``; the other two terms are gradients at
    fixed ``q'``. Differentiating the vector ``M q'`` rather than the matrix ``M`` leaves no
    matrix-vector product in the result: where ``M`` does not depend on ``q`` the terms are
    zeros, where a ``jvp`` of ``M`` gave a zero matrix that a batched ``dot`` then
    multiplied by ``q'`` every step (measured in ``benchmarks/probes/timestepping_profile.py``).

    Args:
      kinematics, body_mass: as in ``mass_matrix``.
      q, dq: coordinates and velocities, ``(n,)`` each.
      gravity: ``(nx,)`` gravitational acceleration per body coordinate (m/s²), or None.
      potential: extra potential energy ``P_extra(q) -> ()`` (J), e.g. springs, or None.
    """

    def momentum(qq):
        return mass_matrix(kinematics, body_mass, qq) @ dq

    _, mass_dot_dq = jax.jvp(momentum, (q,), (dq,))

    def twice_kinetic(qq):
        return dq @ momentum(qq)

    d_kinetic = jax.grad(twice_kinetic)(q)

    def energy(qq):
        return potential_energy(kinematics, body_mass, qq, gravity=gravity,
                                potential=potential)

    d_potential = jax.grad(energy)(q)
    return mass_dot_dq - 0.5 * d_kinetic + d_potential


def smooth_forces(kinematics: Kinematics, body_mass: jax.Array, q: jax.Array, dq: jax.Array,
                  *, gravity: jax.Array | None = None, potential: Potential | None = None,
                  applied: jax.Array | None = None) -> jax.Array:
    """``h = F_nc - H(q, q')``, shape ``(n,)``: the right-hand side of ``M q'' = h``.

    ``applied`` is the generalized non-conservative force ``S F_app`` (eq. 2.1a), ``(n,)``.
    """
    h = -bias_forces(kinematics, body_mass, q, dq, gravity=gravity, potential=potential)
    return h if applied is None else h + applied


def accelerations(kinematics: Kinematics, body_mass: jax.Array, q: jax.Array, dq: jax.Array,
                  **forces) -> jax.Array:
    """Contact-free accelerations ``q'' = M⁻¹ (F_nc - H)``, shape ``(n,)`` (keyword
    arguments as ``smooth_forces``)."""
    m = mass_matrix(kinematics, body_mass, q)
    # M is symmetric positive definite: Cholesky (a pivoted LU compiles ~3x slower in loops)
    return jax.scipy.linalg.cho_solve((jnp.linalg.cholesky(m), True),
                                      smooth_forces(kinematics, body_mass, q, dq, **forces))
