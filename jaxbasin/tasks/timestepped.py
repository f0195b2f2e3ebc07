"""Decision tasks of contact systems integrated by Moreau time-stepping
(``jaxbasin.simulate.timestepping``, thesis §2.4.1; docs/timestepping.md, docs/tasks.md).

A decision holds the generalized force ``controls[a]`` (shape (n,)) for ``steps`` Moreau
steps. After every step the problem's ``outcome(state) -> status`` is tested (GOAL, FAIL,
or RUNNING; it sees q, v, the impulses and the closed-contact bitmask, so "the wall was
touched" is a test on ``impulse_n``); a terminal outcome, or the solver's ``UNSOLVED``,
freezes the state for the rest of the decision and ends the episode.

The state is what the task's ``stepper`` steps: by default (``MoreauStepper``) a
``TimeStepState``. A system whose step carries more than the contact state (the compass
walker's swing-foot latch) supplies its own stepper; the scheme above, the outcome test and
the freeze are the same for every stepper. Cells come from
``grid.cell_index(features(state))`` (default: the stepper's features, q and v
concatenated). Episodes start at ``sampler.sample(u)``, a vector (q, v) of length 2n.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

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


class Stepper(Protocol):
    """What ``TimeSteppedTask`` steps (module docstring): ``start(system, q, v)`` the state
    at (q, v); ``step(system, settings, state, u)`` one Moreau step under the generalized
    force ``u``; ``contact(state)`` its ``TimeStepState`` (status, q, v, impulses);
    ``with_status(state, status)``; ``features(system, state)`` the default cell
    coordinates; ``outcome(system, contact)`` the default outcome test (None: the task's
    ``outcome`` is required)."""

    def start(self, system, q, v): ...

    def step(self, system, settings, state, u): ...

    def contact(self, state) -> TimeStepState: ...

    def with_status(self, state, status): ...

    def features(self, system, state): ...


@dataclass(frozen=True)
class MoreauStepper:
    """The plain stepper: the state is the time-stepper's ``TimeStepState``."""

    def start(self, system, q, v) -> TimeStepState:
        return initial_state(system, q, v)

    def step(self, system, settings, state: TimeStepState, u) -> TimeStepState:
        return moreau_step(system, settings, state, u)

    def contact(self, state: TimeStepState) -> TimeStepState:
        return state

    def with_status(self, state: TimeStepState, status) -> TimeStepState:
        return TimeStepState(state.q, state.v, state.t, status, state.impulse_n,
                             state.impulse_t, state.closed, state.residual)

    def features(self, system, state: TimeStepState):
        return jnp.concatenate([state.q, state.v])

    outcome = None


@pytree_dataclass
class TimeSteppedTask(GridTask):
    """A contact system as a decision task (module docstring).

    Args:
      system: a ``ComplementaritySystem`` (``jaxbasin.systems.two_carts.dynamics.TwoCarts``, ...).
      settings: the time-stepper's settings (its step ``dt``).
      controls: (A, n) generalized forces, one row per action.
      grid: the table's cells, over ``features(state)``.
      sampler: where episodes start: ``sample(u) -> (q, v)`` concatenated, shape (2n,).
      outcome: ``outcome(state) -> () int32`` status after each step, on the stepper's
        ``TimeStepState`` (static; None: the stepper's ``outcome(system, state)``).
      steps: Moreau steps per decision (static), >= 1.
      features: optional ``features(state) -> coordinates`` (static; default the
        stepper's, (q, v)).
      allowed: optional ``allowed(state) -> (A,) bool`` (static; None: every action).
      stepper: what is stepped (static; default ``MoreauStepper()``, module docstring).
    """

    system: Any
    settings: TimeStepSettings
    controls: jax.Array
    grid: Grid
    sampler: Any
    outcome: Callable | None = static_field()
    steps: int = static_field(10)
    features: Callable | None = static_field(None)
    allowed: Callable | None = static_field(None)
    stepper: Any = static_field(MoreauStepper())

    def __post_init__(self):
        check_positive_int("steps", self.steps)
        if self.outcome is None and getattr(self.stepper, "outcome", None) is None:
            raise ValueError("outcome is required (the stepper has no outcome of its own)")
        shape = tuple(jnp.shape(self.controls))
        if len(shape) != 2 or shape[0] < 1 or shape[1] != self.system.n_dof:
            raise ValueError(f"controls must have shape (A, {self.system.n_dof}) (one "
                             f"generalized force per action), got {shape}")

    @property
    def n_actions(self) -> int:
        return int(jnp.shape(self.controls)[0])

    def at(self, point):
        n = self.system.n_dof
        point = jnp.asarray(point, jnp.float32)
        return self.stepper.start(self.system, point[:n], point[n:])

    def start(self, u):
        return self.at(self.sampler.sample(u))

    def step(self, state, a):
        contact = self.stepper.contact
        u = jnp.asarray(self.controls, contact(state).q.dtype)[a]
        if self.outcome is not None:
            outcome = self.outcome
        else:
            def outcome(ts):
                return self.stepper.outcome(self.system, ts)

        def body(_, st):
            nxt = self.stepper.step(self.system, self.settings, st, u)
            now = contact(nxt)
            status = jnp.where(now.status == RUNNING, outcome(now), now.status)
            nxt = self.stepper.with_status(nxt, status.astype(jnp.int32))
            return jax.tree.map(lambda n_, o_: jnp.where(contact(st).status == RUNNING, n_,
                                                         o_), nxt, st)

        return jax.lax.fori_loop(0, self.steps, body, state)

    def status(self, state):
        return self.stepper.contact(state).status

    def cell(self, state):
        x = (self.stepper.features(self.system, state) if self.features is None
             else self.features(state))
        return self.grid.cell_index(x)
