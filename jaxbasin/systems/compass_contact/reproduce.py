"""The three-contact compass walker's entries of ``jaxbasin reproduce``: its step map and
period-one gait against the ODE walker's (thesis §2.4.1, Fig. 6.14), and balance as
contact modes (§6.3, Fig. 6.14–6.16; opt-in, ``jaxbasin balance compass-contact`` at its
defaults through ``jaxbasin.problems.balance.run_balance``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxbasin.problems.reproduce import (
    Check,
    Outcome,
    Reproduction,
    at_least,
    save_png,
    within,
)


def _compass_contact(quick: bool, out: Path) -> Outcome:
    """The three-contact walker's step map against the ODE walker's over dt, and its
    period-one gait against the ODE gait (``benchmarks/compass_contact.py`` items 1-2)."""
    import jax

    from jaxbasin.systems.compass_walker.dynamics import CompassWalker
    from jaxbasin.systems.compass_walker.gait import find_period_one_gait

    from .gait import find_contact_gait, map_convergence
    from .plots import plot_map_convergence

    points, dts = (6, (4e-3, 2e-3)) if quick else (16, (4e-3, 2e-3, 1e-3))
    rng = np.random.default_rng(0)  # the benchmark's start points
    theta = rng.uniform(0.12, 0.3, points)
    dtheta = -theta * rng.uniform(0.85, 1.15, points)
    conv = map_convergence(theta, dtheta, dts=dts)
    figures = [save_png(plot_map_convergence(conv), out, "step_map.png")]
    with jax.enable_x64(True):
        ode = find_period_one_gait(CompassWalker(torques=(0.0,)), h=1e-3, tol=1e-12)
    gait = find_contact_gait(guess=(ode.theta, ode.dtheta))
    diff = {"theta": gait["theta"] - ode.theta, "dtheta": gait["dtheta"] - ode.dtheta,
            "period": gait["period"] - ode.period}
    checks = [within(f"step-map error |Δθ| + |Δθ'| vs the ODE walker at dt = {dt:g} τ",
                     float(e), 0.0, 5.0 * dt, "5·dt") for dt, e in zip(dts, conv["error"],
                                                                     strict=True)]
    checks += [Check("fitted order of the step-map error (log-log slope over dt)",
                     conv["slope"], 1.0, "in (0.7, 1.4): first order", None,
                     bool(0.7 < conv["slope"] < 1.4)),
               at_least("points with the same outcome (strike or not) as the ODE walker, "
                        "finest dt", float(conv["agree"][-1]), 1.0),
               within("period-one gait θ vs the ODE gait (rad)", gait["theta"], ode.theta,
                      1e-2),
               within("period-one gait θ' vs the ODE gait (rad/τ)", gait["dtheta"],
                      ode.dtheta, 1e-2)]
    numbers = {"dt": conv["dt"].tolist(), "max_error": conv["error"].tolist(),
               "mean_error": conv["mean_error"].tolist(),
               "period_error": conv["period_error"].tolist(), "slope": conv["slope"],
               "agree": conv["agree"].tolist(),
               "gait": {"contact": [gait["theta"], gait["dtheta"], gait["period"]],
                        "ode": [ode.theta, ode.dtheta, ode.period], "difference": diff,
                        "iterations": gait["iterations"], "last_change": gait["change"]}}
    return Outcome(
        "step-map error " + " → ".join(f"{e:.2e}" for e in conv["error"]) + " at dt = "
        + ", ".join(f"{d:g}" for d in dts) + f" τ (order {conv['slope']:.2f}); gait "
        f"Δθ {diff['theta']:+.1e}, Δθ' {diff['dtheta']:+.1e}, Δperiod {diff['period']:+.1e} τ",
        numbers, checks,
        "Learning the one-step basin of the three-contact walker (benchmarks/"
        "compass_contact.py item 3, minutes of learning) is not run here; its reference is the "
        "actuated bound (benchmarks/RESULTS.md).", figures,
        {"points": points, "dts": list(dts), "seed": 0, "dtype": "float64",
         "gait_dt": 1e-3, "ode_h": 1e-3})


def _balance(quick: bool, out: Path) -> Outcome:
    """``jaxbasin balance compass-contact`` at its defaults (``run_balance``): each
    configuration sequence's answer (Algorithm 6.1) with its simulation evidence."""
    from jaxbasin.problems import registry
    from jaxbasin.problems.balance import run_balance

    res = run_balance(registry.get_with_plan("compass-contact", "balance"), out=out)
    checks, numbers = [], {}
    for seq in res["sequences"]:
        ev = seq["evidence"]
        numbers[seq["name"]] = {"sequence": seq["sequence"], "possible": seq["possible"],
                                "cells": len(seq["cells"]), "evidence": ev}
        for side in ("possible", "impossible"):
            n, hit = ev.get(f"checked_{side}", 0), ev.get(f"realised_{side}", 0)
            if n:
                checks.append(Check(f"{seq['name']} ({seq['sequence']}): states the tables "
                                    f"call {side} realised in simulation", hit / n,
                                    1.0 if side == "possible" else 0.0,
                                    "", None))
    return Outcome(
        "; ".join(f"{k}: {'possible' if v['possible'] else 'impossible'} from {v['cells']} "
                  "cells" for k, v in numbers.items()), numbers, checks,
        "No closed-form or exhaustive reference exists for the walker's contact-mode "
        "basins: the evidence is a bounded simulation search from sampled states "
        "(docs/balance.md), so a state it does not realise is not proven impossible.",
        [str(f) for f in res["figures"]], {"system": res["system"], "command":
                                           "jaxbasin balance compass-contact"})


STEP_MAP_AND_GAIT = Reproduction(
    "compass-contact", "§2.4.1, Fig. 6.14",
    "three-contact compass walker (Moreau time-stepping) vs the ODE walker", "§2.4.1, §6.3",
    "Time-stepping handles the walker's contacts (stance foot, swing foot, hip; Fig. 6.14) "
    "without event location, at first order in dt (§2.4.1); its step map and period-one "
    "gait should converge to the event-driven walker's (§5.2).",
    "jaxbasin reproduce --only compass-contact (benchmarks/compass_contact.py adds dt = "
    "5·10^-4 τ and the learning)", _compass_contact,
    "6 start points at dt = 4, 2 ·10^-3 τ instead of 16 at 4, 2, 1 ·10^-3 τ (the gait is "
    "found at dt = 10^-3 either way)", ("compass-contact",), quick_seconds=55.0)
BALANCE = Reproduction(
    "balance", "§6.3 (Fig. 6.14–6.16)", "balance as contact modes: the compass walker",
    "§6.3",
    "Balance as sequences of contact configurations: one M-table per transition between "
    "non-fall configurations, connected with Algorithms 6.1/6.2, answers whether a "
    "configuration sequence (step, run, backward step, standing) is possible and from "
    "where.", "jaxbasin balance compass-contact", _balance, systems=("compass-contact",),
    opt_in="about 7 min or more on 2 cores (16 subtasks learned and each answer checked by "
           "simulation), longer than the rest of a full run")

#: The entries of ``jaxbasin reproduce`` (``Problem.reproductions``).
REPRODUCTIONS = (STEP_MAP_AND_GAIT, BALANCE)
