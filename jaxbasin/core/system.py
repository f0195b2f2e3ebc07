"""What a system is: status codes, the hybrid-system interface, parameter validation.

A continuous hybrid system (thesis §2.1; docs/hybrid_systems.md) is a frozen pytree dataclass with

- ``vector_field(x, u, mode) -> dx``: the flow of the current mode, ``x`` of shape ``(n,)``;
- ``guards(x, mode) -> g`` of shape ``(k,)``: event ``i`` happens when ``g[i]`` crosses from
  positive to non-positive (a *downward* crossing; an upward crossing is never an event);
- ``guard_enabled(x, mode) -> (k,) bool``: extra conditions at the crossing (e.g. heel strike
  needs the swing foot in front); the integrator evaluates them at the located crossing (on
  the step's Hermite-interpolated state there), and a disabled crossing is no event:
  integration continues through it;
- ``contact_guards`` (optional static tuple, one bool per guard, default all True): True
  where a state exactly on the guard and moving inward is an event at once (a floor);
  False for a guard that only marks a crossing (an apex where decisions start);
- ``reset(x, mode, event) -> (x, mode, status)``: the jump; ``status`` is ``RUNNING`` to go
  on, or a terminal code;
- ``terminal(x, mode) -> status``: terminal sets tested at the end of every integrator step
  (falls, leaving the window, ...) and at every located event before its reset: an event
  state inside a terminal set ends the trajectory there (the set was entered first);
- ``actions``: the control levels, shape ``(A,)`` or ``(A, m)``; ``interval`` and ``substeps``:
  the decision interval and the RK4 steps per decision;
- ``terminal_events``: static tuple, one bool per guard, True where the event always ends the
  trajectory (the integrator then defers locating it to the end of the decision, which keeps
  the rare, expensive work out of every vmapped substep).

Systems know nothing about learning. Discrete systems (the gridworld) supply ``transition``
instead of a vector field.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Protocol

import jax.numpy as jnp
import numpy as np

# Status of a trajectory (int32 codes, shared by integrator, learners and tests).
RUNNING = 0
GOAL = 1  # reached the goal set G (rewarded, §5.1 Def. 5.1)
FAIL = 2  # fell / reached a sink / left the admissible set
ZENO = 3  # more events in one integrator step than allowed (docs/hybrid_systems.md)
HALT = 4  # stopped at a decision event (the multi-surface ball's apex); not a failure
UNSOLVED = 5  # a time-stepper's contact solver stayed above its tolerance (state frozen)

STATUS_NAMES = {RUNNING: "running", GOAL: "goal", FAIL: "fail", ZENO: "zeno", HALT: "halt",
                UNSOLVED: "unsolved"}


class HybridSystem(Protocol):
    n_state: int
    state_names: tuple[str, ...]
    terminal_events: tuple[bool, ...]
    interval: float
    substeps: int

    @property
    def actions(self) -> jnp.ndarray: ...

    def vector_field(self, x, u, mode): ...

    def guards(self, x, mode): ...

    def guard_enabled(self, x, mode): ...

    def reset(self, x, mode, event): ...

    def terminal(self, x, mode): ...


def check_range(
    name: str,
    value: float,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> None:
    """Raise ``ValueError`` naming ``name`` and the allowed range unless low <= value <= high."""
    v = float(value)
    if math.isnan(v):
        raise ValueError(f"{name} must be a number, got NaN")
    bad_low = v <= low if low_open else v < low
    bad_high = v >= high if high_open else v > high
    if bad_low or bad_high:
        lo = "(" if low_open else "["
        hi = ")" if high_open else "]"
        raise ValueError(f"{name} must be in {lo}{low}, {high}{hi}, got {value!r}")


def check_positive_int(name: str, value: Any) -> None:
    if not isinstance(value, int | jnp.integer) or isinstance(value, bool) or int(value) < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")


def control_levels(low: float, high: float, n: int) -> tuple[float, ...]:
    """``n`` evenly spaced control levels on [low, high] (one level 0.0 when n == 1)."""
    check_positive_int("n_levels", n)
    if n == 1:
        return (0.0,)
    # NumPy, not jax.numpy: module-level defaults must not start a JAX backend at import
    # (the CLI sets XLA_FLAGS for --devices before the first computation).
    return tuple(float(v) for v in np.linspace(low, high, n).tolist())


def system_parameters(system) -> dict:
    """The system's parameters as a plain dict (for summaries and the systems table)."""
    out = {}
    for f in dataclasses.fields(system):
        v = getattr(system, f.name)
        out[f.name] = list(v) if isinstance(v, tuple) else v
    return out
