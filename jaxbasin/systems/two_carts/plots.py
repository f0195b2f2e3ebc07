"""Figures of the two carts (thesis Fig. 2.8–2.10) and of the time-stepper's convergence.

Plots take the data of ``jaxbasin.systems.two_carts.simulate`` (``simulate_two_carts`` or
``thesis_figures_data``: keys ``t``, ``q``, ``v``, ``impulse`` and optionally ``exact_q``,
``exact_v``, ``exact_impact_times``, ``exact_impact_impulses``; ``convergence_study``) and
compute nothing. They build ``matplotlib.figure.Figure`` objects directly (no pyplot), so
they need no backend and set none; save with ``fig.savefig(path)``.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

_LABELS = (("x1 [m]", "x2 [m]"), ("v1 [m/s]", "v2 [m/s]"))


def plot_time_histories(data: dict) -> Figure:
    """Fig. 2.8: x1, x2, v1 = x1', v2 = x2' against t (time-stepping; exact dashed if
    given)."""
    fig = Figure(figsize=(10, 6), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    for row, key in enumerate(("q", "v")):
        for col in range(2):
            ax = axes[row, col]
            ax.plot(data["t"], data[key][:, col], lw=0.8, label="time-stepping")
            exact = data.get("exact_" + key)
            if exact is not None:
                ax.plot(data["t"], exact[:, col], "k--", lw=0.6, label="exact")
            ax.set_ylabel(_LABELS[row][col])
            if row == 1:
                ax.set_xlabel("t [s]")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.suptitle(f"two carts, dt = {float(data['dt']):g} s (thesis Fig. 2.8)")
    return fig


def plot_phase_planes(data: dict) -> Figure:
    """Fig. 2.9: (x1, v1) and (x2, v2); the wall is the line x1 = 0."""
    fig = Figure(figsize=(10, 4), layout="constrained")
    axes = fig.subplots(1, 2)
    for col in range(2):
        ax = axes[col]
        ax.plot(data["q"][:, col], data["v"][:, col], lw=0.5, label=f"cart {col + 1}")
        ax.set_xlabel(_LABELS[0][col])
        ax.set_ylabel(_LABELS[1][col])
    axes[0].axvline(0.0, color="k", lw=0.8, label="wall: x1 = 0")
    for ax in axes:
        ax.legend(fontsize=8, loc="upper right")
    fig.suptitle("two carts, phase planes (thesis Fig. 2.9)")
    return fig


def plot_impulses(data: dict) -> Figure:
    """Fig. 2.10: the wall impulse of every step (N s), with the exact impact impulses."""
    fig = Figure(figsize=(10, 3.5), layout="constrained")
    ax = fig.subplots()
    hit = data["impulse"] > 0
    ax.vlines(data["t"][hit], 0.0, data["impulse"][hit], lw=1.0, label="time-stepping Λ_N")
    if "exact_impact_times" in data:
        ax.plot(data["exact_impact_times"], data["exact_impact_impulses"], "k+", ms=6,
                label="exact impacts")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("Λ_N [N s]")
    ax.legend(fontsize=8)
    ax.set_title("two carts, wall impulses per step (thesis Fig. 2.10)")
    return fig


def plot_convergence(study: dict) -> Figure:
    """Errors against the exact solution over dt (log-log) with a slope-1 guide."""
    fig = Figure(figsize=(5.5, 4.2), layout="constrained")
    ax = fig.subplots()
    dt = np.asarray(study["dt"])
    for key, label in (("q_max", "max |Δq| [m]"), ("q_mean", "mean |Δq| [m]"),
                       ("v_l1", "mean |Δv| [m/s]"), ("impulse_l1", "mean |ΔΣΛ| [N s]")):
        if key in study:
            slope = study.get("slope_" + key)
            tag = f"{label}, slope {slope:.2f}" if slope is not None else label
            ax.loglog(dt, study[key], "o-", label=tag)
    guide = np.asarray(study["q_mean"])[-1] * dt / dt[-1]
    ax.loglog(dt, guide, "k:", label="slope 1")
    ax.set_xlabel("dt [s]")
    ax.set_ylabel("error against the exact solution")
    ax.set_title(f"Moreau midpoint, two carts, {study['t_final']:g} s ({study['dtype']})")
    ax.legend(fontsize=7)
    return fig
