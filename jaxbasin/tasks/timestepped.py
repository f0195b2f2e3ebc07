"""Decision tasks of contact systems integrated by Moreau time-stepping
(``jaxbasin.simulate.timestepping``, thesis §2.4.1; docs/timestepping.md, docs/tasks.md).

A decision holds the generalized force ``controls[a]`` (shape (n,)) for ``steps`` Moreau
steps. After every step the problem's ``outcome(state) -> status`` is tested (GOAL, FAIL,
or RUNNING; it sees q, v, the impulses and the closed-contact bitmask, so "the wall was
touched" is a test on ``impulse_n``); a terminal outcome, or the solver's ``UNSOLVED``,
freezes the state for the rest of the decision and ends the episode.

The state is a ``TimeStepState``; cells come from ``grid.cell_index(features(state))``
(default: q and v concatenated). Episodes start at ``sampler.sample(u)``, a vector (q, v)
of length 2n.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

from jaxbasin.core.grid import Grid
from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import RUNNING, check_positive_int
from jaxbasin.simulate.timestepping import (
    TimeStepSettings,
    TimeStepState,
    initial_state,
    moreau_step,
)
from jaxbasin.tasks.contract import GridTask


@pytree_dataclass
class TimeSteppedTask(GridTask):
    """A contact system as a decision task (module docstring).

    Args:
      system: a ``ComplementaritySystem`` (``jaxbasin.systems.two_carts.dynamics.TwoCarts``, ...).
      settings: the time-stepper's settings (its step ``dt``).
      controls: (A, n) generalized forces, one row per action.
      grid: the table's cells, over ``features(state)``.
      sampler: where episodes start: ``sample(u) -> (q, v)`` concatenated, shape (2n,).
      outcome: ``outcome(state) -> () int32`` status after each step (static).
      steps: Moreau steps per decision (static), >= 1.
      features: optional ``features(state) -> coordinates`` (static; default (q, v)).
      allowed: optional ``allowed(state) -> (A,) bool`` (static; None: every action).
    """

    system: Any
    settings: TimeStepSettings
    controls: jax.Array
    grid: Grid
    sampler: Any
    outcome: Callable = static_field()
    steps: int = static_field(10)
    features: Callable | None = static_field(None)
    allowed: Callable | None = static_field(None)

    def __post_init__(self):
        check_positive_int("steps", self.steps)
        shape = tuple(jnp.shape(self.controls))
        if len(shape) != 2 or shape[0] < 1 or shape[1] != self.system.n_dof:
            raise ValueError(f"controls must have shape (A, {self.system.n_dof}) (one "
                             f"generalized force per action), got {shape}")

    @property
    def n_actions(self) -> int:
        return int(jnp.shape(self.controls)[0])

    def at(self, point) -> TimeStepState:
        n = self.system.n_dof
        point = jnp.asarray(point, jnp.float32)
        return initial_state(self.system, point[:n], point[n:])

    def start(self, u) -> TimeStepState:
        return self.at(self.sampler.sample(u))

    def step(self, state: TimeStepState, a) -> TimeStepState:
        u = jnp.asarray(self.controls, state.q.dtype)[a]

        def body(_, st):
            nxt = moreau_step(self.system, self.settings, st, u)
            status = jnp.where(nxt.status == RUNNING, self.outcome(nxt), nxt.status)
            nxt = TimeStepState(nxt.q, nxt.v, nxt.t, status.astype(jnp.int32), nxt.impulse_n,
                                nxt.impulse_t, nxt.closed, nxt.residual)
            return jax.tree.map(lambda n_, o_: jnp.where(st.status == RUNNING, n_, o_), nxt,
                                st)

        return jax.lax.fori_loop(0, self.steps, body, state)

    def status(self, state: TimeStepState):
        return state.status

    def cell(self, state: TimeStepState):
        x = (jnp.concatenate([state.q, state.v]) if self.features is None
             else self.features(state))
        return self.grid.cell_index(x)
