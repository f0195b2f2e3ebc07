"""The bouncing ball's figure (thesis Fig. 6.5), and the region style the multi-surface
ball's figures share. Plots take the data of ``jaxbasin.systems.bouncing_ball.exact``
and compute nothing."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

#: A basin drawn as a region: outside, inside.
REGION = ListedColormap(["#fdf1e4", "#e6550d"])
REGION_INSIDE, REGION_OUTSIDE = REGION.colors[1], REGION.colors[0]


def region_extent(x, y):
    """imshow's extent of a raster with cell centres ``x``, ``y``."""
    dx, dy = x[1] - x[0], y[1] - y[0]
    return (x[0] - dx / 2, x[-1] + dx / 2, y[0] - dy / 2, y[-1] + dy / 2)


def draw_region(ax, x, y, mask):
    """``mask`` over the raster (x, y) as a region: inside orange, outside pale."""
    ax.imshow(np.asarray(mask, float).T, origin="lower", extent=region_extent(x, y), aspect="auto",
              cmap=REGION, vmin=0, vmax=1, interpolation="nearest")


def plot_bouncing_ball(data):
    """Fig. 6.5b–d, one panel per restitution ε: B, the states whose next impact rebounds
    faster than c (by simulation, orange), its analytic boundary (the energy height
    x + x'²/(2g) = c²/(2gε²), black) and G, the half-line x = 0, x' > c (blue). ``data``
    from ``jaxbasin.systems.bouncing_ball.exact.bouncing_ball_basins``. Returns the figure."""
    eps = data["eps"]
    c = data["goal_speed"]
    fig, axes = plt.subplots(1, len(eps), figsize=(4.2 * len(eps), 4.1), squeeze=False)
    x, dx = data["x"], data["dx"]
    for ax, e, basin, (xb, vb) in zip(axes[0], eps, data["basin"], data["boundary"],
                                      strict=True):
        draw_region(ax, x, dx, basin)
        ax.plot(xb, vb, "k-", lw=1.2)
        ax.plot([0, 0], [c, dx[-1]], color="tab:blue", lw=6, solid_capstyle="butt",
                clip_on=False, zorder=5)
        ax.set_xlim(x[0] - (x[1] - x[0]) / 2, x[-1] + (x[1] - x[0]) / 2)
        ax.set_title(f"ε = {e:g}" + (" (loses energy)" if e < 1 else
                                    " (elastic)" if e == 1 else " (gains energy)"),
                     fontsize=10)
        ax.set_xlabel("height x (m)")
        ax.set_ylabel("velocity x' (m/s)")
    handles = [Patch(color=REGION_INSIDE, label=f"B: the next impact rebounds faster than c = {c:g}"
                     " (simulated)"),
               Patch(facecolor=REGION_OUTSIDE, edgecolor="0.6", label="not in B"),
               Line2D([], [], color="k", lw=1.2, label="analytic edge of B: "
                      "x + x'²/(2g) = c²/(2gε²)"),
               Line2D([], [], color="tab:blue", lw=5, label=f"G: x = 0, x' > c = {c:g}")]
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=8, frameon=False)
    fig.suptitle("bouncing ball: the basin B of the goal G (thesis Fig. 6.5)", fontsize=11)
    fig.tight_layout(rect=(0, 0.11, 1, 1))
    return fig
