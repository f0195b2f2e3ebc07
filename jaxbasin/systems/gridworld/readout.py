"""The gridworld's read-out of a learned Q-table (thesis §4.4, Fig. 4.4): the value and the
greedy move of every cell, for its figure and its ``jaxbasin reproduce`` entry."""

from __future__ import annotations

import numpy as np

from .dynamics import MOVES


def greedy_moves(experiment) -> dict:
    """Fig. 4.4's data: max_a Q per cell (rows, cols), the greedy move (d_row, d_col) per
    cell (rows, cols, 2) and the goal cell."""
    q = np.asarray(experiment.result.q[0])
    world = experiment.setup.task.system
    shape = (world.rows, world.cols)
    return {"value": q.max(-1).reshape(shape),
            "move": np.asarray(MOVES)[q.argmax(-1)].reshape(shape + (2,)),
            "goal": tuple(world.goal)}
