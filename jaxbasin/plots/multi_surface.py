"""Figures of the (multi-surface) bouncing ball: Fig. 6.5 and Fig. 6.12/6.13.

Plots take the data of ``jaxbasin.experiments.multi_surface`` (``bouncing_ball_basins``,
``switch_basins_xdx``) and compute nothing.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def _extent(x, y):
    dx, dy = x[1] - x[0], y[1] - y[0]
    return (x[0] - dx / 2, x[-1] + dx / 2, y[0] - dy / 2, y[-1] + dy / 2)


def plot_bouncing_ball(data):
    """Fig. 6.5b–d: B (simulated, shaded), its analytic boundary (energy height E*) and G
    (the half-line x = 0, x' > c) for each ε."""
    eps = data["eps"]
    fig, axes = plt.subplots(1, len(eps), figsize=(4.2 * len(eps), 3.6), squeeze=False)
    x, dx = data["x"], data["dx"]
    for ax, e, basin, (xb, vb) in zip(axes[0], eps, data["basin"], data["boundary"],
                                      strict=True):
        ax.imshow(basin.T, origin="lower", extent=_extent(x, dx), aspect="auto",
                  cmap="Oranges", vmin=0, vmax=1.5, interpolation="nearest")
        ax.plot(xb, vb, "k-", lw=1.2, label="analytic boundary")
        c = data["goal_speed"]
        ax.plot([0, 0], [c, dx[-1]], color="tab:blue", lw=5, label="G")
        ax.set_title(f"ε = {e:g}")
        ax.set_xlabel("x")
        ax.set_ylabel("x'")
    axes[0][0].legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    return fig


def plot_switch_basins(data):
    """Fig. 6.12/6.13: per subtask (columns), the learned basin over (x, x') of the start
    surface, disconnected (top) and connected (bottom), with the analytic boundaries."""
    rows = data["subtasks"]
    x, dx = data["x"], data["dx"]
    fig, axes = plt.subplots(2, len(rows), figsize=(4.0 * len(rows), 6.6), squeeze=False)
    for col, row in enumerate(rows):
        for r, label in enumerate(("disconnected", "connected")):
            ax = axes[r][col]
            ax.imshow(row["learned"][r].T, origin="lower", extent=_extent(x, dx),
                      aspect="auto", cmap="Oranges", vmin=0, vmax=1.5,
                      interpolation="nearest")
            for xb, vb in row["boundaries"][r]:
                ax.plot(xb, vb, "k--", lw=0.9)
            ax.set_title(f"M{row['from']}->{row['to']} {label}")
            ax.set_xlabel("x")
            ax.set_ylabel("x'")
            ax.set_xlim(x[0], x[-1])
    fig.suptitle(f"basins of the switch subtasks ({data['law']} restitution law); dashed: "
                 "analytic boundary")
    fig.tight_layout()
    return fig
