"""The decision-task contract and its adapters (issue 11): decisions at an event (the
walker's heel-strike-to-heel-strike map against scipy with events), the boundary check, and
the Q engine on a task that forbids actions (against the sequential oracle)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import walker_oracle

from jaxbasin.core.grid import uniform_grid
from jaxbasin.core.system import FAIL, RUNNING
from jaxbasin.learn import ListSampler, QConfig, SliceSampler, learn
from jaxbasin.learn.sequential import sequential_q_learning
from jaxbasin.systems.compass_walker.dynamics import CompassWalker, heel_strike_reset
from jaxbasin.systems.compass_walker.grid import thesis_walker_grid
from jaxbasin.systems.gridworld.dynamics import Gridworld
from jaxbasin.tasks import DiscreteTask, HybridTask, check_task

# Slice points (θ, θ') near the passive gait and torques held for a whole step.
# (Held for a whole step, torques above ~0.2 m g l make these states fall.)
CASES = [((0.20, -0.20), 0.0), ((0.25, -0.25), 0.1), ((0.15, -0.15), -0.1),
         ((0.30, -0.30), 0.05), ((0.20, -0.20), -0.05)]


def _step_to_step(substeps: int):
    walker = CompassWalker(heel_strike_ends=False, substeps=substeps,
                           torques=(-0.1, -0.05, 0.0, 0.05, 0.1))
    task = HybridTask(walker, thesis_walker_grid(),
                      SliceSampler(jnp.asarray([0.0, -1.5]), jnp.asarray([1.0, 0.0]),
                                   walker.slice_to_state),
                      decide_at=0, max_decision_time=12.0)
    check_task(task)
    levels = np.asarray(walker.torques)
    step = jax.jit(task.step)
    out = []
    for (th, dth), torque in CASES:
        x0 = np.asarray(walker.slice_to_state(th, dth), float)
        st = step(task.at(jnp.asarray(x0, jnp.float32)), int(np.argmax(levels == torque)))
        out.append((x0, torque, st))
    return walker, out


def test_decisions_at_heel_strike_match_scipy_and_converge():
    """One decision = one step: the state after the next heel strike (legs swapped) and its
    time agree with scipy's event location (DOP853, rtol 1e-10), and the error shrinks at
    RK4's order when the step halves (steps of 0.31 and 0.16 τ; at the learning step 0.078 τ
    it is at float32's floor, a few 1e-6 over a 4 τ step)."""
    errors = []
    for substeps in (1, 2, 4):
        walker, rows = _step_to_step(substeps)
        err = 0.0
        for x0, torque, st in rows:
            status, ye, te = walker_oracle.decision(x0, torque, 12.0, slope=walker.slope)
            assert status == walker_oracle.GOAL and int(st.status) == RUNNING
            expect = np.asarray(heel_strike_reset(jnp.asarray(ye)))
            err = max(err, float(np.max(np.abs(np.asarray(st.x) - expect))),
                      abs(float(st.t) - te))
            assert int(st.events) == 1
        errors.append(err)
    assert errors[1] < errors[0] / 8, errors  # RK4: ~16x per halving of the step
    assert errors[2] < 2e-5, errors  # the learning step (h = 0.078 τ): near float32's floor


def test_a_decision_without_the_event_ends_as_fail():
    walker = CompassWalker(heel_strike_ends=False, torques=(0.0,))
    task = HybridTask(walker, thesis_walker_grid(),
                      SliceSampler(jnp.asarray([0.0, -1.5]), jnp.asarray([1.0, 0.0]),
                                   walker.slice_to_state),
                      decide_at=0, max_decision_time=0.5)  # too short for a step
    st = jax.jit(task.step)(task.at(walker.slice_to_state(0.2, -0.2)), 0)
    assert int(st.status) == FAIL


def test_check_task_names_what_is_wrong():
    world = Gridworld()
    task = DiscreteTask(world, uniform_grid([-0.5, -0.5], [4.5, 4.5], [5, 5]),
                        ListSampler(jnp.zeros((1, 2))))
    check_task(task)
    with pytest.raises(ValueError, match="allowed"):
        check_task(dataclasses.replace(task, allowed=lambda st: jnp.ones((3,), bool)))
    with pytest.raises(ValueError, match="decide_at"):
        HybridTask(CompassWalker(), thesis_walker_grid(), task.sampler, decide_at=3)


def _no_west(st):
    """Moves allowed: never W (action 1) and, in the top row, never N (action 0)."""
    return jnp.array([st.x[0] > 0, False, True, True])


def test_q_engine_respects_allowed_actions_like_the_sequential_oracle():
    """A task that forbids actions: the batched engine at batch 1 equals the sequential
    oracle bit for bit, and no forbidden (s, a) is ever updated."""
    world = Gridworld()
    cells = np.array([[r, c] for r in range(5) for c in range(5) if (r, c) != (2, 2)],
                     np.float32)
    task = DiscreteTask(world, uniform_grid([-0.5, -0.5], [4.5, 4.5], [5, 5]),
                        ListSampler(jnp.asarray(cells)), allowed=_no_west)
    cfg = QConfig(batch=1, horizon=12, gamma=0.9, explore=0.3)
    q = learn(task, cfg, 300, seed=5).q
    assert np.array_equal(q, sequential_q_learning(task, cfg, 300, seed=5))
    from jaxbasin.learn.qlearning import init_tables
    from jaxbasin.learn.rng import run_keys

    q0 = np.asarray(init_tables(run_keys(5)[0], cfg, 25, 4))
    assert np.array_equal(q[0, :, 1], q0[0, :, 1])  # W never updated
    assert np.array_equal(q[0, :5, 0], q0[0, :5, 0])  # N never from the top row
    assert not np.array_equal(q, q0)
