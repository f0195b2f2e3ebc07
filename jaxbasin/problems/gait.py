"""What every ``jaxbasin gait SYSTEM`` plan shares (issue 15): the options as data, their
checks, and the printed report of a passive period-one gait on a slope and its step map's
eigenvalues (thesis §2.3.1, §5.2.1).

A system's gait plan is ``gait_plan(find, default_guess, ...)``, declared in its package:
``find(slope, dt, tol, max_iter, guess) -> dict`` with ``theta``, ``dtheta`` (the stance
leg's angle and rate just after a heel strike, rad and rad/τ), ``period`` (τ),
``eigenvalues`` (complex, of the step map at the gait), ``eigenvalues_method`` (how they
were computed), ``iterations``, ``change`` (the last ``|P(z) - z|``, None if not tracked),
``converged`` (bool: the iteration met ``tol``) and ``uncertainty`` (the estimated error of
``theta`` and ``dtheta``, rad and rad/τ, None if not estimated); optional ``extra`` (a dict
of plain data the record carries as it is, e.g. the gait's limit as dt -> 0). It raises
``RuntimeError`` when no gait is found. ``default_guess(slope)`` is the start of the
iteration without ``--guess``. A plan may declare ``extra_options`` whose values reach
``find`` as keywords.

An unconverged gait is never reported as a gait: the report says NOT CONVERGED, the record
has ``"converged": false``, and the command exits with status 1 unless
``--allow-unconverged``.

Printed (``report_lines``): the system, slope and dt; ``theta``, ``dtheta``, ``period``,
the uncertainty; the eigenvalues with their largest modulus and method; the iterations and
whether they converged. With ``--json`` one object (``gait_record``): ``system``,
``slope``, ``dt``, ``theta``, ``dtheta``, ``period``, ``converged``, ``uncertainty``,
``eigenvalues`` (a list of ``{"real": .., "imag": ..}``, sorted by real then imaginary
part), ``eigenvalues_method``, ``iterations``, ``change``, ``guess``, ``tol``,
``max_iter``, then the ``extra`` entries.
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
        Option(("--allow-unconverged",), {
            "action": "store_true",
            "help": "exit 0 even when the iteration did not converge (the report still "
                    "says it did not)"}),
        Option(("--json",), {"action": "store_true", "help": "print one JSON object"}),
    )


def gait_plan(find: Callable, default_guess: Callable, *, help: str, dt: float,
              dt_meaning: str, tol: float, max_iter: int, guess_default: str,
              summary: str = "", extra_options: tuple[Option, ...] = (),
              extra_names: tuple[str, ...] = ()) -> CommandPlan:
    """The ``CommandPlan`` of ``jaxbasin gait SYSTEM`` (module docstring): its options
    (``gait_options``) with the system's defaults plus ``extra_options``, whose parsed
    values named ``extra_names`` (argparse's ``dest``) reach ``find`` as keywords; run by
    ``run_gait``."""
    return CommandPlan(run=partial(run_gait, find=find, default_guess=default_guess,
                                   extra_names=tuple(extra_names)),
                       help=help, summary=summary,
                       options=gait_options(dt=dt, dt_meaning=dt_meaning, tol=tol,
                                            max_iter=max_iter, guess_default=guess_default)
                       + tuple(extra_options))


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
            "converged": bool(gait["converged"]), "uncertainty": gait["uncertainty"],
            "eigenvalues": [{"real": float(c.real), "imag": float(c.imag)} for c in ev],
            "eigenvalues_method": gait["eigenvalues_method"],
            "iterations": gait["iterations"], "change": gait["change"],
            "guess": list(guess), "tol": tol, "max_iter": max_iter,
            **gait.get("extra", {})}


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
            *([] if gait["uncertainty"] is None else
              [f"  uncertainty  {gait['uncertainty']:.2g} (theta, dtheta)"]),
            f"  eigenvalues  {text}  (modulus {max(abs(c) for c in ev):.5f}; "
            f"{gait['eigenvalues_method']})",
            f"  iterations {gait['iterations']}" + (
                "" if gait["change"] is None else f", last |P(z) - z| {gait['change']:.2g}")
            + ("" if gait["converged"] else ": NOT CONVERGED (not a gait)")]


def run_gait(problem, args, *, find: Callable, default_guess: Callable,
             extra_names: tuple[str, ...] = ()) -> int:
    """``jaxbasin gait SYSTEM``: checks the options, finds the gait (``find``; its
    ``RuntimeError`` -- the iteration left the basin or did not converge -- becomes a
    ``ValueError`` naming the guess and slope) and prints the report or, with ``--json``,
    the record. Returns 0, or 1 when the iteration did not converge and
    ``--allow-unconverged`` is not given (the report and the record say so)."""
    import sys

    slope, dt, tol, max_iter, guess = check_gait_args(args, default_guess)
    extra = {name: getattr(args, name) for name in extra_names}
    try:
        gait = find(slope, dt, tol, max_iter, guess, **extra)
    except RuntimeError as err:
        raise ValueError(f"no period-one gait found from --guess {guess[0]:g},{guess[1]:g} "
                         f"at --slope {slope:g}: {err}") from None
    if args.json:
        print(json.dumps(gait_record(problem.name, slope, dt, tol, max_iter, guess, gait),
                         indent=2))
    else:
        print("\n".join(report_lines(problem.name, slope, dt, gait)))
    if gait["converged"] or getattr(args, "allow_unconverged", False):
        return 0
    print(f"error: the gait iteration did not converge in --max-iter {max_iter} "
          f"iterations to --tol {tol:g} (last |P(z) - z| {gait['change']}); "
          "--allow-unconverged to exit 0", file=sys.stderr)
    return 1
