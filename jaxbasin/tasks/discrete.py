"""Decision tasks of discrete systems: a transition function instead of a vector field
(docs/tasks.md). The gridworld (thesis §4.4) is one.

The system supplies ``move(x, a) -> (x', status)`` on its state vector x (n,) for action
index a; the state is a ``SimState`` whose ``t`` counts moves. A finished state is not
moved again.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax.numpy as jnp

from jaxbasin.core.grid import Grid
from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import RUNNING
from jaxbasin.simulate.hybrid import SimState, initial_state
from jaxbasin.tasks.contract import GridTask


@pytree_dataclass
class DiscreteTask(GridTask):
    """A discrete system (``move``) as a decision task: cells from ``grid.cell_index(x)``,
    episodes starting at ``sampler.sample(u)``; ``allowed`` and ``seed_policy(x)`` as in
    ``HybridTask``."""

    system: Any
    grid: Grid
    sampler: Any
    allowed: Callable | None = static_field(None)
    seed_policy: Callable | None = static_field(None)

    @property
    def n_actions(self) -> int:
        return int(self.system.actions.shape[0])

    def at(self, point) -> SimState:
        return initial_state(point)

    def start(self, u) -> SimState:
        return initial_state(self.sampler.sample(u))

    def step(self, state: SimState, a) -> SimState:
        x_new, status = self.system.move(state.x, a)
        alive = state.status == RUNNING
        return SimState(
            x=jnp.where(alive, x_new.astype(state.x.dtype), state.x),
            mode=state.mode,
            status=jnp.where(alive, status, state.status).astype(jnp.int32),
            t=state.t + jnp.where(alive, 1.0, 0.0).astype(state.t.dtype),
            events=state.events,
        )

    def status(self, state: SimState):
        return state.status

    def cell(self, state: SimState):
        return self.grid.cell_index(state.x)
