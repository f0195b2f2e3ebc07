"""Figures of transition-table basins (docs/transitions.md): the optimistic and the
pessimistic basin on a slice with the reference, and the bracket's gap against K and the
grid. They take data (arrays, dicts) and compute nothing; no backend is chosen here."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure


def wrap_title(title: str, width_in: float, fontsize: float) -> str:
    """``title`` with each line wrapped to fit ``width_in`` inches at ``fontsize`` points
    (a character taken as 0.6 em wide), so no line runs past the figure's edge."""
    chars = max(20, int(width_in * 72 / (0.6 * fontsize)))
    return "\n".join(textwrap.fill(line, chars) for line in str(title).split("\n"))


def plot_bracket(arrays: dict, axis_names, reference=None, labels=None, title: str = "",
                 grid_cells: dict | None = None) -> Figure:
    """Both basins on a 2-D slice of cells (docs/transitions.md; no thesis figure: the
    thesis learns, it builds no table): ``arrays`` holds the axes (``axis_names``, two 1-D
    arrays: the centres of the slice's cells), ``mask`` (optimistic: some sampled successor
    path reaches the goal), ``lower`` (pessimistic: every one does) and optionally
    ``witnessed`` (cells with a simulated witness), bool of the axes' shape; the reference
    (same shape) is shaded. Each basin is its edge drawn as a line with its inside hatched
    in the line's colour. The legend counts the slice's points inside each basin and, where
    ``grid_cells`` gives them (``{"mask": int, "lower": int, "total": int}``: cells of the
    whole grid in each basin, as ``jaxbasin basin`` prints them), its cells."""
    a0, a1 = (np.asarray(arrays[n]) for n in axis_names)
    fig = Figure(figsize=(5.6, 5.2), constrained_layout=True)
    ax = fig.add_subplot()
    n = a0.size * a1.size
    grid_cells = grid_cells or {}
    if reference is not None:
        ax.contourf(a0, a1, np.asarray(reference, float).T, levels=[0.5, 1.5],
                    colors=["#c8dcf0"])
    for key, colour, style, hatch, name in (
            ("mask", "#d62728", "solid", "//", "optimistic basin"),
            ("lower", "#2ca02c", "solid", "\\\\", "pessimistic basin"),
            ("witnessed", "#1f3a93", "dashed", None, "witnessed (simulated)")):
        if key not in arrays:
            continue
        m = np.asarray(arrays[key], float)
        if 0 < m.sum() < m.size:
            ax.contour(a0, a1, m.T, levels=[0.5], colors=[colour], linewidths=1.6,
                       linestyles=style)
        if hatch and m.any():
            cs = ax.contourf(a0, a1, m.T, levels=[0.5, 1.5], colors="none", hatches=[hatch])
            cs.set_edgecolor(colour)
            cs.set_linewidth(0)
        where = ("all of the slice" if m.all() else "empty on the slice" if not m.any()
                 else "inside the line" + (", hatched" if hatch else ""))
        ax.fill([], [], facecolor="none", edgecolor=colour, hatch=hatch, linestyle=style,
                lw=1.6, label=f"{name}: {where}\n{int(m.sum()):,} of {n:,} slice points"
                              + (f"; {grid_cells[key]:,} of {grid_cells['total']:,} grid "
                                 "cells" if key in grid_cells else ""))
    if reference is not None:
        r = np.asarray(reference, bool)
        ax.fill([], [], color="#c8dcf0",
                label=f"reference: shaded\n{int(r.sum()):,} of {r.size:,} slice points")
    labels = labels or list(axis_names)
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_title(wrap_title(title, 5.2, 9), fontsize=9)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncols=2, fontsize=7,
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
