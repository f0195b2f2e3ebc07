"""Figures of the (multi-surface) bouncing ball: Fig. 6.5 and Fig. 6.12/6.13.

Plots take the data of ``jaxbasin.systems.multi_surface_ball.problem`` (``bouncing_ball_basins``,
``switch_basins_xdx``) and compute nothing.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from jaxbasin.systems.bouncing_ball.plots import (
    REGION_INSIDE,
    REGION_OUTSIDE,
    draw_region,
)


def plot_switch_basins(data):
    """Fig. 6.12/6.13: per subtask (columns), the learned basin over (x, x') of the start
    surface (orange: the next apex falls in a learned goal cell), disconnected (top: goal G)
    and connected (bottom: goal G_red, the cells from which the rest of the sequence can go
    on), with the analytic boundaries (black dashed). ``data`` from
    ``jaxbasin.systems.multi_surface_ball.figures.switch_basins_xdx``. Returns the figure."""
    rows = data["subtasks"]
    x, dx = data["x"], data["dx"]
    fig, axes = plt.subplots(2, len(rows), figsize=(4.0 * len(rows), 7.2), squeeze=False)
    for col, row in enumerate(rows):
        for r, label in enumerate(("disconnected, goal G", "connected, goal G_red")):
            ax = axes[r][col]
            draw_region(ax, x, dx, row["learned"][r])
            for xb, vb in row["boundaries"][r]:
                ax.plot(xb, vb, "k--", lw=0.9)
            if not np.asarray(row["learned"][r]).any():
                ax.text(0.5, 0.5, "empty: no state switches", transform=ax.transAxes,
                        ha="center", va="center", fontsize=9)
            ax.set_title(f"M{row['from']}→{row['to']} {label}", fontsize=10)
            ax.set_xlabel("height x (m)")
            ax.set_ylabel("velocity x' (m/s)")
            ax.set_xlim(x[0], x[-1])
    handles = [Patch(color=REGION_INSIDE, label="learned basin: the next apex lands in a goal cell "
                     "of the M-table"),
               Patch(facecolor=REGION_OUTSIDE, edgecolor="0.6", label="outside the learned basin"),
               Line2D([], [], color="k", ls="--", lw=0.9, label="analytic edge of the basin")]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle(f"multi-surface ball: basins of the switch subtasks ({data['law']} "
                 "restitution law; thesis Fig. 6.12/6.13)", fontsize=11)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return fig
