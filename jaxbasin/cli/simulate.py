"""``jaxbasin simulate``: time-stepped simulations (thesis §2.4.1).

    jaxbasin simulate two-carts [--dt DT] [--t-final T] [--out DIR] [--dtype float32|float64]
                                [--no-exact] [--convergence]
    jaxbasin simulate compass-contact|four-link|seven-link ...   (``jaxbasin.cli.walkers``)

Writes ``DIR/trajectory.npz`` (arrays ``t`` (n,), ``q`` (n, 2), ``v`` (n, 2), ``impulse``
(n,), and ``closed``, ``residual``, ``status``, ``dt``) and the thesis's figures:
``positions_velocities.png`` (Fig. 2.8), ``phase_planes.png`` (Fig. 2.9),
``impulses.png`` (Fig. 2.10), overlaid with the exact event-driven solution unless
``--no-exact``; ``--convergence`` adds ``convergence.png`` and ``convergence.json`` (errors
against the exact solution for dt = 4, 2, 1, 0.5 ms). A thin layer over
``jaxbasin.systems.two_carts.problem``. Wire it into the main parser with
``add_simulate_parser(subparsers)``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from jaxbasin.problems.checks import check_time_span

DEFAULT_OUT = "runs/two-carts"
DT_RANGE = (0.0, 0.1)  # (low open, high closed], s
T_FINAL_RANGE = (0.0, 1e4)
MAX_STEPS = 20_000_000
CONVERGENCE_DTS = (4e-3, 2e-3, 1e-3, 5e-4)
ARRAYS = ("t", "q", "v", "impulse", "closed", "residual", "status", "dt")


def add_simulate_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``simulate`` sub-command (with its ``two-carts`` system and the walkers
    of ``jaxbasin.cli.walkers``) on an ``add_subparsers()`` object."""
    p = subparsers.add_parser("simulate", help="time-stepped simulation (Moreau midpoint, "
                                               "thesis §2.4.1)")
    systems = p.add_subparsers(dest="simulate_system", required=True, metavar="SYSTEM")
    c = systems.add_parser("two-carts", help="two carts and a wall (thesis Fig. 2.5-2.10)")
    c.add_argument("--dt", type=float, default=1e-3, help="time step in s, in (0, 0.1] "
                                                          "(default 0.001)")
    c.add_argument("--t-final", type=float, default=60.0,
                   help="end time in s, in (0, 10000] (default 60, the thesis's Te)")
    c.add_argument("--out", default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    c.add_argument("--dtype", choices=("float32", "float64"), default="float32",
                   help="floating-point precision (default float32)")
    c.add_argument("--no-exact", action="store_true",
                   help="skip the exact event-driven solution in the figures")
    c.add_argument("--convergence", action="store_true",
                   help="also measure and plot the errors against the exact solution for "
                        "dt = 4, 2, 1, 0.5 ms over --t-final")
    c.set_defaults(func=cmd_simulate_two_carts)
    from jaxbasin.cli.walkers import add_walker_parsers

    add_walker_parsers(systems)  # compass-contact, four-link, seven-link
    return p


def check_two_carts_args(args) -> None:
    """ValueError naming the option and its allowed range."""
    check_time_span(args.dt, args.t_final, DT_RANGE, T_FINAL_RANGE, MAX_STEPS)


def cmd_simulate_two_carts(args) -> int:
    from jaxbasin.systems.two_carts import plots
    from jaxbasin.systems.two_carts.exact import errors_against_exact, exact_solution, with_exact
    from jaxbasin.systems.two_carts.simulate import convergence_study, simulate_two_carts

    check_two_carts_args(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    data = simulate_two_carts(args.dt, args.t_final, dtype=args.dtype)
    exact = None if args.no_exact else exact_solution(t_final=args.t_final)
    if exact is not None:
        data = with_exact(data, exact)
    np.savez(out / "trajectory.npz", **{k: data[k] for k in ARRAYS})
    figures = {"positions_velocities.png": plots.plot_time_histories(data),
               "phase_planes.png": plots.plot_phase_planes(data),
               "impulses.png": plots.plot_impulses(data)}
    summary = {"dt": args.dt, "t_final": args.t_final, "dtype": args.dtype,
               "steps": int(data["t"].size - 1),
               "impulse_total": float(data["impulse"].sum()),
               "max_residual": float(data["residual"].max()),
               "unsolved_steps": int((data["status"] != 0).sum())}
    if exact is not None:
        summary["errors_vs_exact"] = errors_against_exact(data, exact)
    if args.convergence:
        study = convergence_study(CONVERGENCE_DTS, args.t_final, dtype="float64",
                                     exact=exact)
        figures["convergence.png"] = plots.plot_convergence(study)
        (out / "convergence.json").write_text(json.dumps(
            {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in study.items()},
            indent=2))
    for name, fig in figures.items():
        fig.savefig(out / name, dpi=110)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary, indent=2))
    print(f"wrote {out / 'trajectory.npz'} and {', '.join(figures)} in {out}")
    return 0
