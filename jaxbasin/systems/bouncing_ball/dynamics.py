"""Bouncing ball (thesis §6.2.1; docs/systems.md).

Bouncing ball: ``x'' = -g`` while ``x > 0`` or ``x' > 0``; at ``x = 0`` with ``x' <= 0`` the
velocity jumps, ``x'+ = -ε x'-``. State ``(x, x')`` (height above the floor, m; velocity,
m/s); gravity ``g`` (default 9.81 m/s², ours: the thesis gives no units). The goal region is
G = {x = 0, x' > c}: an impact whose rebound speed exceeds ``c`` ends the trajectory with
status GOAL. With ε < 1 the bounces accumulate in finite time (Zeno): the integrator's bound on
events per step stops such a trajectory with status ZENO. A ball that rebounds with zero
speed (ε = 0) sticks to the floor: FAIL.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import FAIL, GOAL, RUNNING, check_positive_int, check_range


def ballistic_field(x, g):
    """The flight ``(x', -g)`` of a point mass at height ``x[0]`` with velocity ``x[1]``."""
    return jnp.stack([x[1], -g * jnp.ones_like(x[0])])


@pytree_dataclass
class BouncingBall:
    """One ball, one floor (thesis §6.2.1, eqs. 6.2–6.4; docs/systems.md).

    Args:
      restitution: ε >= 0 (ε > 1 is an energy-injecting floor, as in Fig. 6.5d).
      goal_speed: c > 0, the rebound speed that counts as reaching G (inf: no goal).
      gravity: g > 0 (m/s²).
      interval, substeps: decision interval (s) and RK4 steps per interval (static).
    """

    restitution: float = 0.8
    goal_speed: float = 1.0
    gravity: float = 9.81
    interval: float = 0.1
    substeps: int = static_field(10)

    n_state = 2
    state_names = ("x", "dx")
    terminal_events = (False,)

    def __post_init__(self):
        check_range("restitution", self.restitution, 0.0, 10.0)
        check_range("goal_speed", self.goal_speed, 0.0, math.inf, low_open=True)
        check_range("gravity", self.gravity, 0.0, 1e6, low_open=True)
        check_range("interval", self.interval, 0.0, 1e6, low_open=True)
        check_positive_int("substeps", self.substeps)

    @property
    def actions(self):
        return jnp.zeros((1,))  # the plain ball is not controlled

    def vector_field(self, x, u, mode):
        return ballistic_field(x, self.gravity)

    def guards(self, x, mode):
        return jnp.stack([x[0]])

    def guard_enabled(self, x, mode):
        # A downward crossing of x = 0 always has x' <= 0: no extra condition.
        return jnp.ones((1,), bool)

    def reset(self, x, mode, event):
        v_plus = -self.restitution * x[1]
        status = jnp.where(v_plus > self.goal_speed, GOAL, jnp.where(v_plus <= 0, FAIL, RUNNING))
        return jnp.stack([jnp.zeros_like(x[0]), v_plus]), mode, status.astype(jnp.int32)

    def terminal(self, x, mode):
        return jnp.asarray(RUNNING, jnp.int32)


