"""The compass-walker problem (thesis §2.3.1, §5.2.1, Fig. 5.5–5.8; docs/systems.md): the
simplest walker on slope γ with a hip torque, learned at fixed 0.1 s decisions on the
thesis's 24×24×17×17 grid; basins read on the double-stance slice (θ, θ') and compared with
the passive one-step basin (simulated) or the actuated bound of Wisse et al. (2005); the PD
swing-leg basins (Fig. 5.8) as an extra analysis.
"""

from __future__ import annotations

import time

import jax.numpy as jnp
import numpy as np

from jaxbasin.basins.basin import compare_masks
from jaxbasin.learn.config import QConfig
from jaxbasin.learn.sampling import SliceSampler
from jaxbasin.problems.problem import BenchPlan, Problem, SweepPlan, readout_point_bytes
from jaxbasin.problems.registry import register
from jaxbasin.problems.setup import Setup, raster
from jaxbasin.tasks import HybridTask

from .bench import BENCH_OPTIONS
from .commands import GAIT_PLAN, TRANSITIONS_PLAN
from .dynamics import CompassWalker, slice_states
from .grid import (
    THESIS_WALKER_COUNTS,
    THESIS_WALKER_HALF_WIDTHS,
    thesis_walker_grid,
)
from .numba_twin import numba_baseline
from .numpy_twin import numpy_baseline
from .reference import (
    walker_actuated_bound,
    walker_passive_reference,
    walker_pd_reference,
)
from .reproduce import REPRODUCTIONS
from .scipy_twin import scipy_baseline

#: Where compass-walker basins are read and drawn (Fig. 5.5–5.8): θ in [0, 0.8], θ' in
#: [-1.2, 0], sampled at the centres of a 96 × 96 raster.
WALKER_WINDOW = ((0.0, 0.8), (-1.2, 0.0))
SLICE_POINTS = 96
LABELS = {"theta": "θ (rad)", "dtheta": "θ' (rad/τ)"}


def pd_basins(walker: CompassWalker | None = None, gains=(25.0, 50.0, 100.0),
              points: int = SLICE_POINTS) -> dict:
    """Fig. 5.8: basins of the PD swing-leg controller, by simulation, on the slice window,
    with the actuated bound for comparison."""
    walker = walker or CompassWalker()
    theta, dtheta = raster(WALKER_WINDOW, points)
    th, dth = np.meshgrid(theta, dtheta, indexing="ij")
    return {
        "theta": theta, "dtheta": dtheta,
        "bound": walker_actuated_bound(walker, th, dth),
        "basins": {float(k): walker_pd_reference(walker, k, th, dth) for k in gains},
    }



def slice_reference(walker: CompassWalker, points: int, passive: bool):
    """The read-out raster on the double-stance slice (``points`` × ``points`` over
    ``WALKER_WINDOW``) and the ODE walker's reference basin on it: the passive one-step
    basin by simulation, or the actuated bound. Returns ``(theta (P,), dtheta (P,), th,
    dth (P, P) meshgrid, reference (P, P) bool, its name)``; shared by the three-contact
    walker's setup (``jaxbasin.systems.compass_contact.problem``)."""
    theta, dtheta = raster(WALKER_WINDOW, points)
    th, dth = np.meshgrid(theta, dtheta, indexing="ij")
    if passive:
        return (theta, dtheta, th, dth, walker_passive_reference(walker, th, dth),
                "passive one-step basin by simulation (RK4, h = 0.02)")
    return (theta, dtheta, th, dth, walker_actuated_bound(walker, th, dth),
            "actuated bound (Wisse et al. 2005, eqs. 3.1-3.3 with slope)")


def walker_setup(passive: bool = False, counts=THESIS_WALKER_COUNTS, batch: int = 65536,
                 episodes: int | None = None, horizon: int = 10, explore: float = 0.2,
                 points: int = SLICE_POINTS, **walker) -> Setup:
    """Fig. 5.5b (passive, ~10^4 episodes) and 5.6b/5.7 (actuated, 19 torques on ±15,
    5·10^6 ten-decision episodes) on the thesis grid. Episodes start uniformly on the
    double-stance slice θ in [0, 1], θ' in [-1.5, 0]. The reference is the passive one-step
    basin by simulation, or the actuated bound (``walker_actuated_bound``). ``walker``:
    parameters of the ``CompassWalker`` (slope, interval, substeps, lift_off, ...; its
    defaults otherwise)."""
    walker = CompassWalker(**({"torques": (0.0,)} if passive else {}), **walker)
    if episodes is None:
        episodes = 10_000 if passive else 5_000_000
    grid = thesis_walker_grid(tuple(counts))
    sampler = SliceSampler(jnp.asarray([0.0, -1.5]), jnp.asarray([1.0, 0.0]),
                           walker.slice_to_state)
    cfg = QConfig(batch=min(batch, max(episodes, 1)), horizon=horizon, explore=explore)
    theta, dtheta, th, dth, reference, ref_name = slice_reference(walker, points, passive)
    states = slice_states(walker, th, dth)
    extras = {"slope": float(walker.slope), "interval": float(walker.interval),
              "substeps": walker.substeps, "horizon": horizon, "lift_off": walker.lift_off,
              "passive": passive}
    return Setup("compass-walker", HybridTask(walker, grid, sampler), cfg,
                 {"theta": theta, "dtheta": dtheta}, states, reference, ref_name, episodes,
                 extras, labels=LABELS)


def _setup(grid=None, passive=False, batch=None, horizon=None, episodes=None) -> Setup:
    kw = {k: v for k, v in (("counts", grid), ("batch", batch), ("horizon", horizon),
                            ("episodes", episodes)) if v is not None}
    if passive and batch is None:
        kw["batch"] = 256  # 10^4 episodes need enough rounds for values to travel back
    return walker_setup(passive=passive, **kw)


def sweep_counts(n: int) -> tuple[int, int, int, int]:
    """The sweep's grid with n cells on θ and φ: θ', φ' get round(17 n / 24) cells, kept
    odd so that 0 stays inside a cell as in the thesis grid."""
    v = max(1, round(17 * n / 24))
    v += (v + 1) % 2  # odd
    return (n, n, v, v)


def _start_cells(counts) -> int:
    # cells of the sampled slice window θ in [0, 1], θ' in [-1.5, 0] (about)
    n = counts[0]
    return max(1, int(n * 1.0 / (2 * THESIS_WALKER_HALF_WIDTHS[0]) * n)) * \
        max(1, counts[2] // 2)


def _sweep_setup(counts, batch=None) -> Setup:
    return walker_setup(counts=counts, **({"batch": batch} if batch is not None else {}))


def _bench_setup(batch, horizon=None, **walker) -> Setup:
    """The thesis run's setup at ``batch`` (episodes = batch), with walker parameters
    ``walker`` (slope, interval, substeps) as given."""
    return walker_setup(batch=batch, episodes=batch, horizon=10 if horizon is None else horizon,
                        **{k: v for k, v in walker.items() if v is not None})


def _footprint(counts, passive):
    return 1, 1 if passive else 19, SLICE_POINTS ** 2, readout_point_bytes(4, 4)


def pd_extra(experiment, out):
    """Fig. 5.8 beside an actuated run: the PD swing-leg basins, compared with the
    reference, and their figure over the learned basin."""
    from jaxbasin.plots import save_figure

    from .plots import plot_pd_basins

    setup = experiment.setup
    if setup.extras.get("passive"):
        return {}, []
    t0 = time.perf_counter()
    pd = pd_basins(setup.task.system)
    path = save_figure(plot_pd_basins(pd, learned=experiment.mask,
                                      labels=(LABELS["theta"], LABELS["dtheta"])),
                       out, "pd_basins.png")
    summary = {"pd_basins": {str(k): compare_masks(v, setup.reference).as_dict()
                             for k, v in pd["basins"].items()},
               "pd_seconds": time.perf_counter() - t0}
    return summary, [path]


PROBLEM = register(Problem(
    name="compass-walker",
    order=30,
    gait=GAIT_PLAN, transitions=TRANSITIONS_PLAN,
    reproductions=REPRODUCTIONS,
    description="point-mass-hip walker on slope γ with hip torque (§2.3.1, §5.2.1)",
    system=CompassWalker,
    setup=_setup,
    grid_axes=("theta", "phi", "dtheta", "dphi"),
    default_grid=THESIS_WALKER_COUNTS,
    named_grids={"thesis": THESIS_WALKER_COUNTS},
    variants=("passive",),
    sweep=SweepPlan(counts=sweep_counts, start_cells=_start_cells,
                    cell_size=lambda n: 2 * THESIS_WALKER_HALF_WIDTHS[0] / n,
                    setup=_sweep_setup, grids=(12, 24, 36, 48), episodes_per_cell=1000),
    bench=BenchPlan(_bench_setup, batches=(65536,), episodes=1 << 21, numpy=numpy_baseline,
                    scipy=scipy_baseline, scipy_episodes=200, options=BENCH_OPTIONS,
                    default=True, numba=numba_baseline),
    footprint=_footprint,
    extras=pd_extra,
    labels=LABELS,
))
