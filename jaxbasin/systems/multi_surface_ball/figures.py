"""Data of the multi-surface ball's basin figures (thesis Fig. 6.12, 6.13): the learned and
analytic switch basins over (x, x')."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jaxbasin.core.grid import cell_centres

from .connect import MultiSurfaceSetup
from .exact import analytic_switch_intervals, switch_boundary
from .flight import flight_batch, height_ratio, max_flight_steps


def switch_basins_xdx(setup: MultiSurfaceSetup, connected: dict, n=(80, 100),
                      dx_range=(-15.0, 15.0)) -> dict:
    """Fig. 6.12 / 6.13: per subtask, the (x, x') states over the start surface from which the
    switch at the next apex succeeds, disconnected (goal G) and connected (G^red).

    Learned: a state is in the basin if its next apex (integrator) falls in a goal cell of
    the learned G (resp. G^red); analytic (horizon 1): the next apex is E = x + x'² / (2g)
    when rising and r_S E after the bounce when falling, inside the oracle's interval.
    ``connected`` is the output of ``connect``."""
    ball = setup.ball
    xs = cell_centres(0.0, setup.h_max, n[0])
    dxs = cell_centres(*dx_range, n[1])
    X, DX = np.meshgrid(xs, dxs, indexing="ij")
    pts = jnp.asarray(np.stack([X.ravel(), DX.ravel()], -1), jnp.float32)
    steps = max_flight_steps(ball, setup.h_max, setup.dt, dx_max=max(map(abs, dx_range)))
    res = connected["result"]
    pairs = [(r["from"] - 1, r["to"] - 1) for r in connected["subtasks"]]
    oracle = analytic_switch_intervals(setup.restitutions, setup.levels, pairs,
                                       connected["cyclic"], setup.law, setup.h_max)
    edges = setup.edges
    rows = []
    for k, (i, j) in enumerate(pairs):
        surf = jnp.full((pts.shape[0],), i, jnp.int32)
        apex = np.asarray(flight_batch(ball, pts, surf, setup.dt, steps)).reshape(X.shape)
        inside = np.isfinite(apex) & (apex < setup.h_max)
        cell = np.clip(np.searchsorted(edges, np.where(inside, apex, 0.0), side="right") - 1,
                       0, setup.n_cells - 1)
        learned = [inside & res.goal[k][cell], inside & res.goal_red[k][cell]]
        r_i = height_ratio(setup.restitutions[i], setup.law)
        energy = X + DX ** 2 / (2 * setup.gravity)
        next_apex = np.where(DX > 0, energy, r_i * energy)
        analytic = []
        for iv in (oracle["goal"][k], oracle["reduced"][k]):
            analytic.append(np.zeros_like(X, bool) if iv is None else
                            (next_apex >= iv[0]) & (next_apex < iv[1]))
        intervals = [oracle["goal"][k], oracle["reduced"][k]]
        rows.append({"from": i + 1, "to": j + 1, "learned": learned, "analytic": analytic,
                     "intervals": intervals, "ratio": r_i,
                     "boundaries": [switch_boundary(iv, r_i, xs, dxs, setup.gravity)
                                    for iv in intervals]})
    return {"x": xs, "dx": dxs, "subtasks": rows, "gravity": setup.gravity, "law": setup.law}
