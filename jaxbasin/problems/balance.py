"""The systems ``jaxbasin balance`` knows (docs/balance.md): per system its subtask task,
its named configuration sequences, learning defaults and the §6.3.1 demonstration (a
designer's trajectory and a push)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

import jax.numpy as jnp

from jaxbasin.balance.subtasks import ModeTask


@dataclass(frozen=True)
class BalanceProblem:
    """A system for ``jaxbasin balance``.

    Args:
      name, description: for the command line.
      make_task: ``make_task(counts) -> ModeTask``; ``counts`` None: the default cells.
      sequences: named configuration sequences (labels), answered by default.
      episodes, horizon, batch: learning defaults (episodes over all subtasks together).
      demo_config: the configuration the §6.3.1 rollouts start in.
      demo_start: ``demo_start(task) -> state``: the designer trajectory's first state.
      demo_action: the designer's action (held every decision); ``demo_decisions``.
      push: ``push(state) -> state``: the disturbance; ``bound``: the tracking-error bound.
      axis_labels, axes: which base-grid axes the basin figure shows, and their names.
    """

    name: str
    description: str
    make_task: Callable
    sequences: dict
    episodes: int
    horizon: int
    demo_config: str
    demo_start: Callable
    demo_action: int
    push: Callable
    bound: float
    batch: int = 1024
    demo_decisions: int = 12
    axes: tuple = (0, 1)
    axis_labels: tuple = ("x0", "x1")
    q_episodes: int = 0
    extra: dict = field(default_factory=dict)


def _compass() -> BalanceProblem:
    from jaxbasin.systems.compass_contact.balance import (
        COMPASS_TORQUES,
        NAMED_SEQUENCES,
        compass_task,
    )
    from jaxbasin.systems.compass_contact.stepper import walker_state

    def start(task: ModeTask):
        from jaxbasin.systems.compass_contact.dynamics import CompassContact

        w = CompassContact()  # the task's walker (compass_task's defaults)
        q, v = w.slice_to_state(jnp.float32(0.2), jnp.float32(-0.25))
        st = walker_state(w, q, v)
        return dataclasses.replace(st, ts=dataclasses.replace(st.ts, closed=jnp.int32(3)))

    def push(state):
        return dataclasses.replace(state, ts=dataclasses.replace(
            state.ts, v=state.ts.v.at[2].add(-0.3).at[3].add(-0.3)))

    return BalanceProblem(
        name="compass-contact",
        description="three-contact compass walker (feet, hip), Moreau time-stepping "
                    "(§6.3 Fig. 6.14): 16 subtasks",
        make_task=lambda counts=None: compass_task() if counts is None
        else compass_task(counts=counts),
        sequences=dict(NAMED_SEQUENCES), episodes=16384, horizon=16,
        demo_config="oxo", demo_start=start, demo_action=COMPASS_TORQUES.index(0.0),
        push=push, bound=0.25, axes=(0, 2), axis_labels=("θ (rad)", "θ' (rad/τ)"))


def _toy() -> BalanceProblem:
    from jaxbasin.systems.balance_toy.dynamics import toy_task

    def start(task: ModeTask):
        return task.modes.sample(jnp.asarray([0.5, 0.0, 0.6, 0.5], jnp.float32),
                                 jnp.int32(1))

    def push(state):
        return dataclasses.replace(state, v=state.v.at[0].add(0.8))

    return BalanceProblem(
        name="toy", description="point mass on a floor by a wall whose touch is a fall "
                                "(4 subtasks; jaxbasin.systems.balance_toy.dynamics)",
        make_task=lambda counts=None: toy_task() if counts is None else toy_task(counts),
        sequences={"hop": "xo,oo,xo", "stand": "xo,xo", "land": "oo,xo", "float": "oo,oo"},
        episodes=40000, horizon=20, demo_config="xo", demo_start=start, demo_action=0,
        push=push, bound=0.3, axes=(0, 2), axis_labels=("x (m)", "x' (m/s)"),
        q_episodes=20000)


PROBLEMS = {"compass-contact": _compass, "toy": _toy}


def get_problem(name: str) -> BalanceProblem:
    """The ``BalanceProblem`` called ``name`` (ValueError listing the known ones)."""
    if name not in PROBLEMS:
        raise ValueError(f"unknown balance system {name!r}; known: {', '.join(PROBLEMS)}")
    return PROBLEMS[name]()
