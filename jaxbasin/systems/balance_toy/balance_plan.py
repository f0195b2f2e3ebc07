"""The toy's plan for ``jaxbasin balance`` (thesis §6.3 in miniature; docs/balance.md): its
4 subtasks (``dynamics.toy_task``), named sequences that can be checked by hand (hop,
stand, land, float), the learning defaults and the §6.3.1 demonstration: a trajectory on
the floor with no thrust, pushed by +0.8 m/s along the floor.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from jaxbasin.balance.subtasks import ModeTask
from jaxbasin.problems.balance import BalancePlan

from .dynamics import toy_task

#: Named configuration sequences (labels floor, wall): a hop (take off and land), standing
#: on the floor, landing, staying airborne.
TOY_SEQUENCES = {"hop": "xo,oo,xo", "stand": "xo,xo", "land": "oo,xo", "float": "oo,oo"}


def designer_start(task: ModeTask):
    """The designer trajectory's first state: on the floor (configuration ``xo``) at the
    uniforms (0.5, 0.0, 0.6, 0.5) of ``ContactModes.sample``: x = 0, x' = 0.4 m/s."""
    return task.modes.sample(jnp.asarray([0.5, 0.0, 0.6, 0.5], jnp.float32), jnp.int32(1))


def push_along_floor(state):
    """The disturbance: +0.8 m/s added to x'."""
    return dataclasses.replace(state, v=state.v.at[0].add(0.8))


def make_task(counts=None) -> ModeTask:
    """The 4 subtasks on ``counts`` cells (None: ``toy_task``'s)."""
    return toy_task() if counts is None else toy_task(counts)


TOY_PLAN = BalancePlan(
    make_task=make_task, sequences=dict(TOY_SEQUENCES), episodes=40000, horizon=20,
    demo_config="xo", demo_start=designer_start, demo_action=0, push=push_along_floor,
    bound=0.3, axes=(0, 2), axis_labels=("x (m)", "x' (m/s)"), q_episodes=20000)
