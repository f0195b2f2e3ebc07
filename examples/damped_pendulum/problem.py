"""The pendulum as a jaxbasin problem: ``jaxbasin --problems problem.py learn damped-pendulum``."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
from pendulum import DampedPendulum

from jaxbasin.core.grid import uniform_grid
from jaxbasin.core.system import GOAL, RUNNING
from jaxbasin.learn import BoxSampler, QConfig
from jaxbasin.problems.problem import Problem, SweepPlan
from jaxbasin.problems.registry import register
from jaxbasin.problems.setup import Setup, raster
from jaxbasin.tasks import HybridTask

WINDOW = ((-np.pi, np.pi), (-4.0, 4.0))
LONG = 120  # decisions (30 time units) of the reference and of the verified read-out
TARGETS = tuple(np.linspace(0.9, 1.6, 8))  # energies E* the reference pumps towards


@functools.cache
def pumped_up(n=48, horizon=LONG, targets=TARGETS):
    """The reference basin on the n x n slice: points from which bang-bang energy pumping,
    u = ±u_max towards the energy E* (E = θ'²/2 - cos θ; some E* of ``targets``), reaches
    the goal within ``horizon`` decisions (RK4 as the learner's): a lower bound."""
    p, e = DampedPendulum(), jnp.asarray(targets * (n * n))
    theta, dtheta = raster(WINDOW, n)
    x = np.repeat(np.stack(np.meshgrid(theta, dtheta, indexing="ij"), -1).reshape(-1, 2),
                  len(targets), 0).T  # (2, points x E*)
    f, h = (lambda x, u: p.vector_field(x, u, 0)), p.interval / p.substeps

    def decide(_, xs):
        x, status = xs
        u = jnp.where(x[1] * (e - x[1] ** 2 / 2 + jnp.cos(x[0])) >= 0, 1, -1) * max(p.torques)
        for _ in range(p.substeps):  # RK4 steps; the goal and fail sets after each
            k1 = f(x, u); k2 = f(x + h / 2 * k1, u); k3 = f(x + h / 2 * k2, u)  # noqa: E702
            x_next = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + f(x + h * k3, u))
            x, status = (jnp.where(status == RUNNING, a, b) for a, b in
                         ((x_next, x), (p.terminal(x_next, 0), status)))
        return x, status

    x = jnp.asarray(x, jnp.float32)
    _, status = jax.jit(lambda x: jax.lax.fori_loop(0, horizon, decide,
                                                    (x, p.terminal(x, 0))))(x)
    return np.asarray(status == GOAL).reshape(n, n, len(targets)).any(-1)


def setup(grid=(24, 24), batch=1024, horizon=30, episodes=100_000):
    (t0, t1), (w0, w1) = WINDOW
    task = HybridTask(DampedPendulum(), uniform_grid([t0, w0], [t1, w1], list(grid)),
                      BoxSampler(jnp.asarray([t0, w0]), jnp.asarray([t1, w1])))
    theta, dtheta = raster(WINDOW, 48)
    points = np.stack(np.meshgrid(theta, dtheta, indexing="ij"), -1).reshape(-1, 2)
    return Setup("damped-pendulum", task, QConfig(batch=batch, horizon=horizon, gamma=0.95),
                 {"theta": theta, "dtheta": dtheta}, points, pumped_up(),
                 f"energy pumping within {LONG} decisions (a lower bound)", episodes,
                 verify_horizon=LONG)


register(Problem(
    name="damped-pendulum", description="swing-up of a damped pendulum with a weak motor",
    system=DampedPendulum, setup=setup, grid_axes=("theta", "dtheta"), default_grid=(24, 24),
    sweep=SweepPlan(grids=(8, 16, 32)),
))
