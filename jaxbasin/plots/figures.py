"""The thesis's figures drawn from experiment data (Fig. 4.4, 5.3, 5.5–5.8)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import patheffects  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402


def _extent(a, b):
    da, db = a[1] - a[0], b[1] - b[0]
    return [a[0] - da / 2, a[-1] + da / 2, b[0] - db / 2, b[-1] + db / 2]


def plot_basin(experiment, ax=None, title: str | None = None):
    """max Q over the slice (colour; grey where no cell was credited), the learned basin's
    edge (max_a Q > eps, white), the verified basin's edge (greedy rollouts reach the goal,
    orange) and the reference (black dashed), with a legend."""
    setup = experiment.setup
    (na, a), (nb, b) = setup.axes.items()
    ax = ax or plt.figure(figsize=(6.4, 5.6)).gca()
    value = np.where(experiment.value > setup.cfg.eps, experiment.value, np.nan)
    im = ax.imshow(value.T, origin="lower", extent=_extent(a, b), aspect="auto",
                   cmap="viridis", interpolation="nearest")
    ax.set_facecolor("0.75")  # never credited (max_a Q <= eps): outside the colormap
    plt.colorbar(im, ax=ax, label="max_a Q (cells above eps)")
    outline = [patheffects.withStroke(linewidth=2.6, foreground="black")]
    handles = [Line2D([], [], color="white", lw=1.2, path_effects=outline,
                      label="learned: max_a Q > eps"),
               Line2D([], [], color="black", lw=1.5, ls="--", label=setup.reference_name),
               Line2D([], [], color="0.75", lw=6, label="never credited")]
    ax.contour(a, b, experiment.mask.T.astype(float), levels=[0.5], colors="white",
               linewidths=1.2)
    if experiment.verified is not None:
        ax.contour(a, b, experiment.verified.T.astype(float), levels=[0.5],
                   colors="tab:orange", linewidths=1.4)
        handles.insert(1, Line2D([], [], color="tab:orange", lw=1.4,
                                 label="verified: greedy rollouts reach the goal"))
    ax.contour(a, b, setup.reference.T.astype(float), levels=[0.5], colors="black",
               linewidths=1.5, linestyles="--")
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2,
              fontsize=7, frameon=False)
    c = experiment.comparison
    ax.set_xlabel(setup.labels.get(na, na))
    ax.set_ylabel(setup.labels.get(nb, nb))
    line = f"learned: IoU {c.iou:.3f}, precision {c.precision:.3f}, recall {c.recall:.3f}"
    v = experiment.verified_comparison
    if v is not None:
        line += (f"\nverified: IoU {v.iou:.3f}, precision {v.precision:.3f}, "
                 f"recall {v.recall:.3f}")
    ax.set_title(title or f"{setup.name}: basin on the slice\n{line}", fontsize=9)
    ax.figure.tight_layout()
    return ax.figure


def plot_gridworld(value, move, goal):
    """Fig. 4.4: max Q per cell with numbers (a) and greedy moves as arrows (b). ``value``
    (rows, cols), ``move`` (rows, cols, 2) the greedy move (d_row, d_col) per cell, ``goal``
    (row, col)."""
    rows, cols = value.shape
    goal = tuple(goal)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 4.2))
    a1.imshow(value, cmap="viridis")
    for r in range(rows):
        for c in range(cols):
            a1.text(c, r, "G" if (r, c) == goal else f"{value[r, c]:.2f}",
                    ha="center", va="center", color="w", fontsize=9)
    a1.set_title("max_a Q(s, a)  (Fig. 4.4a)")
    a2.imshow(np.zeros((rows, cols)), cmap="Greys", vmin=0, vmax=1)
    for r in range(rows):
        for c in range(cols):
            if (r, c) == goal:
                a2.text(c, r, "G", ha="center", va="center", fontsize=12)
                continue
            dr, dc = move[r, c]
            a2.arrow(c - 0.25 * dc, r - 0.25 * dr, 0.4 * dc, 0.4 * dr, head_width=0.15,
                     length_includes_head=True, color="k")
    a2.set_title("greedy actions  (Fig. 4.4b)")
    for a in (a1, a2):
        a.set_xticks(range(cols))
        a.set_yticks(range(rows))
    fig.tight_layout()
    return fig


def plot_learning_curve(curve, batch: int, ax=None):
    """Fig. 5.7b: mean return per episode for each batch of episodes."""
    ax = ax or plt.figure(figsize=(6, 3.5)).gca()
    x = (np.arange(len(curve)) + 1) * batch
    ax.plot(x, curve)
    ax.set_xlabel("episodes")
    ax.set_ylabel("mean return per episode")
    ax.set_title("learning curve (Fig. 5.7b): mean return per batch of finished episodes",
                 fontsize=9)
    ax.grid(alpha=0.3)
    ax.figure.tight_layout()
    return ax.figure


def plot_pd_basins(data, learned=None, labels=("θ (rad)", "θ' (rad/τ)")):
    """Fig. 5.8: PD swing-leg basins for each gain, over the actuated bound (and the
    learned basin if given); ``labels`` of the two slice axes."""
    theta, dtheta = data["theta"], data["dtheta"]
    gains = sorted(data["basins"])
    fig, axes = plt.subplots(1, len(gains), figsize=(4 * len(gains), 3.6), sharey=True)
    for ax, k in zip(np.atleast_1d(axes), gains, strict=True):
        ax.imshow(data["basins"][k].T, origin="lower", extent=_extent(theta, dtheta),
                  aspect="auto", cmap="Blues", vmin=0, vmax=1.5)
        ax.contour(theta, dtheta, data["bound"].T.astype(float), levels=[0.5], colors="k",
                   linestyles="--")
        if learned is not None:
            ax.contour(theta, dtheta, learned.T.astype(float), levels=[0.5], colors="tab:red")
        ax.set_title(f"PD swing leg, K = {k:g}", fontsize=9)
        ax.set_xlabel(labels[0])
    np.atleast_1d(axes)[0].set_ylabel(labels[1])
    fig.tight_layout()
    return fig


def save_figure(fig, out_dir, name: str) -> str:
    """Write ``fig`` as ``out_dir/name`` (PNG, 110 dpi), close it; returns the path."""
    path = Path(out_dir) / name
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def save_experiment_figures(experiment, out_dir, figures=None) -> list[str]:
    """Write the experiment's figures as PNG into ``out_dir``; returns the paths.
    ``figures(experiment, out_dir) -> paths`` draws the problem's own figures in place of
    the basin on the slice (``Problem.figures``); the learning curve follows."""
    if figures is not None:
        paths = list(figures(experiment, out_dir))
    else:
        paths = [save_figure(plot_basin(experiment), out_dir, "basin.png")]
    if len(experiment.result.curve):
        paths.append(save_figure(
            plot_learning_curve(experiment.result.curve, experiment.setup.cfg.batch),
            out_dir, "learning_curve.png"))
    return paths


def plot_sweep(curves: dict, system: str):
    """IoU, precision and recall against cell size (log axis); ``curves`` from
    ``jaxbasin.experiments.sweep.sweep_curves``."""
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for key, marker in (("iou", "o"), ("precision", "s"), ("recall", "^")):
        ax.plot(curves["cell_size"], curves[key], marker=marker, label=key)
    ax.set_xscale("log")
    ax.invert_xaxis()
    ax.set_xlabel("cell size along the first axis (smaller →)")
    ax.set_ylabel("agreement with the reference")
    ax.set_ylim(0, 1.05)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(f"{system}: reconstructed basin vs cell size", fontsize=9)
    fig.tight_layout()
    return fig
