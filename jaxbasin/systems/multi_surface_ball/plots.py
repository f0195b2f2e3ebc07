"""Figures of the (multi-surface) bouncing ball: Fig. 6.5 and Fig. 6.12/6.13.

Plots take the data of ``jaxbasin.systems.multi_surface_ball.problem`` (``bouncing_ball_basins``,
``switch_basins_xdx``) and compute nothing.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

#: A basin drawn as a region: outside, inside.
_REGION = ListedColormap(["#fdf1e4", "#e6550d"])
_INSIDE, _OUTSIDE = _REGION.colors[1], _REGION.colors[0]


def _extent(x, y):
    dx, dy = x[1] - x[0], y[1] - y[0]
    return (x[0] - dx / 2, x[-1] + dx / 2, y[0] - dy / 2, y[-1] + dy / 2)


def _region(ax, x, y, mask):
    ax.imshow(np.asarray(mask, float).T, origin="lower", extent=_extent(x, y), aspect="auto",
              cmap=_REGION, vmin=0, vmax=1, interpolation="nearest")


def plot_bouncing_ball(data):
    """Fig. 6.5b–d, one panel per restitution ε: B, the states whose next impact rebounds
    faster than c (by simulation, orange), its analytic boundary (the energy height
    x + x'²/(2g) = c²/(2gε²), black) and G, the half-line x = 0, x' > c (blue). ``data``
    from ``jaxbasin.systems.multi_surface_ball.exact.bouncing_ball_basins``. Returns the figure."""
    eps = data["eps"]
    c = data["goal_speed"]
    fig, axes = plt.subplots(1, len(eps), figsize=(4.2 * len(eps), 4.1), squeeze=False)
    x, dx = data["x"], data["dx"]
    for ax, e, basin, (xb, vb) in zip(axes[0], eps, data["basin"], data["boundary"],
                                      strict=True):
        _region(ax, x, dx, basin)
        ax.plot(xb, vb, "k-", lw=1.2)
        ax.plot([0, 0], [c, dx[-1]], color="tab:blue", lw=6, solid_capstyle="butt",
                clip_on=False, zorder=5)
        ax.set_xlim(x[0] - (x[1] - x[0]) / 2, x[-1] + (x[1] - x[0]) / 2)
        ax.set_title(f"ε = {e:g}" + (" (loses energy)" if e < 1 else
                                    " (elastic)" if e == 1 else " (gains energy)"),
                     fontsize=10)
        ax.set_xlabel("height x (m)")
        ax.set_ylabel("velocity x' (m/s)")
    handles = [Patch(color=_INSIDE, label=f"B: the next impact rebounds faster than c = {c:g}"
                     " (simulated)"),
               Patch(facecolor=_OUTSIDE, edgecolor="0.6", label="not in B"),
               Line2D([], [], color="k", lw=1.2, label="analytic edge of B: "
                      "x + x'²/(2g) = c²/(2gε²)"),
               Line2D([], [], color="tab:blue", lw=5, label=f"G: x = 0, x' > c = {c:g}")]
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=8, frameon=False)
    fig.suptitle("bouncing ball: the basin B of the goal G (thesis Fig. 6.5)", fontsize=11)
    fig.tight_layout(rect=(0, 0.11, 1, 1))
    return fig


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
            _region(ax, x, dx, row["learned"][r])
            for xb, vb in row["boundaries"][r]:
                ax.plot(xb, vb, "k--", lw=0.9)
            if not np.asarray(row["learned"][r]).any():
                ax.text(0.5, 0.5, "empty: no state switches", transform=ax.transAxes,
                        ha="center", va="center", fontsize=9)
            ax.set_title(f"M{row['from']}→{row['to']} {label}", fontsize=10)
            ax.set_xlabel("height x (m)")
            ax.set_ylabel("velocity x' (m/s)")
            ax.set_xlim(x[0], x[-1])
    handles = [Patch(color=_INSIDE, label="learned basin: the next apex lands in a goal cell "
                     "of the M-table"),
               Patch(facecolor=_OUTSIDE, edgecolor="0.6", label="outside the learned basin"),
               Line2D([], [], color="k", ls="--", lw=0.9, label="analytic edge of the basin")]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle(f"multi-surface ball: basins of the switch subtasks ({data['law']} "
                 "restitution law; thesis Fig. 6.12/6.13)", fontsize=11)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return fig
