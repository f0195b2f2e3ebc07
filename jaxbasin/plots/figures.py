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


def value_label(cfg) -> str:
    """The colourbar's words: what the colour of a cell is, and its unit."""
    return (f"learned value of the cell: max over actions of Q\n(discounted goal reward "
            f"{float(cfg.reward):g}, no unit; grey: <= eps = {float(cfg.eps):g})")


def variant(setup) -> str:
    """Which experiment of the system this is, for titles: passive or controlled (with the
    number of actions) where the setup says, else the number of actions."""
    n = getattr(getattr(setup, "task", None), "n_actions", None)
    actions = "" if n is None else f"{n} action{'s' if n != 1 else ''}"
    passive = (getattr(setup, "extras", None) or {}).get("passive")
    if passive is None:
        return actions
    return "passive, no input" if passive else ("controlled" + (f", {actions}" if actions
                                                               else ""))


def _named(setup) -> str:
    """The setup's name with its variant, for titles: "cubic (passive, no input)"."""
    which = variant(setup)
    return f"{setup.name} ({which})" if which else setup.name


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
    ax.figure.colorbar(im, ax=ax, label=value_label(setup.cfg))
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
    ax.set_title(title or f"{_named(setup)}: basin on the slice\n{line}", fontsize=9)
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


def drain_bins(x, batch: int, episodes: int | None) -> np.ndarray:
    """Bool (len(x),): the bins ending at ``x`` that hold some of the run's last ``batch``
    episodes to finish. After the last episode has started, each of the ``batch`` slots
    finishes the episode it is running and starts none, so these episodes are the ones
    still running at that moment: long episodes are over-represented among them, and
    their mean return is not the policy's (the spike at the end of a curve)."""
    x = np.asarray(x)
    if episodes is None or episodes <= batch:
        return np.zeros(len(x), bool)
    return x > episodes - batch


def plot_learning_curve(curve, batch: int, ax=None, episodes: int | None = None,
                        system: str | None = None):
    """Fig. 5.7b: mean return per bin of ``batch`` consecutive finished episodes, against the
    episodes finished; the last bin ends at ``episodes`` (the run's total, if given). The
    bins holding the last ``batch`` episodes to finish (``drain_bins``: the episodes still
    running when the last one started, a sample biased to long episodes) are drawn apart,
    as hollow markers not joined to the line, and the y range is that of the other bins (a
    drain bin outside it sits on the edge with its value written), so the end of the run
    does not look like a change of the policy. ``system`` names the system in the title.
    Returns the figure."""
    ax = ax or plt.figure(figsize=(6, 3.6)).gca()
    curve = np.asarray(curve)
    x = curve_episodes(curve, batch, episodes)
    drain = drain_bins(x, batch, episodes)
    steady = ~drain
    ax.plot(x[steady], curve[steady], label=f"mean return per {batch:,} finished episodes")
    lo, hi = ((float(curve[steady].min()), float(curve[steady].max())) if steady.any()
              else (float(curve.min()), float(curve.max())))
    pad = 0.06 * (hi - lo) if hi > lo else 0.05 * max(abs(hi), 1e-3)
    lo, hi = lo - pad, hi + 2 * pad
    ax.set_ylim(lo, hi)  # the policy's bins set the range, not the drain's
    if drain.any():
        # a drain bin outside the range sits on its edge, with its value written by it
        shown = np.clip(curve[drain], lo + 0.3 * pad, hi - 0.3 * pad)
        ax.plot(x[drain], shown, "o", mfc="none", color="tab:red", ms=5, clip_on=False,
                label=f"the last {batch:,} episodes to finish (running when the last "
                      f"started:\nlong ones over-represented; not the policy's mean)")
        for xi, v, y in zip(x[drain], curve[drain], shown, strict=True):
            if v != y:
                ax.annotate(f"{v:.3g} {'↓' if v < y else '↑'}", (xi, y), fontsize=7,
                            color="tab:red", ha="right", va="center",
                            xytext=(-5, 0), textcoords="offset points")
    ax.set_xlim(0, x[-1] * 1.04)
    ax.set_xlabel("episodes finished")
    ax.set_ylabel("mean return per episode\n(share reaching the goal × its reward)")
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
                                system=_named(experiment.setup)),
            out_dir, "learning_curve.png"))
    return paths


def plot_sweep(curves: dict, system: str):
    """IoU, precision and recall of the learned basin against the reference, one point per
    grid, against the number of cells (log axis, finer grids to the right; each tick names
    the grid and its cell size along the first axis). ``curves`` from
    ``jaxbasin.problems.sweep.sweep_curves``. The y range is that of the scores (not 0–1),
    so small differences show; IoU is drawn on top with hollow markers, since it lies on
    precision wherever recall is 1. Returns the figure."""
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    size = np.asarray(curves["cell_size"], float)
    cells = np.asarray(curves.get("cells", size), float)
    styles = (("precision", "s", "-", 5, 2, "tab:orange",
               "precision: share of it in the reference"),
              ("recall", "^", "-", 5, 2, "tab:green", "recall: share of the reference in it"),
              ("iou", "o", "--", 10, 3, "tab:blue", "IoU (= precision where recall = 1)"))
    values = []
    for key, marker, ls, ms, z, colour, label in styles:
        y = np.asarray(curves[key], float)
        values.append(y)
        ax.plot(cells, y, marker=marker, ls=ls, ms=ms, zorder=z, color=colour, label=label,
                mfc="none" if key == "iou" else colour, mew=1.6 if key == "iou" else 1)
    ax.set_xscale("log")
    ax.xaxis.set_minor_locator(plt.NullLocator())
    ax.xaxis.set_minor_formatter(plt.NullFormatter())
    if "cells" in curves:
        grids = ["×".join(map(str, g)) for g in curves.get("grid", [])] or [
            f"{int(c):,}" for c in cells]
        ticks = [f"{g}\n{int(c):,} cells\nwidth {s:.3g}"
                 for g, c, s in zip(grids, cells, size, strict=True)]
        ax.set_xlabel("grid: cells per axis, cells in all, cell width along the first axis "
                      "(log; finer →)", fontsize=8)
    else:
        ticks = [f"{s:.3g}" for s in size]
        ax.set_xlabel("cell width along the first axis (log; finer →)")
    ax.set_xticks(cells, ticks, fontsize=7)
    if len(cells) > 1:
        ax.set_xlim(cells.min() / 1.35, cells.max() * 1.35)
    if "cells" not in curves:
        ax.invert_xaxis()  # x is the cell width here: smaller, finer cells to the right
    lo, hi = float(np.min(values)), float(np.max(values))
    pad = max(0.1 * (hi - lo), 0.005)
    ax.set_ylim(max(lo - pad, 0.0), min(hi + pad, 1.0) + 0.3 * pad)
    ax.set_ylabel("score of the learned basin vs the reference\n(y axis zoomed, not 0–1)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(f"{system}: learned basin vs reference against the grid", fontsize=9)
    fig.tight_layout()
    return fig


def _rate_text(v: float) -> str:
    """Episodes per second as text: "230 k", "3.1 M"."""
    for scale, unit in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if abs(v) >= scale:
            return f"{v / scale:.3g} {unit}"
    return f"{v:.3g}"


def plot_bench(rates: dict, title: str = ""):
    """Learning speed per implementation (``jaxbasin bench``, benchmarks/RESULTS.md):
    ``rates`` {label: episodes per second}, one horizontal bar each, its value written at
    its end; the axis ticks say "k"/"M" in words instead of a "1e6" offset that runs into
    the tick labels. Returns the figure."""
    labels, values = list(rates), np.asarray(list(rates.values()), float)
    fig, ax = plt.subplots(figsize=(6.0, 0.55 * len(labels) + 1.6))
    ax.barh(labels, values, color=["0.6", "tab:blue", "tab:green", "tab:orange"][
        :len(labels)] if len(labels) <= 4 else "tab:blue")
    for i, v in enumerate(values):
        ax.text(v, i, f" {_rate_text(v)}", va="center", ha="left", fontsize=8)
    ax.set_xlim(0, float(values.max()) * 1.18 if values.size else 1)
    ax.xaxis.set_major_locator(plt.MaxNLocator(5))
    ax.xaxis.set_major_formatter(plt.FuncFormatter(lambda v, _: _rate_text(v)))
    ax.set_xlabel("learning episodes per second, this machine (M = million)")
    ax.set_title(title or "learning speed", fontsize=9)
    fig.tight_layout()
    return fig
