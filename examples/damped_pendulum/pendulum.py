"""A damped pendulum: a new system's dynamics. What to change: parameters, state_names,
actions, vector_field, terminal (GOAL/FAIL sets, tested at each RK4 step end); impacts add
guards, guard_enabled, reset, terminal_events per guard (docs/hybrid_systems.md)."""

import jax.numpy as jnp

from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import FAIL, GOAL, RUNNING


@pytree_dataclass
class DampedPendulum:
    """θ'' = -sin θ - b θ' + u (time in sqrt(l/g)); upright is θ = ±π."""

    damping: float = 0.1
    interval: float = 0.25  # decision interval
    torques: tuple = static_field((-0.1, 0.0, 0.1))  # too weak to pump it up from rest
    substeps: int = static_field(4)  # RK4 steps per decision
    state_names = ("theta", "dtheta")
    terminal_events = ()  # no guards

    @property
    def actions(self):
        return jnp.asarray(self.torques)

    def vector_field(self, x, u, mode):
        return jnp.stack([x[1], -jnp.sin(x[0]) - self.damping * x[1] + u])

    def terminal(self, x, mode):
        up = (jnp.cos(x[0]) < -0.95) & (jnp.abs(x[1]) < 1.0)
        return jnp.where(up, GOAL, jnp.where(jnp.abs(x[1]) > 4, FAIL, RUNNING)).astype(jnp.int32)
