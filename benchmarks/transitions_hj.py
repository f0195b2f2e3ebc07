"""hj_reachability on the controlled cubic system, for the transition-table comparison
(issue 13; benchmarks/RESULTS.md, "Transition tables"). Not a dependency of jaxbasin: run it with a
separate environment that has hj_reachability (0.7.0 here), from the repository root:

    /tmp/hjvenv/bin/python benchmarks/transitions_hj.py [--accuracy low,very_high]
                                                        [--horizons 3,10] [--n 201]

The cubic system of thesis §5.1.1 (x1' = -x1³ + a² x1 + u, |u| <= 0.5, x2' = -x2, a = 1):
reach the goal square |x - (a, 0)|_inf < 0.15 within T while avoiding the sink square
around (-a, 0), on an n × n grid over [-2, 2]², with hj_reachability's published solver
settings ("low" ... "very_high"). The value is positive where the goal is reached (terminal
value -l, the controller maximizes, reach: max(v, -l) each step; avoid: min(v, -o)). Prints
one JSON line per run: the solve time and precision/recall against the closed-form basin
``jaxbasin.systems.cubic.dynamics.controlled_basin`` (no time limit) on the grid's nodes.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import hj_reachability as hj
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

A, UMAX, R = 1.0, 0.5, 0.15


class Cubic(hj.ControlAndDisturbanceAffineDynamics):
    """The controlled cubic system with no disturbance."""

    def __init__(self):
        super().__init__("max", "min", hj.sets.Box(jnp.array([-UMAX]), jnp.array([UMAX])),
                         hj.sets.Box(jnp.zeros(1), jnp.zeros(1)))

    def open_loop_dynamics(self, s, t):
        return jnp.array([-s[0] ** 3 + A * A * s[0], -s[1]])

    def control_jacobian(self, s, t):
        return jnp.array([[1.0], [0.0]])

    def disturbance_jacobian(self, s, t):
        return jnp.zeros((2, 1))


def solve(accuracy: str, horizon: float, n: int) -> dict:
    from jaxbasin.systems.cubic.dynamics import controlled_basin

    grid = hj.Grid.from_lattice_parameters_and_boundary_conditions(
        hj.sets.Box(np.array([-2.0, -2.0]), np.array([2.0, 2.0])), (n, n))
    x = grid.states
    goal = jnp.maximum(jnp.abs(x[..., 0] - A), jnp.abs(x[..., 1])) - R  # < 0 inside
    sink = R - jnp.maximum(jnp.abs(x[..., 0] + A), jnp.abs(x[..., 1]))  # > 0 inside

    def post(t, v):
        return jnp.minimum(jnp.maximum(v, -goal), -sink)

    settings = hj.SolverSettings.with_accuracy(accuracy, value_postprocessor=post)
    t0 = time.perf_counter()
    v = hj.solve(settings, Cubic(), grid, np.array([0.0, -horizon]), -goal,
                 progress_bar=False)[-1]
    v.block_until_ready()
    seconds = time.perf_counter() - t0
    xs = np.asarray(x)
    ref = controlled_basin(A, UMAX, R, xs[..., 0], xs[..., 1])
    m = np.asarray(v) > 0
    inter = int((m & ref).sum())
    return {"tool": "hj_reachability", "version": getattr(hj, "__version__", "?"),
            "accuracy": accuracy, "T": horizon, "grid": f"{n}x{n}",
            "seconds_incl_compile": seconds, "precision": inter / max(int(m.sum()), 1),
            "recall": inter / int(ref.sum()), "points_in": int(m.sum())}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--accuracy", default="low,very_high")
    ap.add_argument("--horizons", default="3,10")
    ap.add_argument("--n", type=int, default=201)
    args = ap.parse_args()
    for acc in args.accuracy.split(","):
        for horizon in (float(v) for v in args.horizons.split(",")):
            print(json.dumps(solve(acc, horizon, args.n)), flush=True)


if __name__ == "__main__":
    main()
