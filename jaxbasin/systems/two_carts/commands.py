"""The two carts' command plans: ``jaxbasin simulate two-carts`` (thesis §2.4.1, Fig.
2.5-2.10).

Writes ``OUT/trajectory.npz`` (arrays ``t`` (n,), ``q`` (n, 2), ``v`` (n, 2), ``impulse``
(n,), and ``closed``, ``residual``, ``status``, ``dt``), ``OUT/summary.json`` and the
thesis's figures: ``positions_velocities.png`` (Fig. 2.8), ``phase_planes.png`` (Fig.
2.9), ``impulses.png`` (Fig. 2.10), overlaid with the exact event-driven solution unless
``--no-exact``; ``--convergence`` adds ``convergence.png`` and ``convergence.json`` (errors
against the exact solution for dt = 4, 2, 1, 0.5 ms). Units: m, s.
"""

from __future__ import annotations

import numpy as np

from jaxbasin.core.jsonio import write_json
from jaxbasin.core.system import RUNNING
from jaxbasin.problems.problem import CommandPlan, Option
from jaxbasin.problems.simulate import (
    check_span,
    output_folder,
    save_figures,
    save_trajectory,
    time_span_options,
    write_summary,
)

DEFAULT_OUT = "runs/two-carts"
#: Steps (t_final / dt) a run may take at most.
MAX_STEPS = 20_000_000
#: The time steps (s) of ``--convergence``, in float64.
CONVERGENCE_DTS = (4e-3, 2e-3, 1e-3, 5e-4)
ARRAYS = ("t", "q", "v", "impulse", "closed", "residual", "status", "dt")


def check_simulate_args(args) -> None:
    """ValueError naming the option and its allowed range."""
    check_span(args, MAX_STEPS)


def run_summary(args, data: dict) -> dict:
    """``summary.json`` without the errors: the settings, steps, total impulse, largest
    residual and unsolved steps."""
    return {"system": "two-carts", "dt": args.dt, "t_final": args.t_final,
            "dtype": args.dtype,
            "steps": int(data["t"].size - 1),
            "impulse_total": float(data["impulse"].sum()),
            "max_residual": float(data["residual"].max()),
            "unsolved_steps": int((data["status"] != RUNNING).sum())}


def run_simulate(problem, args) -> int:
    """``jaxbasin simulate two-carts`` (module docstring)."""
    from . import plots
    from .exact import errors_against_exact, exact_solution, with_exact
    from .simulate import convergence_study, simulate_two_carts

    check_simulate_args(args)
    out = output_folder(args.out)
    data = simulate_two_carts(args.dt, args.t_final, dtype=args.dtype)
    exact = None if args.no_exact else exact_solution(t_final=args.t_final)
    if exact is not None:
        data = with_exact(data, exact)
    save_trajectory(out, {k: data[k] for k in ARRAYS})
    figures = {"positions_velocities.png": plots.plot_time_histories(data),
               "phase_planes.png": plots.plot_phase_planes(data),
               "impulses.png": plots.plot_impulses(data)}
    summary = run_summary(args, data)
    if exact is not None:
        summary["errors_vs_exact"] = errors_against_exact(data, exact)
    if args.convergence:
        study = convergence_study(CONVERGENCE_DTS, args.t_final, dtype="float64",
                                  exact=exact)
        figures["convergence.png"] = plots.plot_convergence(study)
        write_json(out / "convergence.json",
                   {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                    for k, v in study.items()})
    save_figures(out, figures)
    write_summary(out, summary)
    print(f"wrote {out / 'trajectory.npz'}, summary.json and {', '.join(figures)} in {out}")
    return 0


SIMULATE_PLAN = CommandPlan(
    run=run_simulate, help="two carts and a wall (thesis Fig. 2.5-2.10)",
    options=(*time_span_options(1e-3, 60.0, "s", DEFAULT_OUT, ", the thesis's Te"),
             Option(("--dtype",), {"choices": ("float32", "float64"), "default": "float32",
                                   "help": "floating-point precision (default float32)"}),
             Option(("--no-exact",), {"action": "store_true",
                                      "help": "skip the exact event-driven solution in the "
                                              "figures"}),
             Option(("--convergence",), {"action": "store_true",
                                         "help": "also measure and plot the errors against "
                                                 "the exact solution for dt = 4, 2, 1, 0.5 ms "
                                                 "over --t-final"})),
    summary="Moreau run against the exact event-driven solution (Fig. 2.8-2.10)")
