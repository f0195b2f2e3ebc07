"""Figures of the balance subtasks (thesis §6.3, Fig. 6.15; docs/balance.md). The data come
from ``jaxbasin.balance.run``; nothing is computed here beyond layout."""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.patches import FancyArrowPatch

#: Background of a subtask panel whose basin is empty (outside the basin colormap).
NO_BASIN = "0.85"
#: Shares of cells in a basin, (0, 1]: the upper part of "Blues", so that a basin of a few
#: cells (a share near 0) is still visible against the white of "no cell" (0).
SHARE_CMAP = ListedColormap(plt.get_cmap("Blues")(np.linspace(0.3, 1.0, 256))
                            ).with_extremes(bad="white")


def _positions(labels):
    n = len(labels)
    return {lab: (math.cos(2 * math.pi * k / n + math.pi / 4),
                  math.sin(2 * math.pi * k / n + math.pi / 4)) for k, lab in enumerate(labels)}


def _arc_point(p0, p1, rad: float, t: float):
    """The point at parameter ``t`` of the quadratic Bézier curve that matplotlib's
    ``arc3,rad=rad`` connection draws from ``p0`` to ``p1``."""
    (x0, y0), (x1, y1) = p0, p1
    cx, cy = 0.5 * (x0 + x1) + rad * (y1 - y0), 0.5 * (y0 + y1) - rad * (x1 - x0)
    u = 1 - t
    return (u * u * x0 + 2 * u * t * cx + t * t * x1, u * u * y0 + 2 * u * t * cy + t * t * y1)


#: Where the fall node is drawn: below the ring of configurations, apart from every arrow.
FALL_AT = (0.0, -1.55)


def plot_configuration_graph(summary: list, title: str = ""):
    """The configuration graph (thesis Fig. 6.15): one node per non-fall configuration, an
    arrow per subtask i -> j whose width and label give its basin (start-region cells in
    the basin / start-region cells), a loop per keep subtask; grey: an empty basin. Each
    label sits a third of the way along its arrow, near the configuration it starts from,
    so labels of opposite arrows stay apart; transitions into the fall configurations end
    the episode and are not drawn, and the fall node stands apart, below. ``summary``:
    ``run.subtask_summary``."""
    labels = list(dict.fromkeys(row["from"] for row in summary))
    pos = _positions(labels)
    fig, ax = plt.subplots(figsize=(6.4, 6.6))
    for lab, (x, y) in pos.items():
        ax.add_patch(plt.Circle((x, y), 0.2, fc="#dde8f5", ec="#335", lw=1.2, zorder=3))
        ax.text(x, y, lab, ha="center", va="center", fontsize=12, family="monospace",
                zorder=4)
    ax.add_patch(plt.Circle(FALL_AT, 0.17, fc="#f5dddd", ec="#733", lw=1.0, ls="--"))
    ax.text(*FALL_AT, "Fall", ha="center", va="center", fontsize=10, color="#733")
    ax.text(FALL_AT[0] + 0.25, FALL_AT[1], "ends the episode:\narrows into it not drawn",
            ha="left", va="center", fontsize=7, color="#733")
    bbox = {"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85}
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
            ax.text(x0 * (1 + 0.58 / r), y0 * (1 + 0.58 / r), text, ha="center",
                    va="center", fontsize=8, color=color, zorder=5, bbox=bbox)
            continue
        arrow = FancyArrowPatch((x0, y0), (x1, y1), connectionstyle="arc3,rad=0.18",
                                arrowstyle="-|>", mutation_scale=12, shrinkA=22, shrinkB=22,
                                lw=0.5 + 4 * frac, color=color)
        ax.add_patch(arrow)
        lx, ly = _arc_point((x0, y0), (x1, y1), 0.18, 0.32)
        ax.text(lx, ly, text, fontsize=8, color=color, ha="center", va="center", zorder=5,
                bbox=bbox)
    ax.set_xlim(-1.7, 1.7)
    ax.set_ylim(-1.85, 1.7)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(title or "balance subtasks (thesis Fig. 6.15)", fontsize=10)
    fig.text(0.5, 0.02, "arrow i → j: the subtask from configuration i to j; loop: keep i; "
             "label (near i) and width:\nstart cells in its basin / start cells; grey: empty "
             "basin. Configurations: x closed, o open contact", ha="center", fontsize=7)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return fig


def plot_subtask_basins(projections, summary: list, extent, axis_labels, title: str = ""):
    """Each subtask's basin (rows: from, columns: to), projected on two axes of the base
    grid: the share of the other axes' cells that lie in the basin (white where none, and
    any share above 0 in a visible blue). ``projections``
    (K, n_a, n_b) from ``run.basin_projections``; ``extent`` (a_lo, a_hi, b_lo, b_hi). A
    subtask whose basin is empty is drawn grey and says so, instead of a white square that
    reads as a basin drawn in the lightest colour."""
    labels = list(dict.fromkeys(row["from"] for row in summary))
    n = len(labels)
    fig, axes = plt.subplots(n, n, figsize=(2.3 * n + 1, 2.1 * n + 0.6), squeeze=False,
                             sharex=True, sharey=True)
    im = None
    for row in summary:
        r, c = labels.index(row["from"]), labels.index(row["to"])
        ax = axes[r][c]
        cells = int(row["basin_cells"])
        ax.set_title(f"{row['label']}: {cells:,} cells", fontsize=8, family="monospace")
        if cells == 0:
            ax.set_facecolor(NO_BASIN)
            ax.text(0.5, 0.5, "empty basin:\nno cell reaches it", transform=ax.transAxes,
                    ha="center", va="center", fontsize=7, color="0.25")
        else:
            share = np.asarray(projections[row["index"]], float)
            im = ax.imshow(np.ma.masked_equal(share, 0.0).T, origin="lower", extent=extent,
                           aspect="auto", vmin=0, vmax=1, cmap=SHARE_CMAP,
                           interpolation="nearest")
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
        if r == n - 1:
            ax.set_xlabel(axis_labels[0], fontsize=8)
        if c == 0:
            ax.set_ylabel(axis_labels[1], fontsize=8)
        ax.tick_params(labelsize=7)
    if im is not None:
        fig.colorbar(im, ax=axes, shrink=0.6,
                     label="share of the other axes' cells in the basin\n(white: none)")
    fig.suptitle(title or "basin of each subtask i->j (rows: from i, columns: to j; x closed, "
                          "o open; thesis §6.3)", fontsize=10)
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
    from ``uses['starts']`` starts (left; error bars: ± 2 binomial standard errors
    sqrt(p (1 - p) / starts), and a line under the bars that says whether a rule falls less
    than the table alone by more than that); a designer's trajectory verified and tracked
    after a push, with and without switching to the balance table (right)."""
    ncols = 2 if trajectory else 1
    fig, axes = plt.subplots(1, ncols, figsize=(5.4 * ncols, 4.0), squeeze=False)
    ax = axes[0][0]
    rules = [r for r in ("other", "eq6.9", "eq6.10") if r in uses]
    names = {"other": "Q_other\nalone", "eq6.9": "eq. 6.9\n(M-constrained)",
             "eq6.10": "eq. 6.10\nQ_bal + Q_other"}
    vals = np.asarray([uses[r]["fall_rate"] for r in rules], float)
    starts = max(int(uses["starts"]), 1)
    err = 2 * np.sqrt(vals * (1 - vals) / starts)
    ax.bar(range(len(rules)), vals, color=["#999", "#1f5fa8", "#1f7a3a"][:len(rules)],
           yerr=err, capsize=4, ecolor="0.2")
    for i, v in enumerate(vals):
        ax.text(i + 0.08, v + err[i] + 0.01, f"{v:.2f}", ha="left", fontsize=8)
    ax.set_xticks(range(len(rules)), [names[r] for r in rules], fontsize=8)
    ax.set_ylim(0, min(1.0, float(np.max(vals + err)) * 1.25 + 0.02))
    ax.set_ylabel(f"share of starts that fall\nwithin {uses['decisions']} decisions")
    ax.set_title(f"from {uses['starts']} starts in {uses['config']}, exploration "
                 f"ε = {uses['explore']}", fontsize=9)
    if "other" in uses:
        base, words = vals[0], []
        for r, v, e in zip(rules[1:], vals[1:], err[1:], strict=True):
            gap = 2 * np.sqrt((err[0] / 2) ** 2 + (e / 2) ** 2)  # 2 SE of the difference
            rule = names[r].split("\n")[0]
            if v < base - gap:
                words.append(f"{rule} falls less than Q_other alone")
            elif v > base + gap:
                words.append(f"{rule} falls MORE than Q_other alone")
            else:
                words.append(f"{rule}: no better than Q_other alone (within 2 SE)")
        ax.text(0.5, -0.2, "\n".join(words), transform=ax.transAxes, ha="center",
                va="top", fontsize=7)
    if trajectory:
        ax = axes[0][1]
        t = np.arange(len(trajectory["tracking"]["error"]))
        fell = (bool(trajectory["tracking"]["fell"][-1]),
                bool(trajectory["recovery"]["fell"][-1]))
        fate = {True: "falls", False: "does not fall"}
        ax.plot(t, trajectory["tracking"]["error"], "-o", ms=3, color="#999",
                label=f"tracking only ({fate[fell[0]]})")
        ax.plot(t, trajectory["recovery"]["error"], "-o", ms=3, color="#1f5fa8",
                label=f"switching to balance ({fate[fell[1]]})")
        sw = np.asarray(trajectory["recovery"]["switched"], bool)
        ax.plot(t[sw], np.asarray(trajectory["recovery"]["error"])[sw], "x", color="#a33",
                label="balance table acts")
        ax.axhline(trajectory["bound"], color="#a33", lw=0.6, ls=":",
                   label=f"bound {trajectory['bound']:g}: the balance table acts above it")
        ok = trajectory["verify"]
        ax.set_title(f"designer trajectory after a push: balanced = {ok['balanced']}\n"
                     f"(in a basin {sum(ok['in_basin'])}/{len(ok['in_basin'])}, reachable "
                     f"{sum(ok['reachable'])}/{len(ok['reachable'])})", fontsize=8)
        ax.set_xlabel("decision after the push")
        ax.set_ylabel("tracking error |x - x_ref|∞\n(largest coordinate, its units)")
        ax.legend(fontsize=7)
    fig.suptitle(title or "using the balance tables (thesis §6.3.1)", fontsize=10)
    fig.tight_layout()
    return fig
