"""The compass walker's reference basins, computed from the system alone, never from a
learned table (the cubic system's exact basins are ``jaxbasin.systems.cubic.reference``):

- compass walker, passive: direct simulation of every slice point until heel strike or fall
  (the one-step basin of Fig. 5.5a);
- compass walker, actuated: the bound on what *any* swing-leg controller can reach (Wisse et
  al. 2005, thesis Fig. 3.2, eqs. 3.1–3.3), derived below with the slope;
- compass walker with a PD swing-leg controller (Fig. 5.8), by direct simulation.

Actuated bound, derived from θ'' = sin(θ - γ) (the stance motion does not depend on the hip
torque, so no controller changes it). Energy E = θ'^2/2 + cos(θ - γ) is conserved during the
stance. On the double-stance slice (φ = 2θ, moving forward θ' <= 0):

1. φ > 0 (eq. 3.3), i.e. θ > 0;
2. the apex θ = γ must be passed (eq. 3.1 with slope): if θ > γ, θ'^2 > 2 (1 - cos(θ - γ));
3. compressive contact until a step can end (eq. 3.2 with slope; only with ``lift_off``): the
   normal force cos(θ - γ) - θ'^2 = 3 cos(θ - γ) - 2E is smallest at the ends of the stance
   arc, so it must be >= 0 at the start, cos(θ0 - γ) >= θ0'^2, and at θ = 0, the earliest
   heel strike (which needs θ < 0), 3 cos γ >= 2E.

This is a bound (a superset of every controller's basin); torque limits and the decision
interval make the learned basin smaller.
"""

from __future__ import annotations

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.pytree import pytree_dataclass
from jaxbasin.core.system import GOAL
from jaxbasin.simulate.hybrid import initial_state, integrate_until_stop

from .dynamics import CompassWalker, slice_states


def walker_actuated_bound(walker: CompassWalker, theta, dtheta) -> np.ndarray:
    """Bound on the actuated basin over slice points (θ, θ') (broadcast arrays)."""
    theta = np.asarray(theta, float)
    dtheta = np.asarray(dtheta, float)
    g = float(walker.slope)
    c = np.cos(theta - g)
    ok = (theta > 0) & (dtheta <= 0)
    ok &= (theta <= g) | (dtheta**2 > 2 * (1 - c))
    if walker.lift_off:
        energy = 0.5 * dtheta**2 + c
        ok &= (c >= dtheta**2) & (3 * math.cos(g) >= 2 * energy)
    return ok


@partial(jax.jit, static_argnums=3)
def _strike_status(system, states, h, steps: int):
    # the system is an argument (its parameters traced), so the PD gains share one program
    return jax.vmap(lambda x: integrate_until_stop(system, initial_state(x), 0.0, h,
                                                   steps).status)(states)


def _simulate_to_strike(system, states, h: float, max_time: float) -> np.ndarray:
    steps = int(math.ceil(max_time / h))
    return np.asarray(_strike_status(system, jnp.asarray(states, jnp.float32), h, steps)) \
        == GOAL


def walker_passive_reference(walker: CompassWalker, theta, dtheta, h: float = 0.02,
                             max_time: float = 20.0) -> np.ndarray:
    """One-step passive basin on the slice: points (θ, θ') (equal-shape arrays) from which
    the passive walker reaches a heel strike before falling, by direct simulation with RK4
    steps of ``h`` τ (finer than learning's 0.078) for up to ``max_time`` τ."""
    passive = CompassWalker(slope=walker.slope, torques=(0.0,), lift_off=walker.lift_off)
    shape = np.broadcast_shapes(np.shape(theta), np.shape(dtheta))
    states = slice_states(passive, theta, dtheta)
    return _simulate_to_strike(passive, states, h, max_time).reshape(shape)


@pytree_dataclass
class PDSwingLegWalker:
    """Compass walker whose hip torque is a PD law on the inter-leg angle (Fig. 5.8):
    T = K (φ_ref - φ) - D φ', D = 2 sqrt(K) (critically damped for φ'' ≈ T). φ_ref = -0.4 rad
    (ours: about the passive gait's inter-leg angle at heel strike, -2θ*, swing leg in front).
    The torque is unbounded, as in Wisse et al. 2005."""

    walker: CompassWalker
    gain: float
    phi_ref: float = -0.4

    n_state = 4
    terminal_events = (True,)

    def vector_field(self, x, u, mode):
        damping = 2.0 * jnp.sqrt(self.gain)
        torque = self.gain * (self.phi_ref - x[1]) - damping * x[3]
        return self.walker.vector_field(x, torque, mode)

    def guards(self, x, mode):
        return self.walker.guards(x, mode)

    def guard_enabled(self, x, mode):
        return self.walker.guard_enabled(x, mode)

    def reset(self, x, mode, event):
        return self.walker.reset(x, mode, event)

    def terminal(self, x, mode):
        return self.walker.terminal(x, mode)


def walker_pd_reference(walker: CompassWalker, gain: float, theta, dtheta, h: float = 0.01,
                        max_time: float = 20.0) -> np.ndarray:
    """Basin of the PD swing-leg controller with gain ``gain`` on slice points (θ, θ')."""
    system = PDSwingLegWalker(CompassWalker(slope=walker.slope, lift_off=walker.lift_off),
                              gain=gain)
    shape = np.broadcast_shapes(np.shape(theta), np.shape(dtheta))
    states = slice_states(walker, theta, dtheta)
    return _simulate_to_strike(system, states, h, max_time).reshape(shape)
