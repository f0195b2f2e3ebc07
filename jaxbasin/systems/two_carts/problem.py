"""The two carts as a problem (thesis §2.4.1, Fig. 2.5-2.10): listed by ``jaxbasin systems``,
benchmarked against their NumPy twin, and a small learning task (``carts_task``) for the
time-stepped decision-task tests. The run is ``simulate``, its reference ``exact``.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxbasin.core.grid import uniform_grid
from jaxbasin.core.system import FAIL, GOAL, RUNNING
from jaxbasin.learn.sampling import BoxSampler
from jaxbasin.problems.problem import BenchPlan, Problem
from jaxbasin.problems.registry import register
from jaxbasin.simulate import timestepping as ts
from jaxbasin.tasks.timestepped import TimeSteppedTask

from .bench import SWEEPS_OPTION
from .commands import SIMULATE_PLAN
from .dynamics import TwoCarts
from .reproduce import REPRODUCTIONS

# -- the exact event-driven reference ---------------------------------------------------


def _bench(batches, devices, repeats, **kw):
    from .bench import bench_two_carts

    return bench_two_carts(batches, devices, repeats, **kw)


PROBLEM = register(Problem(
    name="two-carts",
    order=60,
    simulate=SIMULATE_PLAN,
    reproductions=REPRODUCTIONS,
    description="two carts on springs against a wall, Moreau time-stepping (§2.4.1; "
                "jaxbasin simulate two-carts)",
    system=TwoCarts,
    engine="simulate",
    bench=BenchPlan(runner=_bench, batches=(4096, 16384), episodes=1000,
                    options=(SWEEPS_OPTION,)),
))


def carts_task(forces=(-2.0, 0.0, 2.0), dt: float = 1e-2, steps: int = 25,
               counts=(6, 6, 5, 5), band=(0.6, 1.0), speed: float = 0.3):
    """A learning task on the time-stepped two carts (issue 14): push cart 2 with one of
    ``forces`` (N) for ``steps`` Moreau steps of ``dt`` per decision, to bring cart 1 into
    the band ``band[0] <= x1 <= band[1]`` with ``|x1'| < speed`` (GOAL) without touching
    the wall again (a wall impulse, or x1 > 1.5: FAIL). Episodes start at rest with x1, x2
    uniform on [0.05, 0.5]; cells over (x1, x2, x1', x2') on [0, 1.5] × [0, 1.7] × [-2, 2]².
    One frictionless contact: one Gauss–Seidel sweep is exact (``TimeStepSettings``)."""
    lo, hi = float(band[0]), float(band[1])

    def outcome(state):
        x1, v1 = state.q[0], state.v[0]
        goal = (x1 >= lo) & (x1 <= hi) & (jnp.abs(v1) < speed)
        fail = (state.impulse_n[0] > 0) | (x1 > 1.5)
        return jnp.where(fail, FAIL, jnp.where(goal, GOAL, RUNNING)).astype(jnp.int32)

    controls = jnp.asarray([[0.0, f] for f in forces], jnp.float32)
    grid = uniform_grid([0.0, 0.0, -2.0, -2.0], [1.5, 1.7, 2.0, 2.0], list(counts))
    sampler = BoxSampler(jnp.asarray([0.05, 0.05, 0.0, 0.0]), jnp.asarray([0.5, 0.5, 0.0, 0.0]))
    return TimeSteppedTask(TwoCarts(), ts.TimeStepSettings(dt=dt, iterations=1), controls,
                           grid, sampler, outcome, steps=steps)
