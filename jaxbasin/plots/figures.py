"""The thesis's figures drawn from experiment data (Fig. 4.4, 5.3, 5.5–5.8).

Every colour and line has a legend entry or a colorbar; cells that were never credited
(max_a Q <= eps) are drawn in grey, a colour outside the value colormap; an edge that does
not occur on the slice (a mask that is all True or all False there) is named as such in the
legend instead of promising a line that is not drawn. Nothing is computed here beyond the
thresholds that decide what is drawn. No backend is chosen: in a notebook the figures show
inline, the command line writes them with Agg (``jaxbasin.cli.main.main``).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import patheffects
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

#: Cells never credited (max_a Q <= eps) and goal cells (e.g. the gridworld's): outside every
#: colormap used for values (viridis).
NEVER_CREDITED = "0.75"
GOAL_COLOUR = "white"
#: Basin masks drawn as a filled region: outside, inside.
INSIDE_COLOUR = "tab:blue"
OUTSIDE_COLOUR = "white"


def cell_extent(a, b):
    da, db = a[1] - a[0], b[1] - b[0]
    return [a[0] - da / 2, a[-1] + da / 2, b[0] - db / 2, b[-1] + db / 2]


def draw_edge(ax, a, b, mask, label: str, color, lw: float = 1.2, ls: str = "-",
          path_effects=None) -> Line2D:
    """Draw the edge of the boolean ``mask`` (len(a), len(b)) and return its legend handle;
    a mask without an edge on the slice draws nothing and says so in its label."""
    mask = np.asarray(mask, bool)
    if mask.all():
        label += " (all of the slice: no edge)"
    elif not mask.any():
        label += " (empty on the slice)"
    else:
        cs = ax.contour(a, b, mask.T.astype(float), levels=[0.5], colors=color,
                        linewidths=lw, linestyles=ls)
        if path_effects:
            cs.set_path_effects(path_effects)
    return Line2D([], [], label=label, color=color, lw=lw, ls=ls, path_effects=path_effects)


def plot_basin(experiment, ax=None, title: str | None = None):
    """The basin on the experiment's slice (Fig. 5.3, 5.5b, 5.6b, 5.7a): max_a Q per point
    (colour, viridis), points never credited (max_a Q <= eps, grey), the learned basin's edge
    (max_a Q > eps, white), the verified basin's edge (greedy rollouts reach the goal,
    orange) and the reference's edge (black dashed), with a legend and the three scores of
    each read-out in the title. ``experiment``: a ``jaxbasin.problems.setup.Experiment``;
    returns the figure."""
    setup = experiment.setup
    (na, a), (nb, b) = setup.axes.items()
    ax = ax or plt.figure(figsize=(6.4, 5.8)).gca()
    credited = experiment.value > setup.cfg.eps
    value = np.where(credited, experiment.value, np.nan)
    cmap = plt.get_cmap("viridis").with_extremes(bad=NEVER_CREDITED)
    im = ax.imshow(value.T, origin="lower", extent=cell_extent(a, b), aspect="auto",
                   cmap=cmap, interpolation="nearest")
    ax.figure.colorbar(im, ax=ax, label="max_a Q (points above eps)")
    outline = [patheffects.withStroke(linewidth=2.6, foreground="black")]
    handles = [draw_edge(ax, a, b, experiment.mask, "learned: max_a Q > eps", color="white",
                     lw=1.2, path_effects=outline)]
    if experiment.verified is not None:
        handles.append(draw_edge(ax, a, b, experiment.verified,
                             "verified: greedy rollouts reach the goal", color="tab:orange",
                             lw=1.4))
    handles.append(draw_edge(ax, a, b, setup.reference, f"reference: {setup.reference_name}",
                         color="black", lw=1.5, ls="--"))
    if not credited.all():
        handles.append(Patch(color=NEVER_CREDITED, label="never credited: max_a Q <= eps"))
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=1,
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




def curve_episodes(curve, batch: int, episodes: int | None = None) -> np.ndarray:
    """Episodes finished at the end of each bin of the learning curve: ``batch``, 2 batch,
    ..., and ``episodes`` for the last (short) bin; ``len(curve)`` bins."""
    n = len(curve)
    x = (np.arange(n) + 1) * int(batch)
    if episodes is not None:
        if not (n - 1) * batch < episodes <= n * batch:
            raise ValueError(f"episodes must lie in ({(n - 1) * batch}, {n * batch}] for a "
                             f"curve of {n} bins of batch {batch}, got {episodes}")
        x[-1] = episodes
    return x


def plot_learning_curve(curve, batch: int, ax=None, episodes: int | None = None,
                        system: str | None = None):
    """Fig. 5.7b: mean return per bin of ``batch`` consecutive finished episodes, against the
    episodes finished; the last bin ends at ``episodes`` (the run's total, if given) and is
    marked when it is shorter than ``batch``. ``system`` names the system in the title.
    Returns the figure."""
    ax = ax or plt.figure(figsize=(6, 3.6)).gca()
    curve = np.asarray(curve)
    x = curve_episodes(curve, batch, episodes)
    ax.plot(x, curve, label=f"mean return per {batch:,} finished episodes")
    short = len(x) > 1 and x[-1] - x[-2] < batch
    if short:
        ax.plot(x[-1:], curve[-1:], "o", color="tab:red", ms=4,
                label=f"last bin: the last {x[-1] - x[-2]:,} episodes to finish")
    ax.set_xlim(0, x[-1] * 1.04)
    ax.set_xlabel("episodes finished")
    ax.set_ylabel("mean return per episode")
    who = f"{system}: " if system else ""
    ax.set_title(f"{who}learning curve ({x[-1]:,} episodes)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.figure.tight_layout()
    return ax.figure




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
            plot_learning_curve(experiment.result.curve, experiment.setup.cfg.batch,
                                episodes=experiment.result.episodes,
                                system=experiment.setup.name),
            out_dir, "learning_curve.png"))
    return paths


def plot_sweep(curves: dict, system: str):
    """IoU, precision and recall against cell size (log axis, finer to the right);
    ``curves`` from ``jaxbasin.problems.sweep.sweep_curves``. Returns the figure."""
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for key, marker, label in (("iou", "o", "IoU"), ("precision", "s", "precision"),
                               ("recall", "^", "recall")):
        ax.plot(curves["cell_size"], curves[key], marker=marker, label=label)
    ax.set_xscale("log")
    ax.invert_xaxis()
    ax.set_xlabel("cell size along the first axis (smaller →)")
    ax.set_ylabel("agreement with the reference")
    ax.set_ylim(0, 1.05)
    ax.grid(alpha=0.3)
    ax.legend(title="learned basin vs reference", fontsize=8, title_fontsize=8)
    ax.set_title(f"{system}: reconstructed basin vs cell size", fontsize=9)
    fig.tight_layout()
    return fig
