"""Figures of the three-contact compass walker (docs/compass_contact.md).

Plots take the data of ``jaxbasin.systems.compass_contact.problem`` (``map_convergence``,
``simulate_contact_walker``) and masks on the basin slice, and compute nothing. They build
``matplotlib.figure.Figure`` objects directly (no pyplot), so they need no backend and set
none; save with ``fig.savefig(path)``.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure


def plot_map_convergence(conv: dict) -> Figure:
    """Left: the time-stepped step map against the ODE walker's, θ and θ' just after the
    next strike, per start point, for each dt. Right: the largest difference against dt
    on log-log axes with a first-order guide (the fitted slope in the title)."""
    fig = Figure(figsize=(10, 4), layout="constrained")
    left, right = fig.subplots(1, 2)
    ode = conv["ode"]
    ok = ode["status"] == 1
    left.plot(ode["theta"][ok], ode["dtheta"][ok], "ko", mfc="none", ms=8, label="ODE walker")
    for dt, m in zip(conv["dt"], conv["contact"], strict=True):
        sel = ok & (m["status"] == 1)
        left.plot(m["theta"][sel], m["dtheta"][sel], ".", label=f"time-stepped, dt = {dt:g}")
    left.set_xlabel("θ after the strike (rad)")
    left.set_ylabel("θ' after the strike (rad/τ)")
    left.legend(fontsize=7)
    left.set_title("step map from the same double-stance states")
    dts, err = np.asarray(conv["dt"]), np.asarray(conv["error"])
    right.loglog(dts, err, "o-", label="max |Δθ| + |Δθ'|")
    if "mean_error" in conv:
        right.loglog(dts, conv["mean_error"], "s-", label="mean")
    right.loglog(dts, err[-1] * dts / dts[-1], "k--", lw=0.8, label="first order")
    right.set_xlabel("dt (τ)")
    right.set_ylabel("difference to the ODE walker")
    right.legend(fontsize=8)
    right.set_title(f"slope {conv['slope']:.2f}, β = {conv['leg_mass']:g}")
    return fig


def plot_walk(run: dict, every: int = 50) -> Figure:
    """A walking run: stick figures (hip, both feet) every ``every`` steps along the slope
    frame, and the contact configuration (stance foot, swing foot, hip) against time."""
    fig = Figure(figsize=(10, 5), layout="constrained")
    top, bottom = fig.subplots(2, 1, height_ratios=(2, 1))
    stance = run["q"][:, :2]
    for k in range(0, len(run["t"]), every):
        hip, sw = run["hip"][k], run["swing_foot"][k]
        top.plot([stance[k, 0], hip[0], sw[0]], [stance[k, 1], hip[1], sw[1]], "-",
                 color="0.3", lw=0.6)
    top.plot(run["hip"][:, 0], run["hip"][:, 1], "C0", lw=1, label="hip")
    top.axhline(0.0, color="k", lw=0.8)
    top.set_aspect("equal")
    top.set_xlabel("x along the slope (l)")
    top.set_ylabel("y (l)")
    top.legend(fontsize=8)
    names = ("stance foot", "swing foot", "hip")
    for i, name in enumerate(names):
        closed = run["contacts"][:, i]
        bottom.fill_between(run["t"], i + 0.1, i + 0.9, where=closed, step="mid",
                            color=f"C{i}", label=name)
    bottom.set_yticks([0.5, 1.5, 2.5], names)
    bottom.set_xlabel("t (τ)")
    bottom.set_title("closed contacts (bits of the time-stepper's bitmask)")
    return fig


def plot_basin_comparison(axes: dict, masks: dict, reference: np.ndarray | None = None,
                          labels=("θ (rad)", "θ' (rad/τ)")) -> Figure:
    """Basins on the double-stance slice side by side: ``masks`` {title: (n0, n1) bool}
    over ``axes['theta']``, ``axes['dtheta']``; ``reference`` (the actuated bound) drawn
    as a contour on each."""
    fig = Figure(figsize=(4 * len(masks), 4), layout="constrained")
    panels = np.atleast_1d(fig.subplots(1, len(masks)))
    th, dth = axes["theta"], axes["dtheta"]
    extent = (th[0], th[-1], dth[0], dth[-1])
    for ax, (title, mask) in zip(panels, masks.items(), strict=True):
        ax.imshow(np.asarray(mask, float).T, origin="lower", extent=extent, aspect="auto",
                  cmap="Greens", vmin=0, vmax=1.5)
        if reference is not None:
            ax.contour(th, dth, np.asarray(reference, float).T, levels=[0.5], colors="k",
                       linewidths=0.8)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(labels[0])
    panels[0].set_ylabel(labels[1])
    return fig
