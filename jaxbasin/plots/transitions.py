"""Figures of transition-table basins (docs/transitions.md): the optimistic and the
pessimistic basin on a slice with the reference, and the bracket's gap against K and the
grid. They take data (arrays, dicts) and compute nothing; no backend is chosen here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure


def plot_bracket(arrays: dict, axis_names, reference=None, labels=None, title: str = ""
                 ) -> Figure:
    """Both basins on a 2-D slice: ``arrays`` holds the axes (``axis_names``, two 1-D
    arrays), ``mask`` (optimistic), ``lower`` (pessimistic) and optionally ``witnessed``
    (points with a simulated witness), bool of the axes' shape; the reference (same shape)
    is shaded, the boundaries are drawn as contours."""
    a0, a1 = (np.asarray(arrays[n]) for n in axis_names)
    fig = Figure(figsize=(5.4, 4.8), constrained_layout=True)
    ax = fig.add_subplot()
    if reference is not None:
        ax.contourf(a0, a1, np.asarray(reference, float).T, levels=[0.5, 1.5],
                    colors=["#c8dcf0"])
    for key, colour, style, name in (("mask", "#d62728", "solid", "optimistic"),
                                     ("lower", "#2ca02c", "solid", "pessimistic"),
                                     ("witnessed", "#1f3a93", "dashed",
                                      "witnessed (simulated)")):
        if key not in arrays:
            continue
        m = np.asarray(arrays[key], float)
        if 0 < m.sum() < m.size:
            ax.contour(a0, a1, m.T, levels=[0.5], colors=[colour], linewidths=1.6,
                       linestyles=style)
        ax.plot([], [], color=colour, linestyle=style, label=f"{name} ({int(m.sum())} points)")
    if reference is not None:
        ax.fill([], [], color="#c8dcf0", label="reference")
    labels = labels or list(axis_names)
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_title(title, fontsize=9)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncols=2, fontsize=8,
              frameon=False)
    return fig


def plot_gap(panels, title: str = "") -> Figure:
    """The bracket's gap against the samples K, one panel per (title, rows) in ``panels``
    and one colour per grid: 1 - recall of the pessimistic basin (solid; the part of the
    reference it misses), 1 - precision of the optimistic basin (dashed; the part of it
    outside the reference) and, where rows have ``witnessed_recall``, 1 - recall of the
    witnessed basin (dotted). ``rows``: dicts with ``grid`` (label), ``samples``,
    ``optimistic_precision``, ``pessimistic_recall`` (and optionally
    ``witnessed_recall``)."""
    fig = Figure(figsize=(5.0 * len(panels), 4.2), constrained_layout=True)
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    colours = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#8c564b")
    for ax, (name, rows) in zip(axes, panels, strict=True):
        top = max(max(1 - r["pessimistic_recall"], 1 - r["optimistic_precision"],
                      1 - r.get("witnessed_recall", 1.0)) for r in rows)
        for i, grid in enumerate(dict.fromkeys(r["grid"] for r in rows)):
            sel = sorted((r for r in rows if r["grid"] == grid), key=lambda r: r["samples"])
            k = [r["samples"] for r in sel]
            c = colours[i % len(colours)]
            ax.plot(k, [1 - r["pessimistic_recall"] for r in sel], "o-", color=c,
                    label=f"{grid}: 1 - pessimistic recall")
            ax.plot(k, [1 - r["optimistic_precision"] for r in sel], "s--", color=c,
                    label=f"{grid}: 1 - optimistic precision")
            if all("witnessed_recall" in r for r in sel):
                ax.plot(k, [1 - r["witnessed_recall"] for r in sel], "^:", color=c,
                        label=f"{grid}: 1 - witnessed recall")
        ax.set_xscale("log", base=2)
        ax.set_ylim(0, min(1.02, 1.3 * top + 0.02))
        ax.set_xlabel("samples per cell K")
        ax.set_ylabel("gap to the reference")
        ax.set_title(name, fontsize=9)
        ax.legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def save_figure_to(fig: Figure, path) -> Path:
    """Write ``fig`` to ``path`` (PNG, 130 dpi); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    return path
