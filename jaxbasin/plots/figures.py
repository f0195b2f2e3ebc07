"""The thesis's figures drawn from experiment data (Fig. 4.4, 5.3, 5.5–5.8)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from jaxbasin.systems.gridworld import MOVES  # noqa: E402

_LABELS = {"theta": "θ (rad)", "dtheta": "θ' (rad/τ)", "x1": "x1", "x2": "x2",
           "row": "row", "col": "column"}


def _extent(a, b):
    da, db = a[1] - a[0], b[1] - b[0]
    return [a[0] - da / 2, a[-1] + da / 2, b[0] - db / 2, b[-1] + db / 2]


def plot_basin(experiment, ax=None, title: str | None = None):
    """max Q over the slice (colour), learned basin edge (white) and reference (black)."""
    setup = experiment.setup
    (na, a), (nb, b) = setup.axes.items()
    ax = ax or plt.figure(figsize=(6, 4.8)).gca()
    value = np.where(experiment.value > setup.cfg.eps, experiment.value, np.nan)
    im = ax.imshow(value.T, origin="lower", extent=_extent(a, b), aspect="auto",
                   cmap="viridis", interpolation="nearest")
    ax.set_facecolor("#22306b")  # cells never credited: below eps
    plt.colorbar(im, ax=ax, label="max_a Q (cells above eps)")
    ax.contour(a, b, experiment.mask.T.astype(float), levels=[0.5], colors="white",
               linewidths=1.0)
    ax.contour(a, b, setup.reference.T.astype(float), levels=[0.5], colors="black",
               linewidths=1.5, linestyles="--")
    c = experiment.comparison
    ax.set_xlabel(_LABELS.get(na, na))
    ax.set_ylabel(_LABELS.get(nb, nb))
    ax.set_title(title or f"{setup.name}: learned basin (white) vs reference (black dashed)\n"
                 f"IoU {c.iou:.3f}, precision {c.precision:.3f}, recall {c.recall:.3f}",
                 fontsize=9)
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
