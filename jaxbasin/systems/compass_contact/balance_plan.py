"""The three-contact compass walker's plan for ``jaxbasin balance`` (thesis §6.3, Fig.
6.14–6.16; docs/balance.md): its 16 subtasks (``balance.compass_task``), the named
sequences (step, run, backward step, standing, single-stance balance), the learning
defaults and the §6.3.1 demonstration: a designer's trajectory from the double-stance slice
point (θ, θ') = (0.2, -0.25) with zero hip torque, pushed by -0.3 on both leg rates.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from jaxbasin.balance.subtasks import ModeTask
from jaxbasin.problems.balance import BalancePlan

from .balance import (
    COMPASS_TORQUES,
    NAMED_SEQUENCES,
    compass_task,
)
from .dynamics import CompassContact
from .stepper import walker_state


def designer_start(task: ModeTask):
    """The designer trajectory's first state: the double-stance slice point
    (θ, θ') = (0.2, -0.25) of the task's walker (``compass_task``'s defaults), both feet
    reported closed as at a strike."""
    w = CompassContact()
    q, v = w.slice_to_state(jnp.float32(0.2), jnp.float32(-0.25))
    st = walker_state(w, q, v)
    return dataclasses.replace(st, ts=dataclasses.replace(st.ts, closed=jnp.int32(3)))


def push_legs(state):
    """The disturbance: -0.3 rad/τ added to both leg rates (velocities 2 and 3)."""
    return dataclasses.replace(state, ts=dataclasses.replace(
        state.ts, v=state.ts.v.at[2].add(-0.3).at[3].add(-0.3)))


def make_task(counts=None) -> ModeTask:
    """The 16 subtasks on ``counts`` cells (None: ``COMPASS_COUNTS``)."""
    return compass_task() if counts is None else compass_task(counts=counts)


BALANCE_PLAN = BalancePlan(
    make_task=make_task, sequences=dict(NAMED_SEQUENCES), episodes=16384, horizon=16,
    demo_config="oxo", demo_start=designer_start, demo_action=COMPASS_TORQUES.index(0.0),
    push=push_legs, bound=0.25, axes=(0, 2),
    axis_labels=("θ (rad)", "ρ (θ' scaled: 0 vault, -1 lift-off)"))
