"""The simplest walking model: a compass walker with all mass at the hip (thesis §2.3.1).

This file is the template for adding a system: copy it, change the equations, keep the shape.
A system is *data plus pure functions*: a frozen parameter dataclass that is a JAX pytree
(numeric fields are leaves, so a parameter set can be traced, vmapped and swept; structural
fields are ``static_field`` so they shape the compiled code) and the methods the generic
integrator in ``jaxbasin.simulate.hybrid`` asks for. It knows nothing about learning. Take
sines and cosines from ``jaxbasin.core.fastmath``: XLA's CPU ``jnp.sin`` is not vectorized and
was the largest cost of a learning step.

Model (Garcia et al. 1998, "The simplest walking model"; Wisse et al. 2005; thesis eqs.
2.31–2.34 with their typesetting corrected as in docs/systems.md, "Compass walker"):

    θ'' = sin(θ - γ)
    φ'' = sin(θ - γ) + sin(φ) (θ'^2 - cos(θ - γ)) + T

- time is normalized, τ = sqrt(l/g) (one unit of time = 0.3193 s for l = 1 m);
- θ: stance-leg angle from the slope normal (positive = leaning back, uphill), rad;
- φ: inter-leg angle, rad (positive = swing leg behind the stance leg);
- γ: slope, rad; T: hip torque in units of m g l (acts on the swing leg only: the hip mass
  dominates, so the stance motion θ(t) does not depend on the controller — which is why no
  swing-leg controller can prevent falling backward, §3.2.1).

State layout ``x = (θ, φ, θ', φ')``; one continuous mode (single support).

Events and terminal sets:

- heel strike (the goal: a completed step): ``φ - 2θ`` crosses zero *upwards* with θ < 0 at
  the crossing (then φ = 2θ < 0 too: the swing foot, in front, moving down onto the slope).
  The same crossing with θ > 0 is the swing foot scuffing through the slope near mid-stance:
  not an event (Garcia et al. ignore scuffing too), integration goes on through it. A
  downward crossing of ``φ - 2θ`` is the foot re-emerging after scuffing and is no event
  either. As a guard of the integrator (events are downward crossings) this is
  ``g = 2θ - φ``; the enabling condition is ``guard_enabled``. At the strike the legs swap:
  θ+ = -θ-, φ+ = -2θ-, θ'+ = cos(2θ-) θ'-, φ'+ = cos(2θ-) (1 - cos(2θ-)) θ'-;
- fall: |θ| > π/2; over-reach: |φ| > π (eqs. 2.36–2.37);
- lift-off: the stance foot's normal force, proportional to cos(θ - γ) - θ'^2, turns
  negative. The model has no flight phase, so running is a failure. The thesis's eqs.
  2.35–2.37 omit this test although §3.2.1 names running as a basin boundary: it is
  switchable (``lift_off``), default on. A heel strike whose pre-impact normal force is
  negative is a failure too: the force only falls after the apex (θ'' = sin(θ - γ) speeds
  the stance leg up), so the foot lifted off earlier in that step (the integrator tests the
  terminal sets at the located event before applying the reset).

Double-stance slice (Fig. 5.4): just after heel strike both feet touch, so φ = 2θ and
φ' = (1 - cos 2θ) θ'; basins are drawn over (θ, θ') on this slice.

Decision interval: the thesis applies a control input every 0.1 s and says a step takes about
1 s, but states no leg length or slope. Our defaults (documented as ours): l = 1 m,
g = 9.81 m/s², so 0.1 s = 0.1 sqrt(g/l) = 0.3132 τ; slope γ = 0.009 (Garcia's standard slope);
four RK4 steps per decision.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from jaxbasin.core import fastmath
from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import (
    FAIL,
    GOAL,
    RUNNING,
    check_positive_int,
    check_range,
    control_levels,
)

#: 0.1 s in normalized time τ = sqrt(l/g) for l = 1 m, g = 9.81 m/s² (our default).
THESIS_INTERVAL = 0.1 * math.sqrt(9.81)

#: The thesis's actuated run: 19 torque levels on [-15, 15] (§5.2.1).
THESIS_TORQUES = control_levels(-15.0, 15.0, 19)


@pytree_dataclass
class CompassWalker:
    """Compass walker parameters (a pytree). Angles in rad, time in τ, torque in m g l.

    Args:
      slope: γ, the slope angle (rad), in [0, 0.3]. Default 0.009 (Garcia et al. 1998).
      torques: the hip-torque levels a controller may choose (static). Default: the thesis's
        19 levels on [-15, 15]; ``(0.0,)`` is the passive walker.
      interval: decision interval (τ), time one action is held. Default 0.3132 (0.1 s).
      substeps: RK4 steps per decision interval (static). Default 4 (h = 0.078 τ).
      lift_off: whether stance-foot lift-off (running) is a failure (static). Default True.
      heel_strike_ends: whether heel strike ends the trajectory with status GOAL (static).
        True for learning one-step tasks; False to walk on, step after step.

    Example::

        walker = CompassWalker(torques=(0.0,))            # passive
        x0 = walker.slice_to_state(0.2003, -0.1998)
    """

    slope: float = 0.009
    interval: float = THESIS_INTERVAL
    torques: tuple[float, ...] = static_field(THESIS_TORQUES)
    substeps: int = static_field(4)
    lift_off: bool = static_field(True)
    heel_strike_ends: bool = static_field(True)

    # Class-level facts the engine reads.
    n_state = 4
    state_names = ("theta", "phi", "dtheta", "dphi")

    def __post_init__(self):
        check_range("slope", self.slope, 0.0, 0.3)
        check_range("interval", self.interval, 0.0, 10.0, low_open=True)
        check_positive_int("substeps", self.substeps)
        if len(self.torques) < 1:
            raise ValueError("torques must hold at least one level, got ()")
        for t in self.torques:
            check_range("torques", t, -1e3, 1e3)

    # -- what the integrator needs -------------------------------------------------------
    @property
    def terminal_events(self) -> tuple[bool, ...]:
        return (self.heel_strike_ends,)

    @property
    def actions(self) -> jnp.ndarray:
        """Torque levels, shape (A,)."""
        return jnp.asarray(self.torques)

    def vector_field(self, x, u, mode):
        """dx/dτ for x = (θ, φ, θ', φ') under hip torque ``u``."""
        theta, phi, dtheta, dphi = x[0], x[1], x[2], x[3]
        s, c = fastmath.sincos(theta - self.slope)
        ddphi = s + fastmath.sin(phi) * (dtheta * dtheta - c) + u
        return jnp.stack([dtheta, dphi, s, ddphi])

    def guards(self, x, mode):
        """Heel-strike guard g = 2θ - φ; its downward crossing is φ - 2θ crossing upward."""
        return jnp.stack([2.0 * x[0] - x[1]])

    def guard_enabled(self, x, mode):
        """A crossing is a heel strike only with the swing foot in front of the stance foot:
        θ < 0 at the crossing (the integrator tests this at the located crossing; there
        φ = 2θ, so φ < 0 follows and is not tested). Under hip torque θ can change sign
        inside the strike's integrator step, so a test at the step's ends would lose
        strikes."""
        return jnp.stack([x[0] < 0])

    def reset(self, x, mode, event):
        """Heel-strike map (legs swap), thesis eqs. 2.33–2.34 with φ+ = -2θ-."""
        x_plus = heel_strike_reset(x)
        status = GOAL if self.heel_strike_ends else RUNNING
        return x_plus, mode, jnp.asarray(status, jnp.int32)

    def terminal(self, x, mode):
        """FAIL on a fall, an over-reach or (if ``lift_off``) stance-foot lift-off."""
        theta, phi = x[0], x[1]
        fail = (jnp.abs(theta) > 0.5 * jnp.pi) | (jnp.abs(phi) > jnp.pi)
        if self.lift_off:
            fail = fail | (normal_force(self, x) < 0)
        return jnp.where(fail, FAIL, RUNNING).astype(jnp.int32)

    # -- the double-stance slice ------------------------------------------------------
    def slice_to_state(self, theta, dtheta):
        """Full state on the double-stance slice: (θ, 2θ, θ', (1 - cos 2θ) θ'); broadcasts."""
        theta = jnp.asarray(theta)
        dtheta = jnp.asarray(dtheta, theta.dtype)
        return jnp.stack(
            [theta, 2.0 * theta, dtheta, (1.0 - fastmath.cos(2.0 * theta)) * dtheta], axis=-1
        )

    @staticmethod
    def state_to_slice(x):
        """(θ, θ') of a state (..., 4)."""
        x = jnp.asarray(x)
        return x[..., 0], x[..., 2]


def slice_states(walker: CompassWalker, theta, dtheta) -> np.ndarray:
    """Full float32 states (P, 4) of slice points given as broadcastable arrays (θ, θ'),
    flattened in C order."""
    th, dth = np.broadcast_arrays(np.asarray(theta), np.asarray(dtheta))
    return np.asarray(walker.slice_to_state(jnp.asarray(th.ravel(), jnp.float32),
                                            jnp.asarray(dth.ravel(), jnp.float32)))


def heel_strike_reset(x):
    """Post-impact state from the pre-impact state x = (θ, φ, θ', φ') (legs swap)."""
    theta, dtheta = x[0], x[2]
    c2 = fastmath.cos(2.0 * theta)
    return jnp.stack([-theta, -2.0 * theta, c2 * dtheta, c2 * (1.0 - c2) * dtheta])


def normal_force(walker: CompassWalker, x):
    """Stance-foot normal force over m g: cos(θ - γ) - θ'^2 (negative = lift-off)."""
    return fastmath.cos(x[0] - walker.slope) - x[2] * x[2]
