"""Figures of the multilink walkers (thesis §2.3.2–2.3.3) and the push-recovery basin.

Each function takes the plain data of ``jaxbasin.systems.multilink.problem`` and returns a
``matplotlib.figure.Figure`` built without pyplot, so it needs no backend and sets none;
save with ``fig.savefig(path)``.
"""

from __future__ import annotations

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

#: Segments drawn between contact points (names of ``contact_names``).
_FOUR_LINK_LINES = (("hip", "shoulder"), ("hip", "knee1"), ("knee1", "foot1"),
                    ("hip", "knee2"), ("knee2", "foot2"))
_SEVEN_LINK_LINES = (("hip", "shoulder"), ("hip", "knee1"), ("hip", "knee2"),
                     ("heel1", "toe1"), ("heel2", "toe2"))


def plot_stick_strip(run: dict, contact_names, n_frames: int = 8, spacing: float = 0.8
                     ) -> Figure:
    """A strip of stick figures from ``simulate_multilink`` output (``points`` (n, nc, 2)
    in m, ``t`` in s), ``n_frames`` evenly spaced in time (thesis §2.3.2–2.3.3), each
    shifted right by ``spacing`` m after the previous one so that they do not overlap: the
    horizontal axis is no position, so it has no ticks; each figure keeps its true size (a
    0.5 m scale bar; heights in m) and is labelled with its time under the ground line;
    closed contacts are drawn filled."""
    names = list(contact_names)
    pts, t, closed = run["points"], run["t"], run["contacts"]
    lines = _SEVEN_LINK_LINES if "heel1" in names else _FOUR_LINK_LINES
    fig = Figure(figsize=(10, 3.4), layout="constrained")
    ax = fig.add_subplot()
    idx = np.linspace(0, len(t) - 1, n_frames).round().astype(int)
    for j, k in enumerate(idx):
        p = pts[k] + np.array([j * spacing, 0.0])
        for a, b in lines:
            ia, ib = names.index(a), names.index(b)
            ax.plot(p[[ia, ib], 0], p[[ia, ib], 1], "k-", lw=1.5)
        if "heel1" in names:  # shank to the sole: knee to the heel-toe midpoint
            for i in (1, 2):
                knee = p[names.index(f"knee{i}")]
                sole = 0.5 * (p[names.index(f"heel{i}")] + p[names.index(f"toe{i}")])
                ax.plot([knee[0], sole[0]], [knee[1], sole[1]], "k-", lw=1.5)
        c = np.zeros(len(names), bool)
        c[:closed.shape[1]] = closed[k]
        ax.scatter(p[c, 0], p[c, 1], s=18, c="tab:red", zorder=3)
        ax.scatter(p[~c, 0], p[~c, 1], s=12, facecolors="none", edgecolors="tab:blue",
                   zorder=3)
        ax.text(p[names.index("hip"), 0], -0.06, f"t = {t[k]:.2f} s", ha="center",
                va="top", fontsize=7)
    ax.axhline(0.0, color="0.5", lw=1)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_xlabel(f"frames in time order, left to right, each shifted {spacing:g} m "
                  "(the horizontal axis is no position)")
    ax.set_ylim(-0.36, None)
    x0 = ax.get_xlim()[0] + 0.05
    ax.plot([x0, x0 + 0.5], [-0.29, -0.29], "k-", lw=2)
    ax.text(x0 + 0.55, -0.29, "0.5 m", ha="left", va="center", fontsize=7)
    ax.set_ylabel("height (m)")
    walker = "seven-link walker (thesis Fig. 2.4)" if "heel1" in names else (
        "four-link walker (thesis Fig. 2.3)")
    ax.set_title(f"{walker}, {n_frames} frames over {t[-1] - t[0]:.2f} s: closed "
                 "contacts filled red, open hollow blue", fontsize=10)
    return fig


def _basin_panel(ax, validation, mask, name, precision, recall):
    """One read-out ``mask`` (n0, n1) against the simulated reference, on ``ax``."""
    lean, vel = validation["lean"], validation["velocity"]
    ref = validation["reference"]
    code = mask.astype(int) * 2 + ref.astype(int)  # 0 neither, 1 ref only, 2 mask only, 3 both
    cmap = ListedColormap(["#f2f2f2", "#e8a33d", "#7aa6d6", "#2b6cb0"])
    dl, dv = lean[1] - lean[0], vel[1] - vel[0]
    ax.imshow(code.T, origin="lower", cmap=cmap, vmin=-0.5, vmax=3.5, aspect="auto",
              extent=(lean[0] - dl / 2, lean[-1] + dl / 2, vel[0] - dv / 2, vel[-1] + dv / 2))
    greedy = validation["greedy"]
    ll, vv = np.meshgrid(lean, vel, indexing="ij")
    ax.scatter(ll[greedy], vv[greedy], s=6, c="k", marker=".", label="greedy policy recovers")
    for c, lab in ((3, f"{name} and simulated"), (2, f"{name} only"), (1, "simulated only"),
                   (0, "neither")):
        ax.fill_between([], [], color=cmap(c), label=lab)
    ax.legend(fontsize=7, loc="upper right", framealpha=0.85)
    ax.set_xlabel("torso lean θ (rad, > 0 back)")
    ax.set_ylabel("hip velocity (m/s, > 0 forward)")
    ax.set_title(f"{name}: {int(mask.sum())} cells, precision {precision:.2f}, "
                 f"recall {recall:.2f}", fontsize=9)


def plot_push_basin(validation: dict, title: str | None = None) -> Figure:
    """The push-recovery basin's two read-outs against direct simulation
    (``validate_push_basin`` output), side by side: ``max Q > eps`` (``learned``) and the
    verified basin (``verified``, when present); each cell coloured by read-out / simulated
    membership, precision and recall in each panel's title."""
    panels = [("max Q > eps", validation["learned"], validation["precision"],
               validation["recall"])]
    if "verified" in validation:
        panels.append(("verified", validation["verified"], validation["verified_precision"],
                       validation["verified_recall"]))
    fig = Figure(figsize=(5.6 * len(panels), 4.8))
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for ax, (name, mask, prec, rec) in zip(axes, panels, strict=True):
        _basin_panel(ax, validation, mask, name, prec, rec)
    fig.suptitle(title or f"four-link push recovery: {int(validation['reference'].sum())} "
                          f"of {validation['reference'].size} pushes recovered in simulation",
                 fontsize=10)
    fig.tight_layout()
    return fig


def plot_push_learning_curve(curve) -> Figure:
    """Mean return per batch of finished episodes."""
    fig = Figure(figsize=(5, 3))
    ax = fig.add_subplot()
    ax.plot(np.asarray(curve))
    ax.set_xlabel("batch of finished episodes (in order)")
    ax.set_ylabel("mean return per episode")
    ax.set_title("four-link push recovery: learning curve", fontsize=9)
    fig.tight_layout()
    return fig
