"""Two carts on springs, the first bouncing on a wall (thesis §2.4.1, Fig. 2.5–2.10).

The thesis's example of a mechanical system with impacts integrated by time-stepping, and
the smallest complementarity Lagrangian system (eq. 2.1): a wall at ``x1 = 0``, cart 1
joined to the wall side by spring ``k1`` and to cart 2 by spring ``k2`` (eq. 2.38)::

    m1 x1'' = -k1 x1 + k2 (x2 - x1) + λ,     m2 x2'' = -k2 (x2 - x1),
    0 <= x1 ⊥ λ >= 0,                          x1'⁺ = -e_n x1'⁻  (eq. 2.39)

- positions ``x1``, ``x2`` in m (displacements from the springs' rest positions, so the
  wall sits where spring ``k1`` is relaxed), time in s, forces in N, impulses in N s;
- state ``q = (x1, x2)``, ``v = (x1', x2')``; one contact, gap ``g_N = x1``, frictionless;
- defaults (thesis Fig. 2.6–2.7): m1 = m2 = 1 kg, k1 = 1 N/m, k2 = 10 N/m, e_n = 0.5,
  start at rest at x1 = x2 = 0.3 m, 60 s.

The equations of motion are not typed in here: the mass matrix and the spring forces come
from the kinematics (each cart's position is a body coordinate) and the spring potential
``½ k1 x1² + ½ k2 (x2 - x1)²`` by automatic differentiation (``jaxbasin.mechanics``), as
for any multibody system; ``tests/test_two_carts.py`` checks them against eq. 2.38.
Behaviour: cart 1 is pulled onto the wall and bounces; when cart 2 is on the wall side
(``x2 < 0``) the spring presses cart 1 against the wall and the bounces (shrinking by
``e_n`` each) accumulate in finite time, after which cart 1 rests on the wall until the
contact force ``λ = -k2 x2`` would turn negative (``x2`` crosses 0 upwards).

``u`` (the time-stepper's control) is a generalized force on the carts, ``(2,)`` N, or
None. The exact event-driven solution is ``jaxbasin.systems.two_carts.exact.exact_solution``.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxbasin.core.pytree import pytree_dataclass
from jaxbasin.core.system import check_range
from jaxbasin.mechanics import contacts as ct
from jaxbasin.mechanics import lagrangian

#: Thesis Fig. 2.7: x1 = x2 = 0.3 m, at rest.
THESIS_INITIAL_Q = (0.3, 0.3)
THESIS_INITIAL_V = (0.0, 0.0)
#: Thesis simulation end time Te (s).
THESIS_T_FINAL = 60.0


@pytree_dataclass
class TwoCarts:
    """Two-cart parameters (a pytree; thesis Fig. 2.6 defaults).

    Args:
      m1, m2: cart masses (kg), in (0, 1e6].
      k1, k2: spring stiffnesses (N/m), in [0, 1e6].
      e_n: Newton restitution coefficient of the wall impact, in [0, 1].

    Example::

        carts = TwoCarts()
        carts.mass_matrix(jnp.zeros(2))      # [[1, 0], [0, 1]]
    """

    m1: float = 1.0
    m2: float = 1.0
    k1: float = 1.0
    k2: float = 10.0
    e_n: float = 0.5

    n_dof = 2
    n_contacts = 1
    #: ``W_T = 0``: the time-stepper leaves out the tangential rows (static).
    frictionless = True
    state_names = ("x1", "x2")

    def __post_init__(self):
        check_range("m1", self.m1, 0.0, 1e6, low_open=True)
        check_range("m2", self.m2, 0.0, 1e6, low_open=True)
        check_range("k1", self.k1, 0.0, 1e6)
        check_range("k2", self.k2, 0.0, 1e6)
        check_range("e_n", self.e_n, 0.0, 1.0)

    # -- the multibody model (thesis Algorithm 2.1 inputs) ------------------------------
    @staticmethod
    def kinematics(q):
        """Body coordinates ``x = f_fk(q)``: the carts' positions themselves (m)."""
        return q

    def body_mass(self, dtype=None):
        """``M_bc`` diagonal, ``(2,)`` kg."""
        return jnp.stack([jnp.asarray(self.m1, dtype), jnp.asarray(self.m2, dtype)])

    def potential(self, q):
        """Spring energy ``½ k1 x1² + ½ k2 (x2 - x1)²`` (J)."""
        return 0.5 * self.k1 * q[0] ** 2 + 0.5 * self.k2 * (q[1] - q[0]) ** 2

    # -- what the time-stepper needs (jaxbasin.simulate.timestepping) --------------------
    @property
    def law(self) -> ct.ContactLaw:
        return ct.ContactLaw(restitution_n=self.e_n)

    def mass_matrix(self, q):
        """``M(q)`` (2, 2) = diag(m1, m2), by AD of the kinematics."""
        return lagrangian.mass_matrix(self.kinematics, self.body_mass(q.dtype), q)

    def forces(self, q, v, u=None):
        """``h = u - H(q, q')`` (2,): the spring forces of eq. 2.38 (plus ``u``), by AD."""
        return lagrangian.smooth_forces(self.kinematics, self.body_mass(q.dtype), q, v,
                                        potential=self.potential, applied=u)

    @staticmethod
    def gaps(q):
        """``g_N = (x1,)``: the wall at x1 = 0."""
        return q[:1]

    def normal_directions(self, q):
        """``W_N = (∂g_N/∂q)ᵀ`` (2, 1) = [[1], [0]]."""
        return ct.contact_directions(self.gaps, q)

    def tangent_directions(self, q):
        """Frictionless wall: ``W_T = 0`` (2, 1)."""
        return jnp.zeros((2, 1), q.dtype)

    def energy(self, q, v):
        """Kinetic plus spring energy (J)."""
        return (lagrangian.kinetic_energy(self.kinematics, self.body_mass(q.dtype), q, v)
                + self.potential(q))

    # -- the thesis's run ----------------------------------------------------------------
    @staticmethod
    def initial_q(dtype=jnp.float32):
        """Fig. 2.7: (0.3, 0.3) m."""
        return jnp.asarray(THESIS_INITIAL_Q, dtype)

    @staticmethod
    def initial_v(dtype=jnp.float32):
        """Fig. 2.7: at rest."""
        return jnp.asarray(THESIS_INITIAL_V, dtype)
