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


def _extent(validation):
    lean, vel = validation["lean"], validation["velocity"]
    dl, dv = lean[1] - lean[0], vel[1] - vel[0]
    return (lean[0] - dl / 2, lean[-1] + dl / 2, vel[0] - dv / 2, vel[-1] + dv / 2)


def _axes_labels(ax):
    ax.set_xlabel("torso lean θ (rad, > 0 back)")
    ax.set_ylabel("hip velocity (m/s, > 0 forward)")


def _basin_panel(ax, validation, mask, name, precision, recall, mark_greedy=False):
    """One read-out ``mask`` (n0, n1) against the table-free reference, on ``ax``."""
    lean, vel = validation["lean"], validation["velocity"]
    ref = validation["reference"]
    code = mask.astype(int) * 2 + ref.astype(int)  # 0 neither, 1 ref only, 2 mask only, 3 both
    cmap = ListedColormap(["#f2f2f2", "#e8a33d", "#7aa6d6", "#2b6cb0"])
    ax.imshow(code.T, origin="lower", cmap=cmap, vmin=-0.5, vmax=3.5, aspect="auto",
              extent=_extent(validation))
    if mark_greedy and "greedy" in validation:
        greedy = validation["greedy"]
        ll, vv = np.meshgrid(lean, vel, indexing="ij")
        ax.scatter(ll[greedy], vv[greedy], s=6, c="k", marker=".",
                   label="greedy policy alone recovers")
    for c, lab in ((3, f"{name} and reference"), (2, f"{name} only"), (1, "reference only"),
                   (0, "neither")):
        ax.fill_between([], [], color=cmap(c), label=lab)
    ax.legend(fontsize=7, loc="upper right", framealpha=0.85)
    _axes_labels(ax)
    ax.set_title(f"{name}: {int(mask.sum())} pushes, precision {precision:.2f}, "
                 f"recall {recall:.2f}", fontsize=9)


def _reference_panel(ax, fig, validation):
    """The reference: recovering exhaustive sequences per push; pushes only the
    cross-entropy search recovers marked x."""
    count = np.asarray(validation["count"], float)
    total = int(validation.get("sequences_per_push", 25))
    shown = np.where(count > 0, count, np.nan)
    im = ax.imshow(shown.T, origin="lower", cmap="viridis", vmin=1, vmax=total, aspect="auto",
                   extent=_extent(validation))
    ax.set_facecolor("#f2f2f2")
    fig.colorbar(im, ax=ax, label=f"recovering sequences of the {total} exhaustive")
    ce = np.asarray(validation.get("ce_found", np.zeros_like(count, bool)), bool)
    ll, vv = np.meshgrid(validation["lean"], validation["velocity"], indexing="ij")
    ax.scatter(ll[ce], vv[ce], s=22, c="tab:red", marker="x",
               label="recovered by the cross-entropy search only")
    if ce.any():
        ax.legend(fontsize=7, loc="upper right", framealpha=0.85)
    _axes_labels(ax)
    ax.set_title(f"reference (no table): {int(validation['reference'].sum())} pushes "
                 "recovered (grey: none)", fontsize=9)


def plot_push_basin(validation: dict, title: str | None = None) -> Figure:
    """The push-recovery basin (``validate_push_basin`` output): the table-free reference
    (recovering exhaustive sequences per push, ``count``; cross-entropy-only pushes,
    ``ce_found``), then the two read-outs of the table against it: ``max Q > eps``
    (``learned``) and the verified read-out with its witnesses re-checked under the 3 s
    hold (``verified``); each cell coloured by read-out / reference membership, precision
    and recall in each panel's title. Without ``count`` the reference panel is left out."""
    panels = [("max Q > eps", validation["learned"], validation["precision"],
               validation["recall"], False)]
    if "verified" in validation:
        panels.append(("verified (3 s hold)", validation["verified"],
                       validation["verified_precision"], validation["verified_recall"], True))
    with_ref = "count" in validation
    n = len(panels) + int(with_ref)
    fig = Figure(figsize=(5.6 * n, 4.8))
    axes = list(fig.subplots(1, n, squeeze=False)[0])
    if with_ref:
        _reference_panel(axes.pop(0), fig, validation)
    for ax, (name, mask, prec, rec, greedy) in zip(axes, panels, strict=True):
        _basin_panel(ax, validation, mask, name, prec, rec, mark_greedy=greedy)
    fig.suptitle(title or "four-link push recovery: recovered = back in the standing set "
                          "within 3 s, then held 3 s by the holding PD alone", fontsize=10)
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
