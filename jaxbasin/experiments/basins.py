"""The thesis's learning experiments (Fig. 4.4, 5.3, 5.5–5.8) as functions returning data.

A ``Setup`` fixes everything a run needs: task (system, grid, start sampler), learning
configuration, the slice on which the basin is read and drawn, and the reference basin on
that slice, computed from the system alone (``jaxbasin.basins.references``).
``run_experiment`` learns and compares; ``jaxbasin.plots`` draws the result; the CLI and the
notebooks call the same two functions.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any

import jax.numpy as jnp
import numpy as np

from jaxbasin.basins.basin import BasinComparison, basin_at_points, compare_masks
from jaxbasin.basins.references import (
    cubic_reference,
    walker_actuated_bound,
    walker_passive_reference,
    walker_pd_reference,
)
from jaxbasin.basins.verified import verified_basin
from jaxbasin.learn.grid import (
    THESIS_WALKER_COUNTS,
    cell_centres,
    thesis_walker_grid,
    uniform_grid,
)
from jaxbasin.learn.qlearning import LearnResult, QConfig, Task, learn
from jaxbasin.learn.sampling import BoxSampler, ListSampler, SliceSampler
from jaxbasin.systems import CompassWalker, CubicLinear, Gridworld, system_parameters
from jaxbasin.systems.base import FAIL, GOAL
from jaxbasin.systems.compass_walker import slice_states
from jaxbasin.systems.gridworld import MOVES

#: Where compass-walker basins are read and drawn (Fig. 5.5–5.8): θ in [0, 0.8], θ' in
#: [-1.2, 0], sampled at the centres of a 96 × 96 raster.
WALKER_WINDOW = ((0.0, 0.8), (-1.2, 0.0))
SLICE_POINTS = 96


@dataclass(frozen=True)
class Setup:
    """A learning experiment, fully specified (see module docstring)."""

    name: str
    task: Task
    cfg: QConfig
    axes: dict[str, np.ndarray]
    slice_states: np.ndarray
    reference: np.ndarray
    reference_name: str
    episodes: int
    extras: dict = field(default_factory=dict)
    #: decisions the verified read-out rolls out (None: the learning horizon)
    verify_horizon: int | None = None

    def settings(self) -> dict:
        """Everything that made the run, for ``summary.json``."""
        cfg = self.cfg
        return {
            "system": self.name,
            "parameters": system_parameters(self.task.system),
            "grid": self.task.grid.describe(),
            "learning": {
                "alpha": float(cfg.alpha), "gamma": float(cfg.gamma),
                "explore": float(cfg.explore), "reward": float(cfg.reward),
                "eps": float(cfg.eps), "init_max": float(cfg.init_max),
                "horizon": cfg.horizon, "batch": cfg.batch,
                "reward_schemes": [list(s) for s in cfg.reward_schemes],
            },
            "reference": self.reference_name,
            **self.extras,
        }


def _raster(window, n):
    (a0, a1), (b0, b1) = window
    return cell_centres(a0, a1, n), cell_centres(b0, b1, n)


def gridworld_setup(rows: int = 5, cols: int = 5, blocked=(), batch: int = 256,
                    episodes: int = 20_000, horizon: int = 20, gamma: float = 0.9) -> Setup:
    """Fig. 4.1–4.4: the gridworld with γ = 0.9 (so values show distance to the goal)."""
    world = Gridworld(rows=rows, cols=cols, blocked=tuple(blocked))
    free = np.asarray(world.free_mask())
    cells = np.array([[r, c] for r in range(rows) for c in range(cols)
                      if free[r, c] and (r, c) != tuple(world.goal)], np.float32)
    grid = uniform_grid([-0.5, -0.5], [rows - 0.5, cols - 0.5], [rows, cols])
    cfg = QConfig(batch=batch, horizon=horizon, gamma=gamma, alpha=0.5, explore=0.3)
    all_cells = np.array([[r, c] for r in range(rows) for c in range(cols)], np.float32)
    # Q is learned for the cells an agent acts from, so the goal cell itself is left out of
    # the reference (its table row is never updated).
    reference = _gridworld_reachable(world)
    reference[tuple(world.goal)] = False
    return Setup("gridworld", Task(world, grid, ListSampler(jnp.asarray(cells))), cfg,
                 {"row": np.arange(rows), "col": np.arange(cols)}, all_cells,
                 reference, "breadth-first search from the goal (goal cell excluded)", episodes,
                 {"gamma": gamma, "horizon": horizon})


def _gridworld_reachable(world: Gridworld) -> np.ndarray:
    """Free cells connected to the goal (the gridworld's true basin), by BFS; (rows, cols)."""
    free = np.asarray(world.free_mask())
    seen = np.zeros_like(free)
    todo = deque([tuple(world.goal)])
    seen[world.goal] = True
    while todo:
        r, c = todo.popleft()
        for dr, dc in MOVES:
            n = (r + dr, c + dc)
            if 0 <= n[0] < world.rows and 0 <= n[1] < world.cols and free[n] and not seen[n]:
                seen[n] = True
                todo.append(n)
    return seen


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
    x1, x2 = _raster(((-2.0, 2.0), (-2.0, 2.0)), 2 * max(counts))
    mesh = np.stack(np.meshgrid(x1, x2, indexing="ij"), axis=-1).reshape(-1, 2)
    reference = cubic_reference(cubic, mesh[:, 0], mesh[:, 1]).reshape(len(x1), len(x2))
    name = ("analytic: x1 > 0" if passive else
            f"exact: max push u = {umax:g} against the sink square, no time limit")
    return Setup("cubic", Task(cubic, grid, sampler), cfg, {"x1": x1, "x2": x2}, mesh,
                 reference, name, episodes,
                 {"interval": float(cubic.interval), "substeps": cubic.substeps,
                  "horizon": horizon, "passive": passive, "verify_horizon": verify_horizon},
                 verify_horizon=verify_horizon)


def walker_setup(passive: bool = False, counts=THESIS_WALKER_COUNTS, batch: int = 65536,
                 episodes: int | None = None, horizon: int = 10, slope: float = 0.009,
                 lift_off: bool = True, substeps: int = 4, explore: float = 0.2,
                 points: int = SLICE_POINTS) -> Setup:
    """Fig. 5.5b (passive, ~10^4 episodes) and 5.6b/5.7 (actuated, 19 torques on ±15,
    5·10^6 ten-decision episodes) on the thesis grid. Episodes start uniformly on the
    double-stance slice θ in [0, 1], θ' in [-1.5, 0]. The reference is the passive one-step
    basin by simulation, or the actuated bound (``walker_actuated_bound``)."""
    torques = (0.0,) if passive else None
    kwargs = {"slope": slope, "lift_off": lift_off, "substeps": substeps}
    walker = CompassWalker(torques=torques, **kwargs) if passive else CompassWalker(**kwargs)
    if episodes is None:
        episodes = 10_000 if passive else 5_000_000
    grid = thesis_walker_grid(tuple(counts))
    sampler = SliceSampler(jnp.asarray([0.0, -1.5]), jnp.asarray([1.0, 0.0]),
                           walker.slice_to_state)
    cfg = QConfig(batch=min(batch, max(episodes, 1)), horizon=horizon, explore=explore)
    theta, dtheta = _raster(WALKER_WINDOW, points)
    th, dth = np.meshgrid(theta, dtheta, indexing="ij")
    states = slice_states(walker, th, dth)
    if passive:
        reference = walker_passive_reference(walker, th, dth)
        ref_name = "passive one-step basin by simulation (RK4, h = 0.02)"
    else:
        reference = walker_actuated_bound(walker, th, dth)
        ref_name = "actuated bound (Wisse et al. 2005, eqs. 3.1-3.3 with slope)"
    extras = {"slope": float(walker.slope), "interval": float(walker.interval),
              "substeps": walker.substeps, "horizon": horizon, "lift_off": walker.lift_off,
              "passive": passive}
    return Setup("compass-walker", Task(walker, grid, sampler), cfg,
                 {"theta": theta, "dtheta": dtheta}, states, reference, ref_name, episodes,
                 extras)


@dataclass
class Experiment:
    """A finished run: the setup, the learning result, and the basin read on the slice two
    ways: ``mask`` (max_a Q > eps, the thesis's Conjecture 5.1) and ``verified`` (points
    from which some first action and then the greedy policy reach the goal in simulation,
    ``jaxbasin.basins.verified``), each with its comparison against the reference."""

    setup: Setup
    result: LearnResult
    mask: np.ndarray
    value: np.ndarray
    comparison: BasinComparison
    extras: dict[str, Any] = field(default_factory=dict)
    verified: np.ndarray | None = None
    verified_comparison: BasinComparison | None = None

    def summary(self) -> dict:
        r = self.result
        return {
            **self.setup.settings(),
            "episodes": r.episodes,
            "batch": self.setup.cfg.batch,
            "seconds": r.seconds,
            "compile_seconds": r.compile_seconds,
            "episodes_per_s": r.episodes_per_s,
            "basin_cells": int((np.asarray(r.q[0]).max(-1) > self.setup.cfg.eps).sum()),
            "slice_points_in_basin": int(self.mask.sum()),
            **{k: v for k, v in self.comparison.as_dict().items()},
            **({"verified": {"slice_points_in_basin": int(self.verified.sum()),
                             **self.verified_comparison.as_dict()}}
               if self.verified is not None else {}),
            "interrupted": r.interrupted,
        }


def read_slice(setup: Setup, q) -> tuple[np.ndarray, np.ndarray]:
    """Learned basin mask and max-Q values on the setup's slice points (axes' shape)."""
    shape = tuple(len(a) for a in setup.axes.values())
    cells = np.asarray(setup.task.grid.cell_index(jnp.asarray(setup.slice_states,
                                                              jnp.float32)))
    value = np.asarray(q[0]).max(-1)[cells].reshape(shape)
    mask = basin_at_points(q, setup.cfg.eps, setup.task.grid, setup.slice_states)
    return _slice_mask(setup, mask), value


def _slice_mask(setup: Setup, points) -> np.ndarray:
    """A basin read-out at the slice points (P,) in the axes' shape. The gridworld's goal
    cell is left out: its table row is never updated (as in its reference)."""
    mask = np.asarray(points, bool).reshape(tuple(len(a) for a in setup.axes.values()))
    if setup.name == "gridworld":
        mask[tuple(setup.task.system.goal)] = False
    return mask


def read_verified(setup: Setup, q) -> np.ndarray:
    """The verified basin on the setup's slice points (axes' shape): some first action, then
    the greedy policy of table 0, reaches the goal within ``setup.verify_horizon`` decisions
    (default: the learning horizon) in simulation."""
    horizon = setup.verify_horizon or setup.cfg.horizon
    return _slice_mask(setup, verified_basin(setup.task, q, setup.slice_states, horizon))


def finish_experiment(setup: Setup, result: LearnResult, verify: bool = True) -> Experiment:
    """Read a finished run's basin on the slice (both read-outs unless ``verify`` is False)
    and compare each with the setup's reference."""
    mask, value = read_slice(setup, result.q)
    exp = Experiment(setup, result, mask, value, compare_masks(mask, setup.reference))
    if verify:
        exp.verified = read_verified(setup, result.q)
        exp.verified_comparison = compare_masks(exp.verified, setup.reference)
    return exp


def run_experiment(setup: Setup, episodes: int | None = None, seed: int = 0,
                   verify: bool = True, **learn_kwargs) -> Experiment:
    """Learn the setup's task, read the basin on its slice, compare with the reference
    (``finish_experiment``)."""
    episodes = setup.episodes if episodes is None else episodes
    result = learn(setup.task, setup.cfg, episodes, seed=seed, **learn_kwargs)
    return finish_experiment(setup, result, verify)


def pd_basins(walker: CompassWalker | None = None, gains=(25.0, 50.0, 100.0),
              points: int = SLICE_POINTS) -> dict:
    """Fig. 5.8: basins of the PD swing-leg controller, by simulation, on the slice window,
    with the actuated bound for comparison."""
    walker = walker or CompassWalker()
    theta, dtheta = _raster(WALKER_WINDOW, points)
    th, dth = np.meshgrid(theta, dtheta, indexing="ij")
    return {
        "theta": theta, "dtheta": dtheta,
        "bound": walker_actuated_bound(walker, th, dth),
        "basins": {float(k): walker_pd_reference(walker, k, th, dth) for k in gains},
    }


SETUPS = {"gridworld": gridworld_setup, "cubic": cubic_setup, "compass-walker": walker_setup}
