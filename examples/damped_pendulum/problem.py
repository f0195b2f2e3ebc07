"""The pendulum as a jaxbasin problem: ``jaxbasin --problems problem.py learn damped-pendulum``."""

import jax.numpy as jnp
import numpy as np
from pendulum import DampedPendulum

from jaxbasin.core.grid import uniform_grid
from jaxbasin.learn import BoxSampler, QConfig
from jaxbasin.problems.problem import Problem, SweepPlan
from jaxbasin.problems.registry import register
from jaxbasin.problems.setup import Setup, raster
from jaxbasin.tasks import HybridTask

WINDOW = ((-np.pi, np.pi), (-4.0, 4.0))


def setup(grid=(24, 24), batch=1024, horizon=30, episodes=100_000):
    (t0, t1), (w0, w1) = WINDOW
    task = HybridTask(DampedPendulum(), uniform_grid([t0, w0], [t1, w1], list(grid)),
                      BoxSampler(jnp.asarray([t0, w0]), jnp.asarray([t1, w1])))
    theta, dtheta = raster(WINDOW, 48)
    points = np.stack(np.meshgrid(theta, dtheta, indexing="ij"), -1).reshape(-1, 2)
    goal = (np.cos(points[:, 0]) < -0.95) & (np.abs(points[:, 1]) < 1.0)  # a lower bound
    return Setup("damped-pendulum", task, QConfig(batch=batch, horizon=horizon, gamma=0.95),
                 {"theta": theta, "dtheta": dtheta}, points, goal.reshape(48, 48),
                 "the goal set (a lower bound)", episodes)


register(Problem(
    name="damped-pendulum", description="swing-up of a damped pendulum with a weak motor",
    system=DampedPendulum, setup=setup, grid_axes=("theta", "dtheta"), default_grid=(24, 24),
    sweep=SweepPlan(grids=(8, 16, 32)),
))
