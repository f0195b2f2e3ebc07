"""The gridworld problem (thesis §4.4, Fig. 4.1–4.4; docs/systems.md): navigation to the
centre cell with moves N/W/S/E, learned with γ = 0.9 so that values show the distance to the
goal; the reference is a breadth-first search from the goal.
"""

from __future__ import annotations

import math
from collections import deque

import jax.numpy as jnp
import numpy as np

from jaxbasin.core.grid import uniform_grid
from jaxbasin.learn.config import QConfig
from jaxbasin.learn.sampling import ListSampler
from jaxbasin.problems.problem import BenchPlan, Problem, readout_point_bytes
from jaxbasin.problems.registry import register
from jaxbasin.problems.setup import Setup
from jaxbasin.problems.transitions import LEARNING_TABLE_PLAN
from jaxbasin.tasks import DiscreteTask

from .dynamics import MOVES, Gridworld
from .readout import greedy_moves
from .reproduce import REPRODUCTIONS

GAMMA = 0.9


def gridworld_setup(rows: int = 5, cols: int = 5, blocked=(), batch: int = 256,
                    episodes: int = 20_000, horizon: int = 20, gamma: float = GAMMA) -> Setup:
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
    reference = reachable(world)
    reference[tuple(world.goal)] = False
    excluded = np.zeros((rows, cols), bool)
    excluded[tuple(world.goal)] = True
    return Setup("gridworld", DiscreteTask(world, grid, ListSampler(jnp.asarray(cells))), cfg,
                 {"row": np.arange(rows), "col": np.arange(cols)}, all_cells,
                 reference, "breadth-first search from the goal (goal cell excluded)", episodes,
                 {"gamma": gamma, "horizon": horizon}, excluded=excluded)


def reachable(world: Gridworld) -> np.ndarray:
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


def _figures(experiment, out) -> list[str]:
    from jaxbasin.plots import save_figure

    from .plots import plot_gridworld

    return [save_figure(plot_gridworld(**greedy_moves(experiment)), out, "gridworld.png")]


def _setup(grid=None, batch=None, horizon=None, episodes=None) -> Setup:
    kw = {k: v for k, v in (("batch", batch), ("horizon", horizon), ("episodes", episodes))
          if v is not None}
    if grid is not None:
        kw["rows"], kw["cols"] = grid
    return gridworld_setup(**kw)


def _check(options) -> None:
    grid = options["grid"]
    if grid is not None and grid[0] * grid[1] < 2:
        raise ValueError(f"--grid for the gridworld needs at least 2 cells (the goal and a "
                         f"cell to start from), got {','.join(map(str, grid))}")
    horizon = options["horizon"]
    cfg = QConfig()
    longest = int(np.floor(np.log(cfg.eps / cfg.reward) / np.log(GAMMA) - 1e-9))
    if horizon is not None and horizon > longest:
        raise ValueError(f"--horizon {horizon}: with the gridworld's gamma = {GAMMA} a reward "
                         f"more than {longest} decisions away is worth less than eps = "
                         f"{cfg.eps}; give --horizon 1..{longest}")


def _bench_setup(batch, horizon=None):
    return gridworld_setup(batch=batch, episodes=batch,
                           **({} if horizon is None else {"horizon": horizon}))


def _footprint(counts, passive):
    return 1, 4, math.prod(counts), \
        readout_point_bytes(2, 1, itemsize=4) + 2 * 8  # int32 states; the BFS's float64 pair


PROBLEM = register(Problem(
    name="gridworld",
    order=10,
    transitions=LEARNING_TABLE_PLAN,
    reproductions=REPRODUCTIONS,
    description="5x5 navigation to the centre cell, actions N/W/S/E (§4.4)",
    system=Gridworld,
    setup=_setup,
    grid_axes=("rows", "cols"),
    default_grid=(5, 5),
    check=_check,
    footprint=_footprint,
    figures=_figures,
    bench=BenchPlan(_bench_setup, batches=(1024,), episodes=1 << 17),
    labels={"row": "row", "col": "column"},
))
