"""The gridworld's entry of ``jaxbasin reproduce`` (thesis §4.4, Fig. 4.4): the Q-table
after learning against the closed-form optimal values r·γ^(d-1) (d: moves to the goal) and
the greedy moves against the shortest paths.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxbasin.problems.reproduce import (
    Outcome,
    Reproduction,
    at_least,
    basin_checks,
    learn_numbers,
    learn_run,
    learn_settings,
    within,
)

from .readout import greedy_moves


def _gridworld(quick: bool, out: Path) -> Outcome:
    """``jaxbasin learn gridworld`` at its defaults, its values against r·γ^(d-1) and its
    greedy moves against the shortest paths (Fig. 4.4)."""
    exp, summary = learn_run("gridworld", out)
    world = exp.setup.task.system
    cfg = exp.setup.cfg
    data = greedy_moves(exp)
    rows, cols = np.indices((world.rows, world.cols))
    goal = tuple(world.goal)
    # No blocked cells: the shortest path to the goal is the Manhattan distance d, so the
    # optimal values are r γ^(d-1) (the reward on arrival, discounted per move before it).
    dist = np.abs(rows - goal[0]) + np.abs(cols - goal[1])
    free = dist > 0
    exact = float(cfg.reward) * float(cfg.gamma) ** (dist - 1.0)
    err = float(np.abs(data["value"] - exact)[free].max())
    to = (rows + data["move"][..., 0], cols + data["move"][..., 1])
    shorter = (np.abs(to[0] - goal[0]) + np.abs(to[1] - goal[1])) == dist - 1
    on_path = float(shorter[free].mean())
    checks = basin_checks("basin", summary, "breadth-first search", recall=1.0, iou=1.0)[:3]
    checks += [within("max_a Q per cell vs r·γ^(d-1) (d: moves to the goal)", err, 0.0, 1e-3),
               at_least("cells whose greedy move is on a shortest path", on_path, 1.0)]
    return Outcome(
        f"basin IoU {summary['iou']:.3f}; max_a Q within {err:.1e} of r·γ^(d-1); greedy moves "
        f"optimal in {100 * on_path:.0f} % of cells",
        {**learn_numbers(summary), "max_q_error": err, "greedy_optimal_fraction": on_path},
        checks, None, summary["figures"], learn_settings(summary))


GRIDWORLD = Reproduction(
    "gridworld", "Fig. 4.4", "gridworld: Q-table after learning", "§4.4",
    "After learning, max_a Q falls off with the distance to the goal (Fig. 4.4a: the reward "
    "discounted by γ per move) and the greedy actions lead to the goal (Fig. 4.4b).",
    "jaxbasin learn gridworld", _gridworld, systems=("gridworld",))

#: The entries of ``jaxbasin reproduce`` (``Problem.reproductions``).
REPRODUCTIONS = (GRIDWORLD,)
