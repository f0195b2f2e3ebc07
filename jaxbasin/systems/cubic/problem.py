"""The cubic-linear problem (thesis §5.1.1, Fig. 5.1–5.3; docs/systems.md): x1' = -x1 (x1 + a)
(x1 - a) + u, x2' = -x2 on [-2, 2]², goal near (a, 0), sink near (-a, 0); two tables (goal,
sink). References in closed form (``jaxbasin.systems.compass_walker.reference.cubic_reference``).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jaxbasin.core.grid import uniform_grid
from jaxbasin.core.system import FAIL, GOAL
from jaxbasin.learn.config import QConfig
from jaxbasin.learn.sampling import BoxSampler
from jaxbasin.problems.problem import BenchPlan, Problem, SweepPlan, readout_point_bytes
from jaxbasin.problems.registry import register
from jaxbasin.problems.setup import Setup, raster
from jaxbasin.tasks import HybridTask

from .commands import TRANSITIONS_PLAN
from .dynamics import CubicLinear
from .numpy_twin import numpy_baseline
from .reference import cubic_reference
from .reproduce import REPRODUCTIONS
from .scipy_twin import scipy_baseline

LABELS = {"x1": "x1", "x2": "x2"}


def cubic_setup(passive: bool = True, counts=(40, 40), batch: int = 4096,
                episodes: int = 400_000, horizon: int = 20, umax: float = 0.5,
                levels: int = 5, gamma: float = 0.95, verify_horizon: int = 40) -> Setup:
    """Fig. 5.3: simulation 1 (passive) or 2 (controlled, ``levels`` inputs on ±umax) on a
    uniform grid over [-2, 2]²; two tables: the goal (a, 0) and the sink (-a, 0).

    γ = 0.95 (ours): with γ = 1 every action whose successor cell is still in the basin has
    the same value, so the greedy policy is no controller (it dithers near the saddle, and
    the verified read-out found 6.6 % of the basin); with γ < 1 values rank actions by the
    decisions still needed. Paths from the far side of the window take up to ~40 decisions
    (10 time units) under maximum push, longer than the 20-decision episodes (values still
    travel back: truncated episodes bootstrap), so the verified read-out rolls out
    ``verify_horizon`` = 40 decisions."""
    controls = (0.0,) if passive else tuple(np.linspace(-umax, umax, levels).tolist())
    cubic = CubicLinear(controls=controls)
    grid = uniform_grid([-2.0, -2.0], [2.0, 2.0], list(counts))
    sampler = BoxSampler(jnp.asarray([-2.0, -2.0]), jnp.asarray([2.0, 2.0]))
    cfg = QConfig(batch=batch, horizon=horizon, gamma=gamma,
                  reward_schemes=((GOAL,), (FAIL,)))
    x1, x2 = raster(((-2.0, 2.0), (-2.0, 2.0)), 2 * max(counts))
    mesh = np.stack(np.meshgrid(x1, x2, indexing="ij"), axis=-1).reshape(-1, 2)
    reference = cubic_reference(cubic, mesh[:, 0], mesh[:, 1]).reshape(len(x1), len(x2))
    name = ("analytic: x1 > 0" if passive else
            f"exact: max push u = {umax:g} against the sink square, no time limit")
    return Setup("cubic", HybridTask(cubic, grid, sampler), cfg, {"x1": x1, "x2": x2}, mesh,
                 reference, name, episodes,
                 {"interval": float(cubic.interval), "substeps": cubic.substeps,
                  "horizon": horizon, "passive": passive, "verify_horizon": verify_horizon},
                 verify_horizon=verify_horizon, labels=LABELS)


def _setup(grid=None, passive=False, batch=None, horizon=None, episodes=None) -> Setup:
    kw = {k: v for k, v in (("counts", grid), ("batch", batch), ("horizon", horizon),
                            ("episodes", episodes)) if v is not None}
    return cubic_setup(passive=passive, **kw)


def _sweep_setup(counts, batch=None) -> Setup:
    # umax 0.3 (< 0.385): the basin keeps a boundary inside the window to converge to
    return cubic_setup(passive=False, counts=counts, umax=0.3,
                       **({"batch": batch} if batch is not None else {}))


def _bench_setup(batch, horizon=None):
    return cubic_setup(passive=False, batch=batch, episodes=batch,
                       **({} if horizon is None else {"horizon": horizon}))


def _footprint(counts, passive):
    # two tables; the reference raster has twice the finest count per axis (float64 mesh)
    return 2, 1 if passive else 5, (2 * max(counts)) ** 2, readout_point_bytes(2, 3)


PROBLEM = register(Problem(
    name="cubic",
    order=20,
    transitions=TRANSITIONS_PLAN,
    reproductions=REPRODUCTIONS,
    description="x1' = -x1(x1+a)(x1-a) + u, x2' = -x2; goal near (a, 0) (§5.1.1)",
    system=CubicLinear,
    setup=_setup,
    grid_axes=("x1", "x2"),
    default_grid=(40, 40),
    variants=("passive",),
    sweep=SweepPlan(counts=lambda n: (n, n), start_cells=lambda counts: counts[0] * counts[1],
                    cell_size=lambda n: 4.0 / n, setup=_sweep_setup, grids=(12, 24, 48, 96),
                    episodes_per_cell=200),
    bench=BenchPlan(_bench_setup, batches=(16384,), episodes=1 << 19, numpy=numpy_baseline,
                    scipy=scipy_baseline, scipy_episodes=300),
    footprint=_footprint,
    labels=LABELS,
))
