"""What every ``jaxbasin gait SYSTEM`` plan shares (issue 15): the options as data, their
checks, and the printed report of a passive period-one gait on a slope and its step map's
eigenvalues (thesis §2.3.1, §5.2.1).

A system's gait plan is ``gait_plan(find, default_guess, ...)``, declared in its package:
``find(slope, dt, tol, max_iter, guess) -> dict`` with ``theta``, ``dtheta`` (the stance
leg's angle and rate just after a heel strike, rad and rad/τ), ``period`` (τ),
``eigenvalues`` (complex, of the step map at the gait), ``eigenvalues_method`` (how they
were computed), ``iterations`` and ``change`` (the last ``|P(z) - z|``, None if not
tracked); it raises ``RuntimeError`` when no gait is found. ``default_guess(slope)`` is the
start of the iteration without ``--guess``.

Printed (``report_lines``): the system, slope and dt; ``theta``, ``dtheta``, ``period``; the
eigenvalues with their largest modulus and method; the iterations. With ``--json`` one
object (``gait_record``): ``system``, ``slope``, ``dt``, ``theta``, ``dtheta``,
``period``, ``eigenvalues`` (a list of ``{"real": .., "imag": ..}``, sorted by real then
imaginary part), ``eigenvalues_method``, ``iterations``, ``change``, ``guess``, ``tol``,
``max_iter``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from functools import partial

from jaxbasin.problems.problem import CommandPlan, Option

#: ``--slope`` (rad): its (low open, high closed] range and default (Garcia et al. 1998's).
SLOPE_RANGE = (0.0, 0.3)
DEFAULT_SLOPE = 0.009
#: ``--dt`` (τ): its (low open, high closed] range.
DT_RANGE = (0.0, 0.1)
#: ``--max-iter``: its [low, high] range.
MAX_ITER_RANGE = (1, 1000)


def gait_options(*, dt: float, dt_meaning: str, tol: float, max_iter: int,
                 guess_default: str) -> tuple[Option, ...]:
    """``--slope``, ``--dt`` (default ``dt``; ``dt_meaning`` says what it is, e.g. "the
    RK4 step"), ``--guess`` (``guess_default`` describes the default), ``--tol``,
    ``--max-iter`` and ``--json``."""
    return (
        Option(("--slope",), {"type": float, "default": DEFAULT_SLOPE,
                              "help": "slope γ in rad, in (0, 0.3] (default "
                                      f"{DEFAULT_SLOPE:g}, Garcia's)"}),
        Option(("--dt",), {"type": float, "default": dt,
                           "help": f"{dt_meaning} in τ, in (0, 0.1] (default {dt:g})"}),
        Option(("--guess",), {"metavar": "TH,DTH",
                              "help": f"start of the iteration (default {guess_default})"}),
        Option(("--tol",), {"type": float, "default": tol,
                            "help": f"stop when the update is below this (default {tol:g})"}),
        Option(("--max-iter",), {"type": int, "default": max_iter,
                                 "help": f"iterations at most (default {max_iter})"}),
        Option(("--json",), {"action": "store_true", "help": "print one JSON object"}),
    )


def gait_plan(find: Callable, default_guess: Callable, *, help: str, dt: float,
              dt_meaning: str, tol: float, max_iter: int, guess_default: str,
              summary: str = "") -> CommandPlan:
    """The ``CommandPlan`` of ``jaxbasin gait SYSTEM`` (module docstring): its options
    (``gait_options``) with the system's defaults, run by ``run_gait``."""
    return CommandPlan(run=partial(run_gait, find=find, default_guess=default_guess),
                       help=help, summary=summary,
                       options=gait_options(dt=dt, dt_meaning=dt_meaning, tol=tol,
                                            max_iter=max_iter, guess_default=guess_default))


def check_in_range(name: str, value: float, bounds: tuple[float, float]) -> None:
    """ValueError unless ``value`` is finite and in ``(low, high]``."""
    low, high = bounds
    if not math.isfinite(value) or not low < value <= high:
        raise ValueError(f"{name} must be in ({low:g}, {high:g}], got {value!r}")


def parse_guess(text: str) -> tuple[float, float]:
    """``--guess THETA,DTHETA`` as two finite numbers; ValueError naming ``--guess``."""
    try:
        guess = tuple(float(x) for x in text.split(","))
    except ValueError:
        guess = ()
    if len(guess) != 2 or not all(math.isfinite(x) for x in guess):
        raise ValueError(f"--guess must be two finite numbers THETA,DTHETA, got {text!r}")
    return guess


def check_gait_args(args, default_guess: Callable) -> tuple[float, float, float, int,
                                                               tuple[float, float]]:
    """``(slope, dt, tol, max_iter, guess)`` of parsed options (``guess``:
    ``default_guess(slope)`` without ``--guess``); ValueError naming the option and its
    range."""
    check_in_range("--slope", args.slope, SLOPE_RANGE)
    check_in_range("--dt", args.dt, DT_RANGE)
    tol, max_iter = args.tol, args.max_iter
    if not math.isfinite(tol) or not 0.0 < tol < 1.0:
        raise ValueError(f"--tol must be in (0, 1), got {tol!r}")
    low, high = MAX_ITER_RANGE
    if not low <= max_iter <= high:
        raise ValueError(f"--max-iter must be in [{low}, {high}], got {max_iter!r}")
    guess = default_guess(args.slope) if args.guess is None else parse_guess(args.guess)
    return args.slope, args.dt, tol, max_iter, guess


def sorted_eigenvalues(values) -> list[complex]:
    """Eigenvalues as Python complex numbers, by real then imaginary part."""
    import numpy as np

    return sorted(np.asarray(values).tolist(), key=lambda c: (c.real, c.imag))


def gait_record(name: str, slope: float, dt: float, tol: float, max_iter: int, guess,
                gait: dict) -> dict:
    """The ``--json`` object of a found gait (module docstring)."""
    ev = sorted_eigenvalues(gait["eigenvalues"])
    return {"system": name, "slope": slope, "dt": dt, "theta": gait["theta"],
            "dtheta": gait["dtheta"], "period": gait["period"],
            "eigenvalues": [{"real": float(c.real), "imag": float(c.imag)} for c in ev],
            "eigenvalues_method": gait["eigenvalues_method"],
            "iterations": gait["iterations"], "change": gait["change"],
            "guess": list(guess), "tol": tol, "max_iter": max_iter}


def report_lines(name: str, slope: float, dt: float, gait: dict) -> list[str]:
    """The printed report of a found gait, one string per line."""
    ev = sorted_eigenvalues(gait["eigenvalues"])
    text = ", ".join(f"{c.real:.5f} {'+' if c.imag >= 0 else '-'} {abs(c.imag):.5f}i"
                     for c in ev)
    return [f"{name}, slope {slope:g} rad, dt {dt:g} τ: period-one gait just after a "
            "heel strike",
            f"  theta   {gait['theta']:.10f} rad",
            f"  dtheta  {gait['dtheta']:.10f} rad/τ",
            f"  period  {gait['period']:.10f} τ",
            f"  eigenvalues  {text}  (modulus {max(abs(c) for c in ev):.5f}; "
            f"{gait['eigenvalues_method']})",
            f"  iterations {gait['iterations']}" + (
                "" if gait["change"] is None else f", last |P(z) - z| {gait['change']:.2g}")]


def run_gait(problem, args, *, find: Callable, default_guess: Callable) -> int:
    """``jaxbasin gait SYSTEM``: checks the options, finds the gait (``find``; its
    ``RuntimeError`` -- the iteration left the basin or did not converge -- becomes a
    ``ValueError`` naming the guess and slope) and prints the report or, with ``--json``,
    the record."""
    slope, dt, tol, max_iter, guess = check_gait_args(args, default_guess)
    try:
        gait = find(slope, dt, tol, max_iter, guess)
    except RuntimeError as err:
        raise ValueError(f"no period-one gait found from --guess {guess[0]:g},{guess[1]:g} "
                         f"at --slope {slope:g}: {err}") from None
    if args.json:
        print(json.dumps(gait_record(problem.name, slope, dt, tol, max_iter, guess, gait),
                         indent=2))
        return 0
    print("\n".join(report_lines(problem.name, slope, dt, gait)))
    return 0
