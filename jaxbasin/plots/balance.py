"""Figures of the balance subtasks (thesis §6.3, Fig. 6.15; docs/balance.md). The data come
from ``jaxbasin.balance.run``; nothing is computed here beyond layout."""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import FancyArrowPatch


def _positions(labels):
    n = len(labels)
    return {lab: (math.cos(2 * math.pi * k / n + math.pi / 4),
                  math.sin(2 * math.pi * k / n + math.pi / 4)) for k, lab in enumerate(labels)}


def plot_configuration_graph(summary: list, title: str = ""):
    """The configuration graph (Fig. 6.15): one node per non-fall configuration, an arrow
    per subtask i -> j whose width and label give its basin (start-region cells in the basin
    / start-region cells), a loop per keep subtask; transitions into the fall configurations
    end the episode and are not drawn. ``summary``: ``run.subtask_summary``."""
    labels = list(dict.fromkeys(row["from"] for row in summary))
    pos = _positions(labels)
    fig, ax = plt.subplots(figsize=(6.2, 6.0))
    for lab, (x, y) in pos.items():
        ax.add_patch(plt.Circle((x, y), 0.2, fc="#dde8f5", ec="#335", lw=1.2, zorder=3))
        ax.text(x, y, lab, ha="center", va="center", fontsize=12, family="monospace",
                zorder=4)
    ax.add_patch(plt.Circle((0, 0), 0.17, fc="#f5dddd", ec="#733", lw=1.0, ls="--"))
    ax.text(0, 0, "Fall", ha="center", va="center", fontsize=10, color="#733")
    for row in summary:
        inside = row.get("basin_start_cells", row["basin_cells"])
        frac = min(inside / max(row["start_cells"], 1), 1.0)
        text = f"{inside}/{row['start_cells']}"
        color = "#1f5fa8" if row["basin_cells"] else "#bbbbbb"
        (x0, y0), (x1, y1) = pos[row["from"]], pos[row["to"]]
        if row["keep"]:
            r = math.hypot(x0, y0)
            cx, cy = x0 * (1 + 0.3 / r), y0 * (1 + 0.3 / r)
            ax.add_patch(plt.Circle((cx, cy), 0.12, fill=False, ec=color,
                                    lw=0.5 + 4 * frac))
            ax.text(x0 * (1 + 0.55 / r), y0 * (1 + 0.55 / r), text, ha="center",
                    va="center", fontsize=8, color=color)
            continue
        arrow = FancyArrowPatch((x0, y0), (x1, y1), connectionstyle="arc3,rad=0.18",
                                arrowstyle="-|>", mutation_scale=12, shrinkA=22, shrinkB=22,
                                lw=0.5 + 4 * frac, color=color)
        ax.add_patch(arrow)
        mx, my = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        nx, ny = (y1 - y0), -(x1 - x0)
        ax.text(mx + 0.12 * nx, my + 0.12 * ny, text, fontsize=8, color=color,
                ha="center", va="center")
    ax.set_xlim(-1.7, 1.7)
    ax.set_ylim(-1.7, 1.7)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(title or "balance subtasks: start cells in the basin / start cells", fontsize=10)
    fig.tight_layout()
    return fig


def plot_subtask_basins(projections, summary: list, extent, axis_labels, title: str = ""):
    """Each subtask's basin (rows: from, columns: to), projected on two axes of the base
    grid: the fraction of the other axes' cells in the basin. ``projections`` (K, n_a, n_b)
    from ``run.basin_projections``; ``extent`` (a_lo, a_hi, b_lo, b_hi)."""
    labels = list(dict.fromkeys(row["from"] for row in summary))
    n = len(labels)
    fig, axes = plt.subplots(n, n, figsize=(2.3 * n + 1, 2.1 * n + 0.6), squeeze=False,
                             sharex=True, sharey=True)
    im = None
    for row in summary:
        r, c = labels.index(row["from"]), labels.index(row["to"])
        ax = axes[r][c]
        im = ax.imshow(np.asarray(projections[row["index"]]).T, origin="lower",
                       extent=extent, aspect="auto", vmin=0, vmax=1, cmap="Blues")
        ax.set_title(f"{row['label']}  ({row['basin_cells']})", fontsize=8,
                     family="monospace")
        if r == n - 1:
            ax.set_xlabel(axis_labels[0], fontsize=8)
        if c == 0:
            ax.set_ylabel(axis_labels[1], fontsize=8)
        ax.tick_params(labelsize=7)
    if im is not None:
        fig.colorbar(im, ax=axes, shrink=0.6, label="fraction of cells in the basin")
    fig.suptitle(title or "basin of each subtask (rows: from, columns: to)", fontsize=10)
    return fig


def plot_evidence(answers: list, title: str = ""):
    """Per answered sequence: the fraction of sampled states realising it in simulation,
    among those the tables call possible and those they call impossible (with counts)."""
    fig, ax = plt.subplots(figsize=(1.6 * len(answers) + 2.5, 3.6))
    x = np.arange(len(answers))
    for off, key, color in ((-0.18, "possible", "#1f7a3a"), (0.18, "impossible", "#a33")):
        vals = [a["evidence"][f"rate_{key}"] for a in answers]
        ax.bar(x + off, [0 if v is None else v for v in vals], 0.34, color=color,
               label=f"tables say {key}")
        for xi, a, v in zip(x, answers, vals, strict=True):
            n = a["evidence"][f"checked_{key}"]
            ax.text(xi + off, (v or 0) + 0.02, f"{a['evidence'][f'realised_{key}']}/{n}",
                    ha="center", fontsize=7)
    ax.axhline(0.95, color="#1f7a3a", lw=0.6, ls=":")
    ax.axhline(0.05, color="#a33", lw=0.6, ls=":")
    ax.set_xticks(x, [f"{a['name']}\n{a['sequence']}" for a in answers], fontsize=7)
    ax.set_ylim(0, 1.3)
    ax.set_ylabel("realised in simulation")
    ax.legend(fontsize=7, loc="upper center", ncol=2)
    ax.set_title(title or "evidence: sampled states realising each sequence", fontsize=9)
    fig.tight_layout()
    return fig


def plot_uses(uses: dict, trajectory: dict | None = None, title: str = ""):
    """§6.3.1: fall rates of a balance-blind table alone, under eq. 6.9 and under eq. 6.10
    (left); a designer's trajectory verified and tracked after a push, with and without
    switching to the balance table (right)."""
    ncols = 2 if trajectory else 1
    fig, axes = plt.subplots(1, ncols, figsize=(5.2 * ncols, 3.6), squeeze=False)
    ax = axes[0][0]
    rules = [r for r in ("other", "eq6.9", "eq6.10") if r in uses]
    names = {"other": "Q_other\nalone", "eq6.9": "eq. 6.9\n(M-constrained)",
             "eq6.10": "eq. 6.10\nQ_bal + Q_other"}
    vals = [uses[r]["fall_rate"] for r in rules]
    ax.bar(range(len(rules)), vals, color=["#999", "#1f5fa8", "#1f7a3a"][:len(rules)])
    for i, v in enumerate(vals):
        ax.text(i, v + 0.01, f"{v:.2f}", ha="center", fontsize=8)
    ax.set_xticks(range(len(rules)), [names[r] for r in rules], fontsize=8)
    ax.set_ylabel(f"fall rate in {uses['decisions']} decisions")
    ax.set_title(f"from {uses['starts']} starts in {uses['config']}, ε = {uses['explore']}",
                 fontsize=9)
    if trajectory:
        ax = axes[0][1]
        t = np.arange(len(trajectory["tracking"]["error"]))
        ax.plot(t, trajectory["tracking"]["error"], "-o", ms=3, color="#999",
                label="tracking only")
        ax.plot(t, trajectory["recovery"]["error"], "-o", ms=3, color="#1f5fa8",
                label="switching to balance")
        sw = np.asarray(trajectory["recovery"]["switched"], bool)
        ax.plot(t[sw], np.asarray(trajectory["recovery"]["error"])[sw], "x", color="#a33",
                label="balance table acts")
        ax.axhline(trajectory["bound"], color="#a33", lw=0.6, ls=":")
        ok = trajectory["verify"]
        ax.set_title(f"designer trajectory: balanced = {ok['balanced']} "
                     f"(in basin {sum(ok['in_basin'])}/{len(ok['in_basin'])}, reachable "
                     f"{sum(ok['reachable'])}/{len(ok['reachable'])})", fontsize=8)
        fell = (trajectory["tracking"]["fell"][-1], trajectory["recovery"]["fell"][-1])
        ax.set_xlabel(f"decision (fell: tracking {fell[0]}, switching {fell[1]})")
        ax.set_ylabel("tracking error |x - x_ref|∞")
        ax.legend(fontsize=7)
    fig.suptitle(title or "using the balance tables (§6.3.1)", fontsize=10)
    fig.tight_layout()
    return fig
