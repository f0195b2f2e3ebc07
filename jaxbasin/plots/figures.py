"""The thesis's figures drawn from experiment data (Fig. 4.4, 5.3, 5.5–5.8)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import patheffects  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from jaxbasin.systems.gridworld import MOVES  # noqa: E402

_LABELS = {"theta": "θ (rad)", "dtheta": "θ' (rad/τ)", "x1": "x1", "x2": "x2",
           "row": "row", "col": "column"}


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
    ax.set_xlabel(_LABELS.get(na, na))
    ax.set_ylabel(_LABELS.get(nb, nb))
    line = f"learned: IoU {c.iou:.3f}, precision {c.precision:.3f}, recall {c.recall:.3f}"
    v = experiment.verified_comparison
    if v is not None:
        line += (f"\nverified: IoU {v.iou:.3f}, precision {v.precision:.3f}, "
                 f"recall {v.recall:.3f}")
    ax.set_title(title or f"{setup.name}: basin on the slice\n{line}", fontsize=9)
    ax.figure.tight_layout()
    return ax.figure


def plot_gridworld(experiment):
    """Fig. 4.4: max Q per cell with numbers (a) and greedy actions as arrows (b)."""
    q = np.asarray(experiment.result.q[0])
    world = experiment.setup.task.system
    rows, cols = world.rows, world.cols
    value = q.max(-1).reshape(rows, cols)
    greedy = q.argmax(-1).reshape(rows, cols)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 4.2))
    a1.imshow(value, cmap="viridis")
    for r in range(rows):
        for c in range(cols):
            a1.text(c, r, "G" if (r, c) == tuple(world.goal) else f"{value[r, c]:.2f}",
                    ha="center", va="center", color="w", fontsize=9)
    a1.set_title("max_a Q(s, a)  (Fig. 4.4a)")
    a2.imshow(np.zeros((rows, cols)), cmap="Greys", vmin=0, vmax=1)
    for r in range(rows):
        for c in range(cols):
            if (r, c) == tuple(world.goal):
                a2.text(c, r, "G", ha="center", va="center", fontsize=12)
                continue
            dr, dc = MOVES[greedy[r, c]]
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


def plot_pd_basins(data, learned=None):
    """Fig. 5.8: PD swing-leg basins for each gain, over the actuated bound (and the
    learned basin if given)."""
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
        ax.set_xlabel(_LABELS["theta"])
    np.atleast_1d(axes)[0].set_ylabel(_LABELS["dtheta"])
    fig.tight_layout()
    return fig


def save_experiment_figures(experiment, out_dir) -> list[str]:
    """Write the experiment's figures as PNG into ``out_dir``; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []

    def save(fig, name):
        path = out / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(str(path))

    if experiment.setup.name == "gridworld":
        save(plot_gridworld(experiment), "gridworld.png")
    else:
        save(plot_basin(experiment), "basin.png")
    if len(experiment.result.curve):
        save(plot_learning_curve(experiment.result.curve, experiment.setup.cfg.batch),
             "learning_curve.png")
    return paths
