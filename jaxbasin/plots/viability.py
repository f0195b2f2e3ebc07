"""Figures of viability kernels (docs/viability.md), in the style of vibly's: the viable
set over state x action, and beside it the kernel and the measure over the state axis.
They take the arrays ``jaxbasin viability`` writes (``kernel.npz``) and compute nothing
beyond masks; no backend is chosen here."""

from __future__ import annotations

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from jaxbasin.plots.transitions import wrap_title


def plot_viability(arrays: dict, labels=("state", "action"), title: str = "",
                   extra_kernels: dict | None = None) -> Figure:
    """The viable set Q_V over (state, action) with the failing pairs Q_F (left), and the
    kernel and measure S_M over the state axis (right). ``arrays``: ``s_grid_0``,
    ``a_grid_0``, ``Q_V``, ``Q_F``, ``kernel``, ``S_M`` (one state and one action axis);
    ``extra_kernels``: {name: (S,) bool} drawn as bars under the kernel (e.g. the
    brackets of a cell table)."""
    s, a = np.asarray(arrays["s_grid_0"]), np.asarray(arrays["a_grid_0"])
    q_v, q_f = np.asarray(arrays["Q_V"], bool), np.asarray(arrays["Q_F"], bool)
    if q_v.shape != (s.size, a.size):
        raise ValueError(f"plot_viability needs one state and one action axis: Q_V has shape "
                         f"{q_v.shape}, the grids {s.size} and {a.size} points")
    fig = Figure(figsize=(9.0, 4.8), constrained_layout=True)
    ax, side = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.6, 1]})
    code = np.where(q_f, 0, np.where(q_v, 2, 1))
    cmap = ListedColormap(["#3b3b3b", "#f2d7a6", "#4a90c8"])
    ax.pcolormesh(a, s, code, cmap=cmap, vmin=-0.5, vmax=2.5, shading="nearest",
                  rasterized=True)
    ax.set_xlabel(labels[1])
    ax.set_ylabel(labels[0])
    for colour, name in (("#3b3b3b", "fails (Q_F)"), ("#f2d7a6", "survives one step, not "
                                                                 "viable"),
                         ("#4a90c8", "viable set Q_V")):
        ax.fill([], [], color=colour, label=name)
    ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.14), fontsize=7, ncol=2)
    kernel = np.asarray(arrays["kernel"], bool)
    measure = np.asarray(arrays["S_M"], float)
    side.plot(measure, s, color="#1f3a93", lw=1.5, label="measure S_M (viable share of "
                                                         "actions)")
    side.fill_betweenx(s, 0, np.where(kernel, 1.0, 0.0), step="mid", color="#4a90c8",
                       alpha=0.25, label=f"kernel S_V: {int(kernel.sum())} of {s.size} "
                                         "states")
    for i, (name, k) in enumerate((extra_kernels or {}).items()):
        k = np.asarray(k, bool)
        x0 = 1.05 + 0.08 * i
        side.fill_betweenx(s, x0, x0 + 0.06, where=k, step="mid", color=f"C{i + 2}",
                           label=f"{name}: {int(k.sum())} states")
    side.set_xlim(0, 1.1 + 0.08 * len(extra_kernels or {}))
    side.set_ylim(s[0], s[-1])
    side.set_xlabel("share of actions")
    side.legend(loc="upper left", bbox_to_anchor=(0.0, -0.14), fontsize=7)
    if title:
        fig.suptitle(wrap_title(title, 9.0, 10), fontsize=10)
    return fig
