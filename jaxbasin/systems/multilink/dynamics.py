"""The four-link and seven-link planar walkers in the complementarity framework (thesis
§2.2, §2.3.2–2.3.3, Fig. 2.3 and 2.4).

Time-stepped systems (``jaxbasin.simulate.timestepping``): the equations of motion come from
the forward kinematics and the body masses by automatic differentiation
(``jaxbasin.mechanics.lagrangian``, thesis Algorithm 2.1), the contacts are unilateral with
Newton's impact law and Coulomb friction (``jaxbasin.mechanics.contacts``, §2.2.2–2.2.3) on
flat ground ``y = 0``.

Coordinates (Denavit–Hartenberg, as in the thesis's figures; SI units, angles in rad,
counter-clockwise positive, the walker faces +x):

- the floating base is the torso (body 11): ``x, y`` its centre of mass (``x_c, y_c`` of
  Fig. 2.3), ``theta`` its lean from upright (``θ_c``; > 0 leans back). Its DH frame ``O11``
  sits at the hip with the x-axis along the torso towards the shoulder (absolute angle
  ``π/2 + θ``);
- each further link ``i`` has a planar DH transform ``Rot(q_i) Trans(L_i, 0)`` from its
  parent's frame: a joint angle about z, then the link length along the new x-axis. Hips
  (``q11→21``, ``q11→22``): the thigh frame is the torso frame turned by ``π + hip``, so
  ``hip = 0`` is a thigh hanging straight down from an upright torso and ``hip > 0`` swings
  the leg forward (flexion). Knees (``q21→31``, ``q22→32``): shank = thigh frame turned by
  ``knee``; knee *flexion* is ``knee < 0``. Ankles of the seven-link walker
  (``q31→41``, ``q32→42``): the foot frame is the shank frame turned by ``π/2 + ankle``,
  x-axis from the heel to the toe, so ``ankle = 0`` is a foot at right angles to the shank;
- ``q = (x, y, theta, hip1, hip2, knee1, knee2[, ankle1, ankle2])``: n = 7 (four-link) or
  9 (seven-link); ``v = q'``.

Contacts (gaps = heights of points above the ground, tangential gaps = their x):

- four-link (6): ``foot1, foot2`` (the point feet at the shank ends; support), ``knee1,
  knee2, hip, shoulder`` (falls; "shoulder" is the torso's top, the glenohumeral joint);
- seven-link (8): ``heel1, toe1, heel2, toe2`` (support), ``knee1, knee2, hip, shoulder``.

A *fall* is any fall contact closing (``fall_closed`` on the closed-contact bitmask, or
``fallen(q)`` on the gaps).

Fall contacts as sensors: with ``fall_contacts=False`` the time-stepper solves the support
contacts alone and the fall points are only watched (``fallen``). A task that ends an
episode when a fall contact closes never needs their impulses, and the contact problem
shrinks from 12 to 4 rows (four-link): the projected Gauss–Seidel solver's code grows with
the square of the rows, and so do its cost and its compile time (7–17 s for 12 rows on the
2-core machine, most of a step's compilation).

Masses, lengths and inertias: Winter's segment table scaled to ``body_mass``, ``height``
(``jaxbasin.systems.multilink.anthropometry``; the thesis gives none).

Holding torques (ours): a stance needs torques, so the joints carry a PD controller towards
a reference stance, ``τ_j = k_p (q_ref,j - q_j) - k_d q'_j`` (``hold_stiffness``,
``hold_damping``; zero gains make the walker passive). The reference (``stance_q``): both
feet down, hips at ``±stance_angle``, knees straight (seven-link: feet flat); held by the
PD the body is a rigid frame on two (four) ground contacts with its centre of mass between
them — a statically stable stance. The PD torque is evaluated, like the rest of ``h``, at
the step's midpoint with the begin velocity (explicit), so ``k_d Δt / I_joint`` must stay
below about 2 for the smallest joint-space inertia, which a lifted shank makes small:
measured on a push at Δt = 5 ms, ``k_d`` = 40 N m s/rad diverges (velocities to 1e9 in 2 s),
10 (the default) stays bounded.

Actions (``torque_patterns``): the time-stepper's control ``u`` is a generalized force
``(n,)`` added to the holding torques, so an action is a joint-torque pattern held over a
decision. Default set, coupled patterns (ours; ``hip_torques`` N m): the same torque on both
hips ("hip strategy", torso against legs), five levels ``(-2T, -T, 0, T, 2T)`` with
T = 60 N m: A = 5 (four-link). The seven-link walker adds the same levels on both ankles:
A = 5 × 3 = 15 (ankles ``(-T_a, 0, T_a)``, T_a = 30 N m). A table over C cells holds C × A
values (push recovery: 16 × 16 cells × 5 = 1280).

Energy: without contacts and torques the scheme is Moreau's midpoint rule, which for a
configuration-dependent ``M(q)`` and ``H(q, v_A)`` at the begin velocity is first order:
the energy error per unit time is O(Δt) (for constant ``M`` it would be Störmer–Verlet,
second order); ``tests/test_multilink.py`` measures it against float64.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core import fastmath
from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import check_range
from jaxbasin.mechanics import contacts as ct
from jaxbasin.mechanics import lagrangian
from jaxbasin.mechanics.chains import chain_points, chain_tables, planar_dh

from . import anthropometry as anth

GRAVITY = 9.81
#: Bit masks of the support and fall contacts (``TimeStepState.closed``).
FOUR_LINK_CONTACTS = ("foot1", "foot2", "knee1", "knee2", "hip", "shoulder")
SEVEN_LINK_CONTACTS = ("heel1", "toe1", "heel2", "toe2", "knee1", "knee2", "hip", "shoulder")








def torso_and_leg_frames(q, segments: dict) -> dict:
    """The DH chain both walkers share (Fig. 2.3): ``torso`` (at the hip, its angle),
    ``shoulder`` (2,), and per leg i = 1, 2 ``thigh{i}`` (at the knee) and ``shank{i}`` (at
    its distal end: the foot of the four-link walker, the ankle of the seven-link one), each
    ``(origin (2,), angle ())``, from ``q[:2]`` (torso centre of mass), ``q[2]`` (torso
    lean), ``q[3:5]`` (hips) and ``q[5:7]`` (knees)."""
    torso, thigh, shank = segments["torso"], segments["thigh"], segments["shank"]
    base_angle = 0.5 * jnp.pi + q[2]
    sb, cb = fastmath.sincos(base_angle)
    axis = jnp.stack([cb, sb])
    hip = q[:2] - torso.com * axis
    out = {"torso": (hip, base_angle), "shoulder": hip + torso.length * axis}
    for i in (1, 2):
        knee, a_t = planar_dh(hip, base_angle, jnp.pi + q[2 + i], thigh.length)
        end, a_s = planar_dh(knee, a_t, q[4 + i], shank.length)
        out[f"thigh{i}"] = (knee, a_t)
        out[f"shank{i}"] = (end, a_s)
    return out


class _Walker:
    """Shared mechanics of the walkers (subclasses set the geometry; see module docstring)."""

    contact_names: tuple[str, ...] = ()
    n_support: int = 2

    # -- parameters -------------------------------------------------------------------
    def _check(self):
        check_range("body_mass", self.body_mass, 1.0, 500.0)
        check_range("height", self.height, 0.3, 3.0)
        check_range("friction", self.friction, 0.0, 10.0)
        check_range("restitution", self.restitution, 0.0, 1.0)
        check_range("hold_stiffness", self.hold_stiffness, 0.0, 1e5)
        check_range("hold_damping", self.hold_damping, 0.0, 1e4)
        check_range("stance_angle", self.stance_angle, 0.0, 0.6)
        check_range("hip_torque", self.hip_torque, 0.0, 1e4)

    @property
    def solver_contact_names(self) -> tuple[str, ...]:
        """The contacts the time-stepper solves: all, or the support contacts alone when
        ``fall_contacts`` is False (module docstring, "Fall contacts as sensors")."""
        return self.contact_names if self.fall_contacts else self.contact_names[:self.n_support]

    @property
    def n_contacts(self) -> int:
        return len(self.solver_contact_names)

    @property
    def frictionless(self) -> bool:
        return False

    @property
    def law(self) -> ct.ContactLaw:
        return ct.ContactLaw(restitution_n=self.restitution, friction=self.friction)

    @property
    def support_mask(self) -> int:
        """Bits of the support contacts in the closed-contact bitmask."""
        return (1 << self.n_support) - 1

    @property
    def fall_mask(self) -> int:
        """Bits of the fall contacts (knees, hip, shoulder) in the closed-contact bitmask
        (0 when ``fall_contacts`` is False: then test ``fallen``)."""
        return ((1 << self.n_contacts) - 1) & ~self.support_mask

    # -- kinematics ---------------------------------------------------------------------
    def _tables(self):
        """``chain_tables`` of this walker: the body centres of mass, then the contacts."""
        bodies, coms, contacts = self._chain()
        return chain_tables(bodies, coms + contacts, self.n_dof)

    def kinematics(self, q):
        """Body coordinates ``x = f_fk(q)`` (3 nb,): (x, y, angle) of each body's centre of
        mass and frame angle, bodies in ``body_names`` order (thesis eq. 2.5)."""
        pts, phi = chain_points(self._tables(), q)
        nb = phi.shape[0]
        return jnp.concatenate([pts[:nb], phi[:, None]], axis=1).reshape(-1)

    def contact_points(self, q):
        """``(len(contact_names), 2)``: every contact point, in ``contact_names`` order (m)."""
        pts, phi = chain_points(self._tables(), q)
        return pts[phi.shape[0]:]

    def fall_gaps(self, q):
        """Heights (m) of the fall points (knees, hip, shoulder), ``(nc - n_support,)``."""
        return self.contact_points(q)[self.n_support:, 1]

    def fallen(self, q):
        """``()`` bool: a fall point is on or below the ground (``g_N <= 0``, eq. 2.18)."""
        return jnp.any(self.fall_gaps(q) <= 0.0)

    @property
    def body_names(self) -> tuple[str, ...]:
        return tuple(b[0] for b in self._chain()[0])

    # -- the multibody model (thesis Algorithm 2.1 inputs) ------------------------------
    def body_mass_diagonal(self, dtype=None):
        """``M_bc`` diagonal (3 per body: m, m, I), kg and kg m²."""
        return jnp.asarray(self._body_mass_list(), dtype)

    def gravity_vector(self, dtype=None):
        """9.81 m/s² at each body's y coordinate."""
        return jnp.asarray([0.0, GRAVITY, 0.0] * (len(self._body_mass_list()) // 3), dtype)

    def mass_matrix(self, q):
        """``M(q)`` (n, n) by AD of ``kinematics`` (eq. 2.6)."""
        return lagrangian.mass_matrix(self.kinematics, self.body_mass_diagonal(q.dtype), q)

    def _joint_gains(self, dtype):
        """``(k_p (n,), k_d (n,))``: zero on the base, ``hold_*`` on hips and knees."""
        n = self.n_dof
        kp = jnp.zeros((n,), dtype).at[3:7].set(self.hold_stiffness)
        kd = jnp.zeros((n,), dtype).at[3:7].set(self.hold_damping)
        return kp, kd

    def holding_torques(self, q, v):
        """PD torques towards ``stance_q`` on the joints, as a generalized force (n,)."""
        kp, kd = self._joint_gains(q.dtype)
        return kp * (self.stance_q(q.dtype) - q) - kd * v

    def forces(self, q, v, u=None):
        """``h = S τ_hold + u - H(q, q')`` (n,); ``u`` (n,) generalized force or None.

        With constant body masses ``M_bc`` (planar bodies: m, m, I), Lagrange's equations
        in body coordinates give ``H = Jᵀ M_bc (J' q' + g)``, where ``J' q'`` is the second
        derivative of ``f_fk`` along ``q'`` (a jvp of a jvp) and ``Jᵀ M_bc g = ∂P/∂q``.
        This equals ``jaxbasin.mechanics.lagrangian.bias_forces`` (eq. 2.9; the tests
        check it in float64) and compiles in a fraction of its time: eq. 2.9's gradient of
        a Jacobian (reverse over forward AD) took 10 s of XLA compilation per step
        function for the four-link walker, this 1 s."""
        mb = self.body_mass_diagonal(q.dtype)
        jac = jax.jacfwd(self.kinematics)(q)  # (nx, n)

        def body_velocity(qq):
            return jax.jvp(self.kinematics, (qq,), (v,))[1]

        _, curvature = jax.jvp(body_velocity, (q,), (v,))  # J' q'
        body_force = mb * (curvature + self.gravity_vector(q.dtype))
        applied = self.holding_torques(q, v)
        if u is not None:
            applied = applied + u
        return applied - jnp.sum(jac * body_force[:, None], axis=0)

    def gaps(self, q):
        """``g_N`` (nc,): heights of the solved contacts' points above the ground (m)."""
        return self.contact_points(q)[:self.n_contacts, 1]

    def tangent_gap(self, q):
        """``g_T`` (nc,): the solved contacts' x (m)."""
        return self.contact_points(q)[:self.n_contacts, 0]

    def normal_directions(self, q):
        return ct.contact_directions(self.gaps, q)

    def tangent_directions(self, q):
        return ct.contact_directions(self.tangent_gap, q)

    def energy(self, q, v):
        """Kinetic plus gravitational energy (J) (the holding PD's spring is not counted)."""
        mb = self.body_mass_diagonal(q.dtype)
        return (lagrangian.kinetic_energy(self.kinematics, mb, q, v)
                + lagrangian.gravity_potential(self.kinematics, mb, self.gravity_vector(q.dtype),
                                               q))

    def centre_of_mass(self, q):
        """Whole-body centre of mass ``(x, y)`` (m)."""
        x = self.kinematics(q).reshape(-1, 3)
        m = jnp.asarray(self._body_mass_list()[0::3], q.dtype)
        return (m[:, None] * x[:, :2]).sum(0) / m.sum()

    def centre_of_mass_velocity(self, q, v):
        """``d/dt`` of ``centre_of_mass`` (m/s), by a jvp."""
        return jax.jvp(self.centre_of_mass, (q,), (v,))[1]

    def total_mass(self) -> float:
        return float(sum(self._body_mass_list()[0::3]))

    def fall_closed(self, closed):
        """True where the closed-contact bitmask has a fall contact."""
        return (jnp.asarray(closed, jnp.int32) & self.fall_mask) != 0

    @property
    def actions(self) -> np.ndarray:
        """The default torque patterns (A, n) (``torque_patterns``)."""
        return self.torque_patterns()


@dataclasses.dataclass(frozen=True)
class _WalkerParameters:
    """The parameters both walkers share (documented in ``FourLinkWalker``)."""

    body_mass: float = static_field(anth.DEFAULT_MASS)
    height: float = static_field(anth.DEFAULT_HEIGHT)
    friction: float = 0.8
    restitution: float = 0.0
    hold_stiffness: float = 800.0
    hold_damping: float = 10.0
    stance_angle: float = 0.15
    hip_torque: float = 60.0
    fall_contacts: bool = static_field(True)
    segment_source: str = static_field(anth.SOURCE)


@pytree_dataclass
class FourLinkWalker(_Walker, _WalkerParameters):
    """The four-link walker (thesis Fig. 2.3): torso, two thighs, two shanks with point feet.

    Args:
      body_mass, height: the body Winter's table is scaled to (kg in [1, 500], m in
        [0.3, 3]); static (they set the segment constants).
      friction: Coulomb μ of every contact, in [0, 10]. Default 0.8 (ours).
      restitution: Newton ``e_N``, in [0, 1]. Default 0 (plastic contacts, ours).
      hold_stiffness, hold_damping: the joints' holding PD (N m/rad, N m s/rad). Defaults
        800 and 10 (ours; 40 diverges at Δt = 5 ms once a foot lifts, see the module
        docstring).
      stance_angle: the reference stance's hip angles ``±stance_angle`` (rad, in [0, 0.6]).
        Default 0.15 (feet 2 × 0.954 m × sin 0.15 = 0.285 m apart for the default body).
      hip_torque: T of the torque patterns (N m). Default 60.
      fall_contacts: solve the fall contacts too (static). Default True; False leaves them
        to ``fallen`` (module docstring, "Fall contacts as sensors").
      segment_source: the anthropometric table (static; for ``jaxbasin systems``).
    """

    n_dof = 7
    contact_names = FOUR_LINK_CONTACTS
    state_names = ("x", "y", "theta", "hip1", "hip2", "knee1", "knee2")

    def __post_init__(self):
        self._check()

    def segments(self) -> dict:
        """``anthropometry.four_link_segments`` of this body."""
        return anth.four_link_segments(self.body_mass, self.height)

    def _body_mass_list(self):
        s = self.segments()
        out = []
        for seg in (s["torso"], s["thigh"], s["thigh"], s["shank"], s["shank"]):
            out += [seg.mass, seg.mass, seg.inertia]
        return out

    def _chain(self):
        s = self.segments()
        t, th, sh = s["torso"], s["thigh"], s["shank"]
        bodies = [("torso", None, 2, 0.5 * np.pi, (-t.com, 0.0)),
                  ("thigh1", "torso", 3, np.pi, (0.0, 0.0)),
                  ("thigh2", "torso", 4, np.pi, (0.0, 0.0)),
                  ("shank1", "thigh1", 5, 0.0, (th.length, 0.0)),
                  ("shank2", "thigh2", 6, 0.0, (th.length, 0.0))]
        coms = [("torso", "torso", (t.com, 0.0)), ("thigh1", "thigh1", (th.com, 0.0)),
                ("thigh2", "thigh2", (th.com, 0.0)), ("shank1", "shank1", (sh.com, 0.0)),
                ("shank2", "shank2", (sh.com, 0.0))]
        contacts = [("foot1", "shank1", (sh.length, 0.0)), ("foot2", "shank2", (sh.length, 0.0)),
                    ("knee1", "shank1", (0.0, 0.0)), ("knee2", "shank2", (0.0, 0.0)),
                    ("hip", "torso", (0.0, 0.0)), ("shoulder", "torso", (t.length, 0.0))]
        return bodies, coms, contacts

    def frames(self, q):
        """DH frames: dict of name -> ``(origin (2,), angle ())`` for ``torso`` (at the hip),
        ``thigh1/2`` (at the knees) and ``shank1/2`` (at the feet), plus ``shoulder`` (2,)."""
        return torso_and_leg_frames(q, self.segments())

    def stance_q(self, dtype=jnp.float32) -> jax.Array:
        """The reference stance (7,): upright torso, hips ``±stance_angle``, straight knees,
        feet on the ground (the torso's centre of mass at x = 0)."""
        s = self.segments()
        a = jnp.asarray(self.stance_angle, dtype)
        leg = s["thigh"].length + s["shank"].length
        y = leg * jnp.cos(a) + s["torso"].com
        zero = jnp.zeros((), dtype)
        return jnp.stack([zero, y, zero, a, -a, zero, zero])

    def torque_patterns(self) -> np.ndarray:
        """(5, 7): both hips at ``(-2, -1, 0, 1, 2) × hip_torque`` (module docstring)."""
        t = float(self.hip_torque)
        out = np.zeros((5, 7), np.float32)
        for k, level in enumerate((-2, -1, 0, 1, 2)):
            out[k, 3:5] = level * t
        return out


@pytree_dataclass
class SevenLinkWalker(_Walker, _WalkerParameters):
    """The seven-link walker (thesis Fig. 2.4): the four-link walker with feet, each with a
    heel and a toe contact, on ankle joints (module docstring).

    Args: as ``FourLinkWalker``, plus ``ankle_torque`` (N m, default 30), the level of the
    ankle patterns, and the ankles' holding PD ``ankle_stiffness`` (N m/rad, default 40),
    ``ankle_damping`` (N m s/rad, default 0.5), ours (see ``_joint_gains``).
    """

    ankle_torque: float = 30.0
    ankle_stiffness: float = 40.0
    ankle_damping: float = 0.5

    n_dof = 9
    contact_names = SEVEN_LINK_CONTACTS
    n_support = 4
    state_names = ("x", "y", "theta", "hip1", "hip2", "knee1", "knee2", "ankle1", "ankle2")

    def __post_init__(self):
        self._check()
        check_range("ankle_torque", self.ankle_torque, 0.0, 1e4)
        check_range("ankle_stiffness", self.ankle_stiffness, 0.0, 1e5)
        check_range("ankle_damping", self.ankle_damping, 0.0, 1e4)

    def _joint_gains(self, dtype):
        """As the four-link walker's, with ``ankle_stiffness``, ``ankle_damping`` on the
        ankles: the foot's inertia about the ankle (0.0243 kg m² for the default body: 0.0115
        about its centre of mass plus 1.0875 kg × (0.108 m)², the ``M[7, 7]`` of the stance)
        makes the hips' gains unstable there for an explicit PD (``k_d Δt / I`` = 2.1 at
        5 ms, above the limit of about 2 in the module docstring; ``k_p Δt² / I`` = 0.82)."""
        kp, kd = super()._joint_gains(dtype)
        return kp.at[7:9].set(self.ankle_stiffness), kd.at[7:9].set(self.ankle_damping)

    def segments(self) -> dict:
        """``anthropometry.seven_link_segments`` of this body."""
        return anth.seven_link_segments(self.body_mass, self.height)

    def _body_mass_list(self):
        s = self.segments()
        out = []
        for seg in (s["torso"], s["thigh"], s["thigh"], s["shank"], s["shank"], s["foot"],
                    s["foot"]):
            out += [seg.mass, seg.mass, seg.inertia]
        return out

    def _foot_point(self, ankle, angle, px, py):
        s, c = fastmath.sincos(angle)
        return ankle + jnp.stack([c * px - s * py, s * px + c * py])

    def _chain(self):
        s = self.segments()
        t, th, sh = s["torso"], s["thigh"], s["shank"]
        heel_back, toe_front, ankle_h = s["foot_geometry"]
        bodies = [("torso", None, 2, 0.5 * np.pi, (-t.com, 0.0)),
                  ("thigh1", "torso", 3, np.pi, (0.0, 0.0)),
                  ("thigh2", "torso", 4, np.pi, (0.0, 0.0)),
                  ("shank1", "thigh1", 5, 0.0, (th.length, 0.0)),
                  ("shank2", "thigh2", 6, 0.0, (th.length, 0.0)),
                  ("foot1", "shank1", 7, 0.5 * np.pi, (sh.length, 0.0)),
                  ("foot2", "shank2", 8, 0.5 * np.pi, (sh.length, 0.0))]
        foot_com = (0.5 * toe_front, -0.5 * ankle_h)
        coms = [("torso", "torso", (t.com, 0.0)), ("thigh1", "thigh1", (th.com, 0.0)),
                ("thigh2", "thigh2", (th.com, 0.0)), ("shank1", "shank1", (sh.com, 0.0)),
                ("shank2", "shank2", (sh.com, 0.0)), ("foot1", "foot1", foot_com),
                ("foot2", "foot2", foot_com)]
        contacts = [("heel1", "foot1", (-heel_back, -ankle_h)),
                    ("toe1", "foot1", (toe_front, -ankle_h)),
                    ("heel2", "foot2", (-heel_back, -ankle_h)),
                    ("toe2", "foot2", (toe_front, -ankle_h)),
                    ("knee1", "shank1", (0.0, 0.0)), ("knee2", "shank2", (0.0, 0.0)),
                    ("hip", "torso", (0.0, 0.0)), ("shoulder", "torso", (t.length, 0.0))]
        return bodies, coms, contacts

    def frames(self, q):
        """As ``FourLinkWalker.frames`` with ``shank1/2`` at the ankles, ``foot1/2`` (at the
        ankles, angle of the sole), ``heel1/2``, ``toe1/2`` and ``footcom1/2`` (2,)."""
        s = self.segments()
        heel_back, toe_front, ankle_h = s["foot_geometry"]
        out = torso_and_leg_frames(q, s)
        for i in (1, 2):
            ankle, a_s = out[f"shank{i}"]
            a_f = a_s + 0.5 * jnp.pi + q[6 + i]
            out[f"foot{i}"] = (ankle, a_f)
            out[f"heel{i}"] = self._foot_point(ankle, a_f, -heel_back, -ankle_h)
            out[f"toe{i}"] = self._foot_point(ankle, a_f, toe_front, -ankle_h)
            out[f"footcom{i}"] = self._foot_point(ankle, a_f, 0.5 * toe_front, -0.5 * ankle_h)
        return out

    def stance_q(self, dtype=jnp.float32) -> jax.Array:
        """The reference stance (9,): as the four-link walker's, feet flat on the ground
        (``ankle = -hip``)."""
        s = self.segments()
        a = jnp.asarray(self.stance_angle, dtype)
        leg = s["thigh"].length + s["shank"].length
        ankle_h = s["foot_geometry"][2]
        y = leg * jnp.cos(a) + ankle_h + s["torso"].com
        zero = jnp.zeros((), dtype)
        return jnp.stack([zero, y, zero, a, -a, zero, zero, -a, a])

    def torque_patterns(self) -> np.ndarray:
        """(15, 9): both hips at ``(-2..2) × hip_torque`` × both ankles at
        ``(-1, 0, 1) × ankle_torque`` (module docstring)."""
        t, ta = float(self.hip_torque), float(self.ankle_torque)
        rows = []
        for level in (-2, -1, 0, 1, 2):
            for al in (-1, 0, 1):
                r = np.zeros(9, np.float32)
                r[3:5] = level * t
                r[7:9] = al * ta
                rows.append(r)
        return np.stack(rows)
