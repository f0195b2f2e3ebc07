"""The verified basin read-out (issue 10): against a plain sequential implementation, and
inside the true basin by construction (precision against the walker's actuated bound)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbasin.basins.basin import compare_masks
from jaxbasin.basins.verified import verified_basin
from jaxbasin.core.system import GOAL, RUNNING
from jaxbasin.problems.setup import run_experiment
from jaxbasin.simulate import decision_step, initial_state
from jaxbasin.systems.compass_walker.problem import walker_setup
from jaxbasin.systems.cubic.problem import cubic_setup


def sequential_verified(task, q0, states, horizon):
    """One point, one first action at a time: Python loops over plain decision steps."""
    step = jax.jit(lambda st, a: decision_step(task.system, st, a, task.settings))
    cell = jax.jit(task.grid.cell_index)
    out = []
    for x in states:
        reached = False
        for a0 in range(q0.shape[1]):
            st = step(initial_state(jnp.asarray(x)), a0)
            for _ in range(horizon - 1):
                if int(st.status) != RUNNING:
                    break
                st = step(st, int(np.argmax(q0[int(cell(st.x))])))
            reached |= int(st.status) == GOAL
        out.append(reached)
    return np.array(out)


@pytest.fixture(scope="module")
def walker_run():
    """A short actuated run on the thesis grid (its table is what the read-out reads)."""
    return run_experiment(walker_setup(episodes=200_000))


def test_batched_read_out_equals_the_sequential_loop(walker_run):
    setup = walker_run.setup
    q0 = np.asarray(walker_run.result.q[0])
    verified = walker_run.verified.ravel()
    rng = np.random.default_rng(0)  # five points of each answer, from the raster's read-out
    pick = np.concatenate([rng.choice(np.flatnonzero(verified), 5, replace=False),
                           rng.choice(np.flatnonzero(~verified), 5, replace=False)])
    states = setup.slice_states[pick]
    got = verified_basin(setup.task, walker_run.result.q, states, setup.cfg.horizon, chunk=64)
    want = sequential_verified(setup.task, q0, states, setup.cfg.horizon)
    np.testing.assert_array_equal(got, verified[pick])  # chunking changes nothing
    np.testing.assert_array_equal(got, want)


def test_walker_verified_basin_lies_inside_the_actuated_bound(walker_run):
    """Every verified point has a witness trajectory, so it must satisfy the bound that no
    controller can beat: precision >= 0.995 (issue 10). The thesis's read-out over-states."""
    c = walker_run.verified_comparison
    assert c.precision >= 0.995
    assert walker_run.comparison.precision < 0.8  # max_a Q > eps: diffusion past the edge
    assert c.recall > 0.5  # and the verified basin is not trivially small
    assert walker_run.summary()["verified"]["precision"] == c.precision


def test_cubic_verified_basin_lies_inside_the_reference():
    exp = run_experiment(cubic_setup(passive=False, episodes=100_000))
    assert exp.verified.shape == exp.mask.shape
    assert compare_masks(exp.verified, exp.setup.reference).precision >= 0.995
    assert exp.verified_comparison.recall > 0.8


def test_bad_horizon_is_refused(walker_run):
    setup = walker_run.setup
    with pytest.raises(ValueError, match="horizon"):
        verified_basin(setup.task, walker_run.result.q, setup.slice_states[:2], 0)
