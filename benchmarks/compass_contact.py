"""The three-contact compass walker against the ODE walker (issue 15, item 1 and learning (a)).

    python benchmarks/compass_contact.py [--episodes N] [--points P] [--out DIR]

1. step map: from the same double-stance states, the time-stepped map (float64) against the
   ODE walker's for dt = 4, 2, 1, 0.5 ms-equivalents (τ units), with the log-log slope;
2. period-one gait of the time-stepped walker (dt = 1e-3) against the ODE walker's
   (``jaxbasin.systems.compass_walker.gait.find_period_one_gait``, float64);
3. one-step basins learned with the same Q engine and the same episodes: the three-contact
   walker (``contact_walker_setup``) and the ODE walker (``walker_setup``), each compared
   with the actuated bound and with each other.

Prints a JSON summary and writes figures to ``docs/figures/compass_contact_*.png`` and the
raw data to ``DIR`` (default runs/compass_contact).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax
import numpy as np

from jaxbasin.basins.basin import compare_masks
from jaxbasin.problems.setup import run_experiment
from jaxbasin.systems.compass_contact.gait import find_contact_gait, map_convergence
from jaxbasin.systems.compass_contact.plots import (
    plot_basin_comparison,
    plot_map_convergence,
    plot_walk,
)
from jaxbasin.systems.compass_contact.problem import contact_walker_setup
from jaxbasin.systems.compass_contact.simulate import simulate_contact_walker
from jaxbasin.systems.compass_walker.dynamics import CompassWalker
from jaxbasin.systems.compass_walker.gait import find_period_one_gait
from jaxbasin.systems.compass_walker.problem import walker_setup

FIGURES = Path(__file__).resolve().parents[1] / "docs" / "figures"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=200_000)
    ap.add_argument("--batch", type=int, default=4096)
    ap.add_argument("--points", type=int, default=16)
    ap.add_argument("--out", default="runs/compass_contact")
    ap.add_argument("--skip-learning", action="store_true")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    FIGURES.mkdir(parents=True, exist_ok=True)
    summary = {}

    # 1. step map convergence
    rng = np.random.default_rng(0)
    theta = rng.uniform(0.12, 0.3, args.points)
    dtheta = -theta * rng.uniform(0.85, 1.15, args.points)
    t0 = time.perf_counter()
    conv = map_convergence(theta, dtheta, dts=(4e-3, 2e-3, 1e-3, 5e-4))
    summary["map"] = {"dt": conv["dt"].tolist(), "max_error": conv["error"].tolist(),
                      "mean_error": conv["mean_error"].tolist(),
                      "period_error": conv["period_error"].tolist(),
                      "slope_max": conv["slope"],
                      "slope_mean": float(np.polyfit(np.log(conv["dt"]),
                                                     np.log(conv["mean_error"]), 1)[0]),
                      "outcome_agreement": conv["agree"].tolist(),
                      "points_striking_in_ode": int((conv["ode"]["status"] == 1).sum()),
                      "points": int(args.points), "seconds": time.perf_counter() - t0}
    plot_map_convergence(conv).savefig(FIGURES / "compass_contact_map.png", dpi=110)

    # 2. gait
    t0 = time.perf_counter()
    with jax.enable_x64(True):
        ode_gait = find_period_one_gait(CompassWalker(torques=(0.0,)), h=1e-3, tol=1e-12)
    gait = find_contact_gait(guess=(ode_gait.theta, ode_gait.dtheta))
    summary["gait"] = {"ode": [ode_gait.theta, ode_gait.dtheta, ode_gait.period],
                       "contact": [gait["theta"], gait["dtheta"], gait["period"]],
                       "difference": [gait["theta"] - ode_gait.theta,
                                      gait["dtheta"] - ode_gait.dtheta,
                                      gait["period"] - ode_gait.period],
                       "iterations": gait["iterations"], "last_change": gait["change"],
                       "converged": gait["converged"], "uncertainty": gait["uncertainty"],
                       "seconds": time.perf_counter() - t0}
    walk = simulate_contact_walker(gait["theta"], gait["dtheta"], t_final=12.0)
    plot_walk(walk, every=200).savefig(FIGURES / "compass_contact_walk.png", dpi=110)
    summary["walk"] = {"strikes": int(walk["strikes"].sum()),
                       "modes_seen": sorted({int(m) for m in walk["modes"][1:]}),
                       "final_status": int(walk["status"][-1])}
    print(json.dumps(summary, indent=1), flush=True)

    # 3. learning
    if not args.skip_learning:
        runs = {}
        for name, setup in (
                ("compass-contact", contact_walker_setup(batch=args.batch,
                                                         episodes=args.episodes)),
                ("compass-walker", walker_setup(batch=args.batch, episodes=args.episodes,
                                                points=48))):
            exp = run_experiment(setup, verify=False)
            runs[name] = exp
            summary[name] = {"episodes": exp.result.episodes,
                             "seconds": exp.result.seconds,
                             "episodes_per_s": exp.result.episodes_per_s,
                             "vs_actuated_bound": exp.comparison.as_dict(),
                             "settings": {k: v for k, v in setup.extras.items()}}
            print(name, json.dumps(summary[name]), flush=True)
        a, b = runs["compass-contact"].mask, runs["compass-walker"].mask
        summary["contact_vs_ode_learned"] = compare_masks(a, b).as_dict()
        setup = runs["compass-contact"].setup
        fig = plot_basin_comparison(setup.axes, {
            f"three-contact walker, {args.episodes} episodes": a,
            f"ODE walker, {args.episodes} episodes": b,
            "actuated bound": setup.reference}, reference=setup.reference)
        fig.savefig(FIGURES / "compass_contact_basins.png", dpi=110)
        np.savez(out / "basins.npz", contact=a, ode=b, bound=setup.reference,
                 theta=setup.axes["theta"], dtheta=setup.axes["dtheta"])
    print(json.dumps(summary, indent=1, default=float))
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float))


if __name__ == "__main__":
    main()
