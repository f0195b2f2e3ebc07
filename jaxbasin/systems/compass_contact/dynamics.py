"""The compass walker with three contacts, time-stepped (thesis §2.3.1, §6.3 Fig. 6.14).

The simplest walker of ``jaxbasin.systems.compass_walker.dynamics`` (Garcia et al. 1998) as a
complementarity Lagrangian system (thesis eq. 2.1) integrated by Moreau's midpoint rule
(``jaxbasin.simulate.timestepping``, §2.4.1): no guards, no reset map, no enabling test in an
ODE integrator; impacts, resting stance and falls are impulses of three unilateral contacts.

Units (the ODE walker's, so that the two can be compared number for number): leg length
``l = 1``, gravity ``g = 1``, hip mass ``M = 1``; time in ``τ = sqrt(l/g)``, velocities in
``sqrt(g l)``, forces in ``M g``, impulses in ``M sqrt(g l)``, torques in ``M g l``.

Model. Slope frame: ``x`` along the slope, positive downhill, ``y`` along its normal, so
gravity is ``(sin γ, -cos γ)``. Coordinates ``q = (x, y, θ_st, θ_sw)`` (n = 4):

- ``(x, y)``: the floating base, placed at the **stance foot** (see "Why the base sits at the
  stance foot" below); the hip is at ``(x - sin θ_st, y + cos θ_st)``;
- ``θ_st``, ``θ_sw``: absolute angles of the stance and the swing leg from the slope normal,
  positive when the foot is downhill of the hip. ``θ_st`` is the ODE walker's ``θ`` and the
  inter-leg angle is ``φ = θ_st - θ_sw`` (positive: swing leg behind);
- masses: ``M = 1`` at the hip and ``β = leg_mass`` at each foot. ``β -> 0`` is the simplest
  walker (Garcia et al.'s ``β = m/M``); M and h come from the kinematics by AD
  (``jaxbasin.mechanics.lagrangian``).

Contacts (thesis Fig. 6.14), index = bit of the time-stepper's ``closed`` bitmask:

====  ===========  ==============================================================
bit   contact      gap ``g_N`` (closed when ``g_N(q_M) <= gap_tolerance``)
====  ===========  ==============================================================
0     stance foot  ``y`` of the stance foot
1     swing foot   ``y`` of the swing foot, **enabled only in front** (below)
2     hip          ``y`` of the hip: its closure is a fall (§6.3)
====  ===========  ==============================================================

All three have Newton restitution 0 (the plastic heel strike of Garcia et al.) and Coulomb
friction ``μ = friction``. The contacts are labelled by role, not by foot: after a heel
strike ``swap_legs`` relabels (the struck foot becomes the stance foot, the base moves to
it) so that bit 0 is always the foot the walker stands on (``walker_step`` with
``swap=True``); a one-step task ends at the strike and never swaps.

Scuffing. The simplest walker's swing foot passes through the slope near mid-stance
(Garcia et al. ignore it; the ODE model's heel strike is the upward crossing of φ - 2θ
with θ < 0, the foot in front coming down onto the slope). Here the swing-foot gap is
reported as open (``SCUFF_GAP``) unless (i) the hip is in front of the stance foot and the
swing foot in front of the hip, ``θ_st < 0 < θ_sw`` (every ODE strike, where
``θ_sw = -θ_st > 0``, satisfies this), and (ii) the contact is *armed*: the foot has been
more than ``ARM_CLEARANCE`` above the slope in front of the stance foot since the last
strike. (ii) is memory, so the walker's state is ``WalkerState`` (the time-stepper's state
plus the latch) and the latch is handed to the contact model as ``swing_armed``. Without
it a foot that passes the stance foot just after mid-stance travels below the slope into
the enabled region and "strikes" there, a zero-length step that the ODE model (no upward
crossing of φ - 2θ) does not take; with it the two models end their steps at the same
strikes (docs/compass_contact.md, measured).

Why the base sits at the stance foot. The midpoint rule keeps a resting contact at rest only
to first order: the velocity it leaves satisfies ``W_N(q_M)ᵀ v_E = 0``, and along a curved
gap (the foot of a rotating leg if the base were the hip: ``y_foot = y_hip - cos θ``) the
foot rises by ``O(Δt² θ'²)`` per step, opens beyond the gap margin after a few steps, falls
back and is stopped by a small plastic impact: the stance bit flickers and every flicker
costs energy (``O(Δt³/gap_tolerance)`` in all). With the base at the stance foot the stance
gap is the coordinate ``y`` itself, linear in ``q``: a standing foot stays exactly in place
and bit 0 never flickers, so every step's bitmask is the contact mode (issue 16 builds on
this).

The contact frames (``contact_frame``). With light legs (``β -> 0``, the simplest-walker
limit) the Delassus block of a foot is stiff along the leg (the hip's mass) and soft across
it (``β``); in the slope frame its normal and tangential rows are then almost parallel and
the solver's Gauss–Seidel sweeps converge at ``1 - O(β/θ²)`` per sweep (β = 1e-3, θ = 0.2:
0.974; measured UNSOLVED after 50 sweeps from rest). The default ``'leg'`` frame gives each
foot's impulse its components along the leg (normal: foot to hip) and across it
(tangential), where the block is nearly diagonal: 20 sweeps solve it to rounding (residual
~1e-16 in float64). For sticking feet the two frames are the same law — the foot is a
hinge while its leg pushes on it, and leaves the ground when the leg would pull — and with
massless legs the ground force is along the leg, so "the leg would pull" is "the ground
would pull": the slope-frame lift-off of Garcia's model. The cone differs for sliding: in the
leg frame it is ``|Λ_T| <= μ Λ_N`` about the leg axis (slope-frame components by
``impulse_vectors``). ``'slope'`` keeps Coulomb's law as written for heavier legs
(β >= 1e-2) and needs over-relaxation and more sweeps. The hip always uses the slope frame.

Example::

    walker = CompassContact()
    q, v = walker.slice_to_state(0.2, -0.2)       # double stance just after a strike
    s0 = initial_state(walker, q, v)
    s1 = moreau_step(walker, contact_walker_settings(), s0, walker.hip_torque(0.0))
    s1.closed                                      # 1: standing on the stance foot
    w0 = walker_state(walker, q, v)                # with the swing-foot latch
    w1, strike = walker_step(walker, contact_walker_settings(), w0, walker.hip_torque(0.0))
"""

from __future__ import annotations

import copy
from typing import Any

import jax
import jax.numpy as jnp

from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import check_range
from jaxbasin.mechanics import contacts as ct
from jaxbasin.mechanics import lagrangian
from jaxbasin.simulate.timestepping import TimeStepState, small_dot

#: Bits of ``TimeStepState.closed`` (and indices of the contacts).
STANCE, SWING, HIP = 0, 1, 2
STANCE_BIT, SWING_BIT, HIP_BIT = 1 << STANCE, 1 << SWING, 1 << HIP
#: Impulse frames of the feet (``CompassContact.contact_frames``).
CONTACT_FRAMES = ("leg", "slope")
#: Height (l) the swing foot must clear in front of the stance foot before its contact is
#: armed. When the legs pass each other right at mid-stance the foot skims the slope by
#: less than this and may dip below it again once θ turns negative; the ODE model lets it
#: pass (no upward crossing of φ - 2θ with θ < 0), and so does the contact model with this
#: clearance. The ODE gait's swing foot clears ~6e-3 l before its strike.
ARM_CLEARANCE = 1e-4
#: Gap (in l) reported for the swing foot where its contact is disabled (scuffing).
SCUFF_GAP = 1.0


def _unit(angle):
    """``(sin a, -cos a)``: from the hip to a foot of a leg at angle ``a``."""
    return jnp.stack([jnp.sin(angle), -jnp.cos(angle)])


@pytree_dataclass
class CompassContact:
    """Three-contact compass walker parameters (a pytree; module docstring for the model).

    Args:
      slope: γ (rad), in [0, 0.3]. Default 0.009 (Garcia et al. 1998, as the ODE walker).
      leg_mass: β, the point mass at each foot over the hip mass, in (0, 1]. Default 1e-5;
        the simplest walker is β -> 0 (the step map differs from it by O(β)).
      friction: Coulomb μ of all three contacts, in [0, 1e3]. Default 2. In the leg frame
        a massless leg pushes along itself, so the feet stick with any μ; in the slope
        frame sticking needs μ >= |tan θ|, and μ = 2 holds for |θ| <= 1.1 rad.
      contact_frame: 'leg' (default) or 'slope', the impulse frame of the feet (static;
        module docstring).
      swing_armed: the swing-foot latch (a leaf: traced inside ``walker_step``; True
        outside it, so a bare ``moreau_step`` sees only the geometric rule).

    Example::

        walker = CompassContact(leg_mass=1e-4)
        walker.points(walker.slice_to_state(0.2, -0.2)[0])   # hip, stance, swing (2,) each
    """

    slope: float = 0.009
    leg_mass: float = 1e-5
    friction: float = 2.0
    contact_frame: str = static_field("leg")
    swing_armed: Any = True

    # Class-level facts the time-stepper and the tools read.
    n_dof = 4
    n_contacts = 3
    frictionless = False
    state_names = ("x", "y", "theta_st", "theta_sw")
    contact_names = ("stance foot", "swing foot", "hip")

    def __post_init__(self):
        check_range("slope", self.slope, 0.0, 0.3)
        check_range("leg_mass", self.leg_mass, 0.0, 1.0, low_open=True)
        check_range("friction", self.friction, 0.0, 1e3)
        if self.contact_frame not in CONTACT_FRAMES:
            raise ValueError(f"contact_frame must be one of {CONTACT_FRAMES}, got "
                             f"{self.contact_frame!r}")

    # -- the multibody model (thesis Algorithm 2.1 inputs) ------------------------------
    @staticmethod
    def points(q):
        """``(hip, stance foot, swing foot)``, each ``(2,)`` (x, y) in the slope frame (l)."""
        stance = q[:2]
        hip = stance - _unit(q[2])
        return hip, stance, hip + _unit(q[3])

    def kinematics(self, q):
        """Body coordinates ``x = f_fk(q)``, ``(6,)``: hip, stance foot, swing foot (x, y)."""
        return jnp.concatenate(self.points(q))

    def body_mass(self, dtype=None):
        """``M_bc`` diagonal ``(6,)``: 1 for the hip's two coordinates, β for each foot's."""
        one = jnp.ones((), dtype)
        beta = jnp.asarray(self.leg_mass, dtype)
        return jnp.stack([one, one, beta, beta, beta, beta])

    def gravity(self, dtype=None):
        """``g`` per body coordinate ``(6,)`` for ``P = f_fk(q)ᵀ M_bc g``: gravity is
        ``(sin γ, -cos γ)`` in the slope frame, so ``g = (-sin γ, cos γ)`` per point."""
        s, c = jnp.sin(jnp.asarray(self.slope, dtype)), jnp.cos(jnp.asarray(self.slope, dtype))
        return jnp.stack([-s, c] * 3)

    # -- what the time-stepper needs (jaxbasin.simulate.timestepping) --------------------
    @property
    def law(self) -> ct.ContactLaw:
        return ct.ContactLaw(restitution_n=0.0, restitution_t=0.0, friction=self.friction)

    def _momentum(self, q, v):
        """``M(q) q' = Jᵀ M_bc J q'`` (4,), ``J`` by AD, the products written out (below)."""
        jac = lagrangian.kinematics_jacobian(self.kinematics, q)  # (6, 4)
        body_velocity = small_dot(jac, v)                          # (6,)
        return small_dot(jac.T, self.body_mass(q.dtype) * body_velocity)

    def mass_matrix(self, q):
        """``M(q) = Jᵀ M_bc J`` (4, 4), ``J`` by AD of the kinematics (eq. 2.6).

        The same as ``lagrangian.mass_matrix`` up to rounding (the sum over the six body
        coordinates is written out as multiply-adds): under ``vmap`` ``jac.T @ M_bc @ jac``
        is a batched ``dot`` of 4×6 by 6×4 matrices, which XLA:CPU runs as a library call
        matrix by matrix; with it and the dots of ``forces`` the vmapped walker step took
        65 ms at a batch of 4096, 5× the rest of the step (benchmarks/RESULTS.md,
        "Walker throughput")."""
        jac = lagrangian.kinematics_jacobian(self.kinematics, q)  # (6, 4)
        mj = self.body_mass(q.dtype)[:, None] * jac
        terms = [jac[k][:, None] * mj[k][None, :] for k in range(jac.shape[0])]
        return sum(terms[1:], terms[0])

    def forces(self, q, v, u=None):
        """``h = u - H(q, q')`` (4,): gravity, Coriolis and centrifugal terms by AD
        (eq. 2.9), plus the generalized control ``u`` (``hip_torque``).

        ``lagrangian.bias_forces``' formula, ``H = (M q')' q' - ½ ∂(q'ᵀ M q')/∂q + ∂P/∂q``
        with the ``jvp`` and the gradients taken the same way, on ``_momentum``, whose
        products are multiply-adds instead of batched dots (``mass_matrix``)."""
        mass = self.body_mass(q.dtype)
        weights = mass * self.gravity(q.dtype)

        def momentum(qq):
            return self._momentum(qq, v)

        _, mass_dot_dq = jax.jvp(momentum, (q,), (v,))
        d_kinetic = jax.grad(lambda qq: jnp.sum(v * momentum(qq)))(q)
        d_potential = jax.grad(lambda qq: jnp.sum(self.kinematics(qq) * weights))(q)
        h = -(mass_dot_dq - 0.5 * d_kinetic + d_potential)
        return h if u is None else h + u

    def contact_heights(self, q):
        """Heights above the slope (l) of stance foot, swing foot and hip, ``(3,)``,
        whatever the enabling rule: the normal gaps as functions of ``q``."""
        hip, stance, swing = self.points(q)
        return jnp.stack([stance[1], swing[1], hip[1]])

    def contact_abscissae(self, q):
        """Slope coordinates ``x`` (l) of stance foot, swing foot and hip, ``(3,)``: the
        tangential gaps ``g_T``, whose Jacobian is ``W_T``."""
        hip, stance, swing = self.points(q)
        return jnp.stack([stance[0], swing[0], hip[0]])

    def swing_enabled(self, q):
        """The swing foot's contact exists only when it is armed (``swing_armed``: the foot
        has been clear of the slope in front of the stance foot since the last strike) and
        with the hip in front of the stance foot and the swing foot in front of the hip:
        ``θ_st < 0 < θ_sw`` (module docstring, "Scuffing"). () bool."""
        return jnp.asarray(self.swing_armed, bool) & (q[2] < 0) & (q[3] > 0)

    def with_armed(self, armed) -> CompassContact:
        """A copy with ``swing_armed = armed`` (traced values allowed: no validation)."""
        new = copy.copy(self)
        object.__setattr__(new, "swing_armed", armed)
        return new

    def swing_clear_in_front(self, q):
        """Whether the swing foot is in front of the stance foot (``θ_sw > θ_st``) and
        higher than ``ARM_CLEARANCE`` above the slope: the event that arms its contact.
        () bool."""
        return (q[3] > q[2]) & (self.contact_heights(q)[SWING] > ARM_CLEARANCE)

    def gaps(self, q):
        """``g_N(q)`` (3,): the heights, the swing foot's replaced by ``SCUFF_GAP`` where its
        contact is disabled."""
        heights = self.contact_heights(q)
        swing = jnp.where(self.swing_enabled(q), heights[SWING], SCUFF_GAP)
        return heights.at[SWING].set(swing)

    def contact_frames(self, q):
        """Unit normals and tangents ``(3, 2)`` each (slope frame) the impulses act along.

        ``contact_frame='slope'``: the slope's normal ``(0, 1)`` and tangent ``(1, 0)`` at
        every contact (Coulomb's law as written). ``'leg'`` (default): at each foot the
        normal points from the foot up its leg to the hip and the tangent across the leg;
        the hip keeps the slope frame (module docstring, "The contact frames")."""
        dtype = q.dtype
        up = jnp.asarray([0.0, 1.0], dtype)
        along = jnp.asarray([1.0, 0.0], dtype)
        if self.contact_frame == "slope":
            return jnp.stack([up] * 3), jnp.stack([along] * 3)
        normals, tangents = [], []
        for angle in (q[2], q[3]):
            s, c = jnp.sin(angle), jnp.cos(angle)
            normals.append(jnp.stack([-s, c]))   # foot -> hip
            tangents.append(jnp.stack([c, s]))   # across the leg, downhill for a vertical leg
        return jnp.stack(normals + [up]), jnp.stack(tangents + [along])

    def _point_jacobians(self, q):
        """``∂(stance, swing, hip)/∂q``, ``(3, 2, 4)`` (contact order)."""
        hip, stance, swing = jax.jacfwd(self.points)(q)
        return jnp.stack([stance, swing, hip])

    def normal_directions(self, q):
        """``W_N`` (4, 3): column i is ``J_iᵀ n_i``, the generalized direction of a unit
        impulse along contact i's normal (``contact_frames``). For the slope frame this is
        ``(∂ heights/∂q)ᵀ`` (eq. 2.15). A disabled contact is open, so its column is never
        used."""
        normals, _ = self.contact_frames(q)
        return jnp.einsum("ckn,ck->nc", self._point_jacobians(q), normals)

    def tangent_directions(self, q):
        """``W_T`` (4, 3): column i is ``J_iᵀ t_i`` (``contact_frames``)."""
        _, tangents = self.contact_frames(q)
        return jnp.einsum("ckn,ck->nc", self._point_jacobians(q), tangents)

    def impulse_vectors(self, q, impulse_n, impulse_t):
        """The contact impulses as vectors in the slope frame, ``(3, 2)`` (x: along the
        slope, y: its normal), from the step's ``Λ_N``, ``Λ_T`` (3,) each."""
        normals, tangents = self.contact_frames(q)
        return impulse_n[:, None] * normals + impulse_t[:, None] * tangents

    # -- control, energy, coordinates ----------------------------------------------------
    def hip_torque(self, torque, dtype=jnp.float32):
        """Generalized force ``(4,)`` of a hip torque ``T`` in the ODE walker's units
        (``β M g l``, so that ``φ'' = ... + T`` in the limit): the torque drives the
        inter-leg angle ``φ = θ_st - θ_sw``, i.e. ``+T β`` on θ_st and ``-T β`` on θ_sw."""
        t = jnp.asarray(torque, dtype) * jnp.asarray(self.leg_mass, dtype)
        zero = jnp.zeros_like(t)
        return jnp.stack([zero, zero, t, -t], axis=-1)

    def energy(self, q, v):
        """Kinetic plus gravitational energy (M g l)."""
        mass = self.body_mass(q.dtype)
        return (lagrangian.kinetic_energy(self.kinematics, mass, q, v)
                + lagrangian.potential_energy(self.kinematics, mass, q,
                                              gravity=self.gravity(q.dtype)))

    @staticmethod
    def slice_to_state(theta, dtheta):
        """``(q, v)`` (4,) each on the double-stance slice (Fig. 5.4), stance foot at the
        origin: the ODE walker's ``(θ, φ = 2θ, θ', φ' = (1 - cos 2θ) θ')`` just after a
        heel strike, i.e. ``θ_sw = -θ``, ``θ_sw' = cos(2θ) θ'``, base at rest."""
        theta = jnp.asarray(theta)
        dtheta = jnp.asarray(dtheta, theta.dtype)
        zero = jnp.zeros_like(theta)
        q = jnp.stack([zero, zero, theta, -theta], axis=-1)
        v = jnp.stack([zero, zero, dtheta, jnp.cos(2.0 * theta) * dtheta], axis=-1)
        return q, v

    @staticmethod
    def reduced(q, v):
        """The ODE walker's state ``(θ, φ, θ', φ')`` of ``(q, v)`` (4,) each."""
        return jnp.stack([q[2], q[2] - q[3], v[2], v[2] - v[3]])

    def swap_legs(self, state: TimeStepState) -> TimeStepState:
        """Relabel after a heel strike: the swing foot becomes the stance foot (the base
        moves to it) and vice versa; the impulses and the bitmask follow their contacts."""
        q, v = state.q, state.v
        _, _, swing = self.points(q)
        jac = jax.jacfwd(lambda qq: self.points(qq)[2])(q)  # (2, 4): swing-foot velocity
        q_new = jnp.concatenate([swing, jnp.stack([q[3], q[2]])])
        v_new = jnp.concatenate([jac @ v, jnp.stack([v[3], v[2]])])
        order = jnp.asarray([SWING, STANCE, HIP])
        closed = ((state.closed >> SWING) & 1) | (((state.closed >> STANCE) & 1) << SWING) \
            | (state.closed & HIP_BIT)
        return TimeStepState(q_new, v_new, state.t, state.status, state.impulse_n[order],
                             state.impulse_t[order], closed.astype(jnp.int32), state.residual)


