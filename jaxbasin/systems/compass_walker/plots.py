"""The compass walker's figures: PD swing-leg basins against the learned one (thesis Fig. 5.8)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch

from jaxbasin.plots.figures import INSIDE_COLOUR, OUTSIDE_COLOUR, cell_extent, draw_edge


def plot_pd_basins(data, learned=None, labels=("θ (rad)", "θ' (rad/τ)"),
                   system: str = "compass walker"):
    """Fig. 5.8: the basin of the PD swing-leg controller for each gain K (blue, by
    simulation), the actuated bound (black dashed) and the learned basin if given (red), on
    the slice. ``data`` from ``jaxbasin.systems.compass_walker.problem.pd_basins``; ``learned``
    a mask on the same slice; ``labels`` of the two slice axes. Returns the figure."""
    theta, dtheta = data["theta"], data["dtheta"]
    gains = sorted(data["basins"])
    fig, axes = plt.subplots(1, len(gains), figsize=(4 * len(gains), 4.0), sharey=True,
                             squeeze=False)
    two = ListedColormap([OUTSIDE_COLOUR, INSIDE_COLOUR])
    handles = []
    for i, (ax, k) in enumerate(zip(axes[0], gains, strict=True)):
        ax.imshow(np.asarray(data["basins"][k], float).T, origin="lower",
                  extent=cell_extent(theta, dtheta), aspect="auto", cmap=two, vmin=0, vmax=1,
                  interpolation="nearest")
        hs = [draw_edge(ax, theta, dtheta, data["bound"],
                    "actuated bound (Wisse et al. 2005)", color="black", ls="--", lw=1.3)]
        if learned is not None:
            hs.append(draw_edge(ax, theta, dtheta, learned, "learned basin: max_a Q > eps",
                            color="tab:red", lw=1.3))
        if i == 0:
            handles = [Patch(color=INSIDE_COLOUR, label="PD basin: the walker takes a step "
                             "(simulated)"), *hs]
        ax.set_title(f"{system}, PD swing leg, K = {k:g}", fontsize=9)
        ax.set_xlabel(labels[0])
    axes[0][0].set_ylabel(labels[1])
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8,
               frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return fig
