"""Gridworld navigation (thesis §4.4, Fig. 4.1–4.4; docs/systems.md).

An agent on a ``rows × cols`` grid moves N, W, S or E; a move into the boundary or into a
blocked cell leaves it in place; arriving in the goal cell ends the episode with status GOAL
(the only reward). The state is ``x = (row, col)`` as floats (row 0 is the top/north row), so
the same learners and grids serve it and the continuous systems. A discrete system supplies
``move`` in place of a vector field (``jaxbasin.tasks.DiscreteTask``).
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import GOAL, RUNNING

#: Moves (d_row, d_col) for the actions N, W, S, E in this order.
MOVES = ((-1, 0), (0, -1), (1, 0), (0, 1))


@pytree_dataclass
class Gridworld:
    """Gridworld parameters (all static: they shape the table).

    Args:
      rows, cols: grid size, each >= 1 with at least two free cells.
      goal: (row, col) of the goal cell; default the centre.
      blocked: cells the agent cannot enter.
    """

    rows: int = static_field(5)
    cols: int = static_field(5)
    goal: tuple[int, int] | None = static_field(None)
    blocked: tuple[tuple[int, int], ...] = static_field(())

    n_state = 2
    state_names = ("row", "col")

    def __post_init__(self):
        for name in ("rows", "cols"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if self.rows * self.cols < 2:
            raise ValueError(f"the grid must have at least 2 cells, got {self.rows}x{self.cols}")
        if self.goal is None:
            object.__setattr__(self, "goal", (self.rows // 2, self.cols // 2))
        inside = lambda c: 0 <= c[0] < self.rows and 0 <= c[1] < self.cols  # noqa: E731
        if not inside(self.goal):
            raise ValueError(f"goal must lie in the {self.rows}x{self.cols} grid, got {self.goal}")
        for c in self.blocked:
            if not inside(c):
                raise ValueError(f"blocked cell {c} lies outside the grid")
        if tuple(self.goal) in {tuple(c) for c in self.blocked}:
            raise ValueError(f"the goal {self.goal} cannot be blocked")

    @property
    def actions(self):
        return jnp.arange(4)

    def free_mask(self):
        """(rows, cols) bool: cells the agent may occupy."""
        m = jnp.ones((self.rows, self.cols), bool)
        for r, c in self.blocked:
            m = m.at[r, c].set(False)
        return m

    def move(self, x, action):
        """One move from ``x = (row, col)``: (x', status), status GOAL on arriving in the
        goal cell (a decision of ``jaxbasin.tasks.DiscreteTask``)."""
        moves = jnp.asarray(MOVES, x.dtype)
        target = x + moves[action]
        r, c = target[0].astype(jnp.int32), target[1].astype(jnp.int32)
        inside = (r >= 0) & (r < self.rows) & (c >= 0) & (c < self.cols)
        free = self.free_mask()[jnp.clip(r, 0, self.rows - 1), jnp.clip(c, 0, self.cols - 1)]
        x_new = jnp.where(inside & free, target, x)
        at_goal = (x_new[0] == self.goal[0]) & (x_new[1] == self.goal[1])
        return x_new, jnp.where(at_goal, GOAL, RUNNING).astype(jnp.int32)
