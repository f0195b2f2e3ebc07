"""Decision tasks of hybrid systems (an ODE with guards and resets) through the event-located
RK4 (``jaxbasin.simulate.hybrid``; docs/hybrid_systems.md, docs/tasks.md).

The state is a ``SimState`` (x, mode, status, t, events). A decision holds the control
``system.actions[a]`` and integrates

- for ``system.interval`` with ``system.substeps`` RK4 steps (``decide_at=None``, the
  default: decisions at a fixed interval, as the thesis learns the walker, §5.2.1), or
- until guard ``decide_at`` fires, with the same RK4 step ``interval / substeps``
  (decisions at an event: the step-to-step view, e.g. heel strike to heel strike, or apex
  to apex). The event's reset is applied and the next decision starts there. A trajectory
  with no such event within ``max_decision_time`` ends as FAIL (it never stepped), and a
  system's own HALT (the multi-surface ball stops at an apex) is a decision point too.

Cells come from ``grid.cell_index`` on ``features(x)`` (default: the first ``grid.ndim``
components of x).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import jax.numpy as jnp

from jaxbasin.core.grid import Grid
from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import FAIL, HALT, RUNNING
from jaxbasin.simulate.decision import decision_step
from jaxbasin.simulate.hybrid import (
    IntegratorSettings,
    SimState,
    initial_state,
    integrate_until_stop,
)
from jaxbasin.tasks.contract import GridTask


class _StopAtEvent:
    """``system`` whose event ``event`` ends the integration with HALT after its reset (a
    terminal event, so the integrator locates it once per decision)."""

    def __init__(self, system, event: int):
        self._system = system
        self._event = event
        self.terminal_events = tuple(bool(t) or i == event
                                     for i, t in enumerate(system.terminal_events))

    def __getattr__(self, name):
        return getattr(self._system, name)

    def reset(self, x, mode, event):
        x_plus, mode_plus, status = self._system.reset(x, mode, event)
        stop = (event == self._event) & (status == RUNNING)
        return x_plus, mode_plus, jnp.where(stop, HALT, status).astype(jnp.int32)


@pytree_dataclass
class HybridTask(GridTask):
    """A hybrid system as a decision task (module docstring).

    Args:
      system: the hybrid system (``jaxbasin.core.system.HybridSystem``).
      grid: the table's cells, over ``features(x)``.
      sampler: where episodes start (``jaxbasin.learn.sampling``).
      seed_policy: optional heuristic ``seed_policy(x) -> action`` (static).
      settings: integrator settings (static).
      decide_at: None (fixed interval) or the guard index at which decisions are taken.
      max_decision_time: with ``decide_at``, the longest a decision may last (time units of
        the system); None: 10 decision intervals.
      features: optional ``features(x) -> coordinates`` the grid is over (static).
      allowed: optional ``allowed(state) -> (A,) bool`` (static; None: every action).
    """

    system: Any
    grid: Grid
    sampler: Any
    seed_policy: Callable | None = static_field(None)
    settings: IntegratorSettings = static_field(IntegratorSettings())
    decide_at: int | None = static_field(None)
    max_decision_time: float | None = static_field(None)
    features: Callable | None = static_field(None)
    allowed: Callable | None = static_field(None)

    def __post_init__(self):
        if self.decide_at is not None:
            k = len(self.system.terminal_events)
            if not isinstance(self.decide_at, int) or not 0 <= self.decide_at < k:
                raise ValueError(f"decide_at must be a guard index in 0..{k - 1} of "
                                 f"{type(self.system).__name__}, got {self.decide_at!r}")
        if self.max_decision_time is not None and not float(self.max_decision_time) > 0:
            raise ValueError(f"max_decision_time must be > 0, got {self.max_decision_time!r}")

    @property
    def n_actions(self) -> int:
        return int(self.system.actions.shape[0])

    @property
    def max_event_steps(self) -> int:
        """RK4 steps a decision at an event may take."""
        longest = self.max_decision_time or 10 * float(self.system.interval)
        return int(math.ceil(float(longest) / (float(self.system.interval) /
                                               self.system.substeps)))

    def at(self, point) -> SimState:
        return initial_state(point)

    def start(self, u) -> SimState:
        return initial_state(self.sampler.sample(u))

    def step(self, state: SimState, a) -> SimState:
        if self.decide_at is None:
            return decision_step(self.system, state, a, self.settings)
        u = self.system.actions[a]
        h = jnp.asarray(self.system.interval, state.x.dtype) / self.system.substeps
        out = integrate_until_stop(_StopAtEvent(self.system, self.decide_at), state, u, h,
                                   self.max_event_steps, self.settings)
        decided = out.status == HALT
        timed_out = (out.status == RUNNING) & (state.status == RUNNING)
        status = jnp.where(decided, RUNNING, jnp.where(timed_out, FAIL, out.status))
        return SimState(out.x, out.mode, status.astype(jnp.int32), out.t, out.events)

    def status(self, state: SimState):
        return state.status

    def cell(self, state: SimState):
        x = state.x if self.features is None else self.features(state.x)
        return self.grid.cell_index(x)
