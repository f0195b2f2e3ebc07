"""Cubic system, vmap consistency, parameter validation, gridworld moves."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbasin.core.grid import uniform_grid
from jaxbasin.core.system import FAIL, GOAL, RUNNING
from jaxbasin.learn import ListSampler
from jaxbasin.problems.registry import get as get_problem
from jaxbasin.simulate import decision_step, initial_state, integrate_until_stop
from jaxbasin.systems.bouncing_ball.dynamics import BouncingBall
from jaxbasin.systems.compass_walker.dynamics import CompassWalker
from jaxbasin.systems.cubic.dynamics import CubicLinear, controlled_basin_edge
from jaxbasin.systems.gridworld.dynamics import Gridworld
from jaxbasin.systems.multi_surface_ball.dynamics import MultiSurfaceBall
from jaxbasin.tasks import DiscreteTask


def test_cubic_passive_trajectories_end_at_the_nodes():
    cubic = CubicLinear(controls=(0.0,))
    rng = np.random.default_rng(0)
    x0 = rng.uniform(-2, 2, size=(200, 2))
    x0 = x0[np.abs(x0[:, 0]) > 0.02]  # trajectories next to the saddle take very long
    run = jax.jit(jax.vmap(lambda x: integrate_until_stop(cubic, initial_state(x), 0.0, 0.05,
                                                          4000)))
    st = run(jnp.asarray(x0, jnp.float32))
    status = np.asarray(st.status)
    assert np.all(status[x0[:, 0] > 0] == GOAL)  # ended near (a, 0)
    assert np.all(status[x0[:, 0] < 0] == FAIL)  # ended near (-a, 0), the sink
    # and the end points lie in the square neighbourhoods of the nodes
    end = np.asarray(st.x)
    target = np.where(x0[:, :1] > 0, 1.0, -1.0)
    assert np.all(np.abs(end[:, 0:1] - target) < cubic.goal_radius + 1e-6)


def test_controlled_basin_edge_is_a_root_of_the_blocked_flow():
    a, umax = 1.0, 0.2
    xc = controlled_basin_edge(a, umax)
    assert -a / math.sqrt(3) < xc < 0
    assert abs(-(xc**3) + a * a * xc + umax) < 1e-12
    assert controlled_basin_edge(1.0, 0.39) == -math.inf  # above 2/(3√3) = 0.3849
    assert controlled_basin_edge(1.0, 0.0) == 0.0


def test_vmap_over_10k_states_equals_the_per_state_loop():
    walker = CompassWalker()
    rng = np.random.default_rng(1)
    n = 10_000
    th = rng.uniform(0, 0.8, n)
    dth = rng.uniform(-1.2, 0, n)
    x0 = np.asarray(walker.slice_to_state(jnp.asarray(th, jnp.float32),
                                          jnp.asarray(dth, jnp.float32)))
    actions = rng.integers(0, len(walker.torques), n).astype(np.int32)

    def one(x, a):
        return decision_step(walker, initial_state(x), a)

    vmapped = jax.jit(jax.vmap(one))
    batched = vmapped(jnp.asarray(x0), jnp.asarray(actions))
    single = jax.jit(one)
    # A loop over 10^4 jitted single-state calls is slow (~1 ms each); check every 20th state
    # individually and the whole batch against the statuses of a second vmap in chunks.
    for i in range(0, n, 20):
        s = single(jnp.asarray(x0[i]), jnp.asarray(actions[i]))
        np.testing.assert_allclose(np.asarray(batched.x[i]), np.asarray(s.x), rtol=1e-5,
                                   atol=1e-5)
        assert int(batched.status[i]) == int(s.status)
    chunks = [vmapped(jnp.asarray(x0[i:i + 1000]), jnp.asarray(actions[i:i + 1000]))
              for i in range(0, n, 1000)]  # one compilation for every chunk
    np.testing.assert_array_equal(np.concatenate([np.asarray(c.status) for c in chunks]),
                                  np.asarray(batched.status))
    statuses = set(np.unique(np.asarray(batched.status)).tolist())
    assert statuses >= {RUNNING, FAIL}  # the sample exercises more than one outcome


@pytest.mark.parametrize(
    "build, name",
    [
        (lambda: BouncingBall(restitution=-0.1), "restitution"),
        (lambda: MultiSurfaceBall(restitutions=(0.8, -1.0, 1.2)), "restitutions"),
        (lambda: MultiSurfaceBall(levels=(6.0, 3.0)), "L1 <= L2"),
        (lambda: CompassWalker(substeps=0), "substeps"),
        (lambda: CompassWalker(slope=float("nan")), "slope"),
        (lambda: CompassWalker(torques=()), "torques"),
        (lambda: CubicLinear(a=0.0), "a"),
        (lambda: CubicLinear(goal_radius=2.0), "goal_radius"),
        (lambda: Gridworld(rows=0), "rows"),
        (lambda: Gridworld(rows=1, cols=1), "at least 2 cells"),
        (lambda: Gridworld(goal=(7, 7)), "goal"),
        (lambda: Gridworld(blocked=((2, 2),)), "goal"),
        (lambda: initial_state(jnp.asarray([float("nan"), 0.0])), "initial state"),
        (lambda: get_problem("pogo-stick"), "known systems: gridworld"),
    ],
)
def test_bad_input_names_the_parameter(build, name):
    with pytest.raises(ValueError, match=name):
        build()


def test_gridworld_moves_boundary_and_blocked_cells():
    world = Gridworld(blocked=((1, 2),))
    task = DiscreteTask(world, uniform_grid([-0.5, -0.5], [4.5, 4.5], [5, 5]),
                        ListSampler(jnp.zeros((1, 2))))
    step = jax.jit(task.step)
    s0 = initial_state(jnp.asarray([0.0, 0.0]))
    assert np.asarray(step(s0, 0).x).tolist() == [0.0, 0.0]  # N into the wall: stays
    assert np.asarray(step(s0, 3).x).tolist() == [0.0, 1.0]  # E
    s1 = initial_state(jnp.asarray([0.0, 2.0]))
    assert np.asarray(step(s1, 2).x).tolist() == [0.0, 2.0]  # S into the blocked cell
    s2 = initial_state(jnp.asarray([2.0, 1.0]))
    out = step(s2, 3)
    assert np.asarray(out.x).tolist() == [2.0, 2.0] and int(out.status) == GOAL
