"""The bouncing ball's basin of Fig. 6.5 (thesis §6.2.1): by simulation of every state of a
raster until its next impact, and its analytic edge, the energy height
x + x'^2/(2g) = c^2/(2g eps^2); ``energy_curve`` draws such curves."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.grid import cell_centres
from jaxbasin.core.system import GOAL
from jaxbasin.simulate.hybrid import initial_state, integrate_until_stop

from .dynamics import BouncingBall


def bouncing_ball_basins(eps_values=(0.8, 1.0, 1.25), goal_speed: float = 8.0,
                         x_range=(0.0, 10.0), dx_range=(-15.0, 10.0), n=(80, 100),
                         dt: float = 0.02, gravity: float = 9.81) -> dict:
    """Fig. 6.5: B and G of the single bouncing ball for ε < 1, = 1, > 1.

    G = {x = 0, x' > c} (c = ``goal_speed``; ours, the thesis gives none). B (by simulation,
    ``BouncingBall`` + ``integrate_until_stop``): the states whose *next* impact rebounds
    faster than c (status GOAL after exactly one event), so that for ε < 1 part of G lies
    outside B (the thesis's point). Analytic boundary: energy height
    E = x + x'² / (2g) > c² / (2 g ε²)."""
    xs = cell_centres(*x_range, n[0])  # cell centres: x > 0, no state on the floor
    dxs = cell_centres(*dx_range, n[1])
    X, DX = np.meshgrid(xs, dxs, indexing="ij")
    pts = jnp.asarray(np.stack([X.ravel(), DX.ravel()], -1), jnp.float32)
    steps = int(math.ceil((abs(dx_range[0]) + abs(dx_range[1]) + math.sqrt(
        2 * gravity * x_range[1])) / gravity / dt)) + 4
    out = {"x": xs, "dx": dxs, "goal_speed": goal_speed, "eps": list(eps_values),
           "basin": [], "energy_threshold": []}

    def one(ball, p):
        st = integrate_until_stop(ball, initial_state(p), 0.0, dt, steps)
        return (st.status == GOAL) & (st.events == 1)

    run = jax.jit(jax.vmap(one, in_axes=(None, 0)))  # ε is a leaf: one compilation
    v = np.linspace(dxs[0], dxs[-1], 400)
    out["boundary"] = []
    for eps in eps_values:
        ball = BouncingBall(restitution=eps, goal_speed=goal_speed, gravity=gravity)
        out["basin"].append(np.asarray(run(ball, pts)).reshape(X.shape))
        e_star = goal_speed ** 2 / (2 * gravity * eps ** 2)
        out["energy_threshold"].append(e_star)
        out["boundary"].append(energy_curve(e_star, v, gravity, 0.0, np.inf))
    return out


def energy_curve(level: float, v, gravity: float, x_lo: float, x_hi: float):
    """The curve x + x'^2 / (2 g) = level over velocities ``v``, as (x, x') arrays, kept
    where x lies in [x_lo, x_hi] (the analytic boundaries of Fig. 6.5, 6.12, 6.13)."""
    x = level - np.asarray(v) ** 2 / (2 * gravity)
    ok = (x >= x_lo) & (x <= x_hi)
    return x[ok], np.asarray(v)[ok]
