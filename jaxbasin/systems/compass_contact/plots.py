"""Figures of the three-contact compass walker (docs/compass_contact.md).

Plots take the data of ``jaxbasin.systems.compass_contact.problem`` (``map_convergence``,
``simulate_contact_walker``) and masks on the basin slice, and compute nothing. They build
``matplotlib.figure.Figure`` objects directly (no pyplot), so they need no backend and set
none; save with ``fig.savefig(path)``.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import FixedFormatter, FixedLocator, NullLocator


def _label_log_axis(axis, values) -> None:
    """Major ticks of a log axis at the given values, written plainly ("0.002"), no minor
    labels: a range under a decade otherwise gets one labelled tick, or crowded ones."""
    values = np.unique(np.asarray(values, float)[np.isfinite(values)])
    axis.set_major_locator(FixedLocator(values))
    axis.set_major_formatter(FixedFormatter([f"{v:.2g}" for v in values]))
    axis.set_minor_locator(NullLocator())


def _nice_ticks(lo: float, hi: float) -> np.ndarray:
    """At least three round values in [lo, hi] (0 < lo < hi): 1-2-5 per decade, or 1-9
    per decade where 1-2-5 gives fewer than three."""
    decades = range(int(np.floor(np.log10(lo))), int(np.ceil(np.log10(hi))) + 1)
    for subs in ((1, 2, 5), (1, 1.5, 2, 3, 4, 5, 6, 7, 8, 9)):
        inside = [m * 10.0 ** e for e in decades for m in subs if lo <= m * 10.0 ** e <= hi]
        if len(inside) >= 3:
            return np.asarray(inside)
    return np.geomspace(lo, hi, 3)


def plot_map_convergence(conv: dict) -> Figure:
    """Left: the step map on the double-stance slice (θ, θ'): each start point, joined by a
    grey line to where the ODE walker's next strike takes it, and the time-stepped walker's
    after-strike states for each dt (marker size falls with dt, so coinciding markers stay
    visible); start points that fall in the ODE model (no strike) are crosses, and the title
    counts them. Right: the largest and mean difference ``|Δθ| + |Δθ'|`` against dt on
    log-log axes with a first-order guide; the fitted order and the foot mass β are in the
    title. ``conv``: ``gait.map_convergence``."""
    fig = Figure(figsize=(11, 4.4), layout="constrained")
    left, right = fig.subplots(1, 2)
    ode = conv["ode"]
    ok = ode["status"] == 1
    th0, dth0 = np.asarray(conv["theta0"]), np.asarray(conv["dtheta0"])
    for k in np.flatnonzero(ok):
        left.plot([th0[k], ode["theta"][k]], [dth0[k], ode["dtheta"][k]], "-", color="0.75",
                  lw=0.8, zorder=1)
    left.plot(th0[ok], dth0[ok], "^", color="0.45", ms=5,
              label="start point (strikes: line to its image)")
    if (~ok).any():
        left.plot(th0[~ok], dth0[~ok], "x", color="tab:red", ms=7,
                  label="start point that falls (no strike, ODE model)")
    left.plot(ode["theta"][ok], ode["dtheta"][ok], "ko", mfc="none", ms=11,
              label="ODE walker: state after the strike")
    n = len(conv["dt"])
    for i, (dt, m) in enumerate(zip(conv["dt"], conv["contact"], strict=True)):
        sel = ok & (m["status"] == 1)
        left.plot(m["theta"][sel], m["dtheta"][sel], "o", ms=8 - 5 * i / max(n - 1, 1),
                  mfc="none" if i < n - 1 else None, mew=1.2,
                  label=f"time-stepped, dt = {dt:g} τ")
    left.set_xlabel("θ, stance-leg angle in double stance (rad)")
    left.set_ylabel("θ', its rate (rad/τ)")
    left.legend(fontsize=7, loc="best")
    left.set_title(f"step map: {int(ok.sum())} of {ok.size} start points strike, "
                   f"{int((~ok).sum())} fall (ODE model)", fontsize=10)
    dts, err = np.asarray(conv["dt"]), np.asarray(conv["error"])
    right.loglog(dts, err, "o-", label="largest |Δθ| + |Δθ'| over the striking points")
    shown = [err]
    if "mean_error" in conv:
        right.loglog(dts, conv["mean_error"], "s-", label="mean over them")
        shown.append(np.asarray(conv["mean_error"]))
    guide = err[-1] * dts / dts[-1]
    right.loglog(dts, guide, "k--", lw=0.8, label="first order (∝ dt)")
    shown.append(guide)
    _label_log_axis(right.xaxis, dts)
    values = np.concatenate(shown)
    values = values[np.isfinite(values) & (values > 0)]
    if values.size:
        lo, hi = values.min(), values.max()
        right.set_ylim(lo / 1.3, hi * 1.3)
        _label_log_axis(right.yaxis, _nice_ticks(lo / 1.3, hi * 1.3))
    right.set_xlabel("time step dt (τ = sqrt(l/g))")
    right.set_ylabel("difference to the ODE walker (rad + rad/τ)")
    right.legend(fontsize=8)
    right.set_title(f"fitted order {conv['slope']:.2f} (first order: 1); foot mass "
                    f"β = m/M = {conv['leg_mass']:g}", fontsize=10)
    fig.suptitle("three-contact compass walker: the time-stepped step map against the ODE "
                 "walker's (docs/compass_contact.md)", fontsize=11)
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
    top.set_xlabel("distance along the slope (leg lengths l)")
    top.set_ylabel("height above the slope (l)")
    top.legend(fontsize=8)
    names = ("stance foot", "swing foot", "hip")
    for i, name in enumerate(names):
        closed = run["contacts"][:, i]
        bottom.fill_between(run["t"], i + 0.1, i + 0.9, where=closed, step="mid",
                            color=f"C{i}", label=name)
    bottom.set_yticks([0.5, 1.5, 2.5], names)
    bottom.set_xlabel("t (τ)")
    bottom.set_title("closed contacts (bits of the time-stepper's bitmask)", fontsize=9)
    top.set_title(f"three-contact compass walker: {len(run['t']) - 1} time steps over "
                  f"{run['t'][-1] - run['t'][0]:.1f} τ (τ = sqrt(l/g))\nstick figure "
                  f"(stance foot, hip, swing foot) every {every} steps", fontsize=10)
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
