"""The gridworld's figure (thesis Fig. 4.4): learned values and greedy moves."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch

from jaxbasin.plots.figures import (
    GOAL_COLOUR,
    NEVER_CREDITED,
)


def plot_gridworld(value, move, goal, eps: float = 0.01, system: str = "gridworld"):
    """Fig. 4.4: max_a Q per cell with its number (a) and the greedy move as an arrow (b).

    ``value`` (rows, cols) max_a Q, ``move`` (rows, cols, 2) the greedy move (d_row, d_col),
    ``goal`` (row, col). The goal cell (its table row is never updated) is drawn white and
    marked G; cells with max_a Q <= ``eps`` (never credited) grey, without a number or an
    arrow. Returns the figure."""
    value = np.asarray(value, float)
    rows, cols = value.shape
    goal = tuple(int(g) for g in goal)
    credited = value > eps
    credited[goal] = False
    shown = np.where(credited, value, np.nan)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9.5, 4.6))
    cmap = plt.get_cmap("viridis").with_extremes(bad=NEVER_CREDITED)
    im = a1.imshow(shown, cmap=cmap)
    fig.colorbar(im, ax=a1, label="learned value of the cell: max over actions of Q\n"
                 f"(discounted goal reward, no unit; grey: <= eps = {eps:g})", shrink=0.85)
    a1.add_patch(plt.Rectangle((goal[1] - 0.5, goal[0] - 0.5), 1, 1, color=GOAL_COLOUR))
    lo, hi = (np.nanmin(shown), np.nanmax(shown)) if credited.any() else (0.0, 1.0)
    for r in range(rows):
        for c in range(cols):
            if (r, c) == goal:
                a1.text(c, r, "G", ha="center", va="center", fontsize=12)
            elif credited[r, c]:
                bright = (value[r, c] - lo) > 0.6 * (hi - lo)
                a1.text(c, r, f"{value[r, c]:.2f}", ha="center", va="center", fontsize=9,
                        color="black" if bright else "white")
    a1.set_title(f"{system}: max_a Q per cell (thesis Fig. 4.4a)", fontsize=10)
    at_goal = np.zeros_like(credited)
    at_goal[goal] = True
    a2.imshow(np.where(credited | at_goal, 0.0, np.nan),
              cmap=ListedColormap(["white"]).with_extremes(bad=NEVER_CREDITED), vmin=0,
              vmax=1)
    for r in range(rows):
        for c in range(cols):
            if (r, c) == goal:
                a2.text(c, r, "G", ha="center", va="center", fontsize=12)
                continue
            if not credited[r, c]:
                continue
            dr, dc = move[r, c]
            a2.arrow(c - 0.25 * dc, r - 0.25 * dr, 0.4 * dc, 0.4 * dr, head_width=0.15,
                     length_includes_head=True, color="k")
    a2.set_title(f"{system}: greedy action per cell (thesis Fig. 4.4b)", fontsize=10)
    for a in (a1, a2):
        a.set_xticks(range(cols))
        a.set_yticks(range(rows))
        a.set_xlabel("column")
        a.set_ylabel("row")
    handles = [Patch(facecolor=GOAL_COLOUR, edgecolor="k", label="G: the goal cell")]
    if (~credited).sum() > 1:
        handles.append(Patch(color=NEVER_CREDITED, label="never credited: max_a Q <= eps"))
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8,
               frameon=False)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return fig
