"""``jaxbasin gait``: the passive period-one gait of a compass walker (issue 15).

    jaxbasin gait compass-walker|compass-contact [--slope G] [--dt DT] [--guess TH,DTH]
                                                 [--tol TOL] [--max-iter N] [--json]

Prints ``theta``, ``dtheta`` (the stance leg's angle and rate just after a heel strike, rad
and rad/τ), ``period`` (τ) and the step map's ``eigenvalues`` at the gait. With ``--json``
one object: ``system``, ``slope``, ``dt``, ``theta``, ``dtheta``, ``period``,
``eigenvalues`` (a list of ``{"real": .., "imag": ..}``), ``eigenvalues_method``,
``iterations``, ``change`` (the last ``|P(z) - z|``) and the settings (``guess``, ``tol``,
``max_iter``).

- ``compass-walker``: the ODE walker (``jaxbasin.systems.compass_walker.gait.find_period_one_gait``):
  Newton's method on the RK4 step map with located strikes, in float64; ``--dt`` is the RK4
  step ``h`` (default 0.01 τ); the eigenvalues are those of the exact Jacobian of that map
  (``jax.jacfwd``).
- ``compass-contact``: the three-contact walker on Moreau time-stepping
  (``jaxbasin.systems.compass_contact.gait.find_contact_gait``: averaged fixed-point
  iteration, float64); ``--dt`` is the time step (default 1e-3 τ). Its map jumps by O(dt)
  where a strike moves to the next step, so the iteration settles to about that, and the
  eigenvalues are **finite-difference estimates** (``contact_gait_eigenvalues``: central
  differences with steps 5e-4 and 2e-2 along the map's steep and flat directions),
  uncertain by a few 0.01 at the default dt.

The default guess is ``(θ0, -θ0)`` with ``θ0 = 0.2 (γ / 0.009)^(1/3)`` (the gait's
cube-root scaling with the slope, Garcia et al. 1998). Wire it into the main parser with
``add_gait_parser(subparsers)``.
"""

from __future__ import annotations

import json
import math

SYSTEMS = ("compass-walker", "compass-contact")
SLOPE_RANGE = (0.0, 0.3)  # (low open, high closed], rad: the walkers' own range, 0 excluded
DT_RANGE = (0.0, 0.1)
DEFAULT_DT = {"compass-walker": 1e-2, "compass-contact": 1e-3}
DEFAULT_TOL = {"compass-walker": 1e-11, "compass-contact": 1e-6}
DEFAULT_MAX_ITER = {"compass-walker": 20, "compass-contact": 25}


def add_gait_parser(subparsers):
    """Register the ``gait`` sub-command on an ``add_subparsers()`` object."""
    p = subparsers.add_parser("gait", help="the passive period-one gait of a compass walker "
                                           "and its step map's eigenvalues")
    p.add_argument("system", choices=SYSTEMS,
                   help="compass-walker (ODE) or compass-contact (Moreau time-stepping)")
    p.add_argument("--slope", type=float, default=0.009,
                   help="slope γ in rad, in (0, 0.3] (default 0.009, Garcia's)")
    p.add_argument("--dt", type=float, default=None,
                   help="in (0, 0.1] τ: the RK4 step of compass-walker (default 0.01) or the "
                        "time step of compass-contact (default 0.001)")
    p.add_argument("--guess", metavar="TH,DTH",
                   help="start of the iteration (default (θ0, -θ0), θ0 = 0.2 (γ/0.009)^(1/3))")
    p.add_argument("--tol", type=float, default=None,
                   help="stop when the update is below this (default 1e-11 compass-walker, "
                        "1e-6 compass-contact)")
    p.add_argument("--max-iter", type=int, default=None,
                   help="iterations at most (default 20 compass-walker, 25 compass-contact)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_gait)
    return p


def check_gait_args(args) -> tuple[float, float, float, int, tuple[float, float]]:
    """``(slope, dt, tol, max_iter, guess)`` with the defaults filled in; ValueError naming
    the option and its range."""
    dt = DEFAULT_DT[args.system] if args.dt is None else args.dt
    tol = DEFAULT_TOL[args.system] if args.tol is None else args.tol
    max_iter = DEFAULT_MAX_ITER[args.system] if args.max_iter is None else args.max_iter
    for name, value, (low, high) in (("--slope", args.slope, SLOPE_RANGE),
                                     ("--dt", dt, DT_RANGE)):
        if not math.isfinite(value) or not low < value <= high:
            raise ValueError(f"{name} must be in ({low:g}, {high:g}], got {value!r}")
    if not math.isfinite(tol) or not 0.0 < tol < 1.0:
        raise ValueError(f"--tol must be in (0, 1), got {tol!r}")
    if not 1 <= max_iter <= 1000:
        raise ValueError(f"--max-iter must be in [1, 1000], got {max_iter!r}")
    if args.guess is None:
        theta0 = 0.2 * (args.slope / 0.009) ** (1.0 / 3.0)
        guess = (theta0, -theta0)
    else:
        try:
            guess = tuple(float(x) for x in args.guess.split(","))
        except ValueError:
            guess = ()
        if len(guess) != 2 or not all(math.isfinite(x) for x in guess):
            raise ValueError(f"--guess must be two finite numbers THETA,DTHETA, got "
                             f"{args.guess!r}")
    return args.slope, dt, tol, max_iter, guess


def compass_walker_gait(slope, dt, tol, max_iter, guess) -> dict:
    import jax

    from jaxbasin.systems.compass_walker.dynamics import CompassWalker
    from jaxbasin.systems.compass_walker.gait import find_period_one_gait

    with jax.enable_x64(True):
        g = find_period_one_gait(CompassWalker(slope=slope, torques=(0.0,)), guess=guess,
                                 h=dt, tol=tol, max_iter=max_iter)
    return {"theta": g.theta, "dtheta": g.dtheta, "period": g.period,
            "eigenvalues": g.eigenvalues, "iterations": g.newton_iterations, "change": None,
            "eigenvalues_method": "exact Jacobian of the RK4 step map (jax.jacfwd)"}


def compass_contact_gait(slope, dt, tol, max_iter, guess) -> dict:
    from jaxbasin.systems.compass_contact.dynamics import CompassContact
    from jaxbasin.systems.compass_contact.gait import (
        FD_FLAT_STEP,
        FD_STEEP_STEP,
        contact_gait_eigenvalues,
        find_contact_gait,
    )
    from jaxbasin.systems.compass_contact.stepper import contact_walker_settings

    walker, settings = CompassContact(slope=slope), contact_walker_settings(dt=dt)
    g = find_contact_gait(walker, settings, guess=guess, tol=tol, max_iter=max_iter)
    ev = contact_gait_eigenvalues(g["theta"], g["dtheta"], walker, settings)
    return {"theta": g["theta"], "dtheta": g["dtheta"], "period": g["period"],
            "eigenvalues": ev, "iterations": g["iterations"], "change": g["change"],
            "eigenvalues_method": (
                f"finite-difference estimate: central differences of the step map, steps "
                f"{FD_STEEP_STEP:g} and {FD_FLAT_STEP:g} along its steep and flat "
                "directions; the map's O(dt) jumps leave it uncertain by a few 0.01")}


def cmd_gait(args) -> int:
    import numpy as np

    slope, dt, tol, max_iter, guess = check_gait_args(args)
    find = compass_walker_gait if args.system == "compass-walker" else compass_contact_gait
    try:
        g = find(slope, dt, tol, max_iter, guess)
    except RuntimeError as err:  # left the basin, or Newton did not converge
        raise ValueError(f"no period-one gait found from --guess {guess[0]:g},{guess[1]:g} "
                         f"at --slope {slope:g}: {err}") from None
    ev = sorted(np.asarray(g["eigenvalues"]).tolist(), key=lambda c: (c.real, c.imag))
    out = {"system": args.system, "slope": slope, "dt": dt, "theta": g["theta"],
           "dtheta": g["dtheta"], "period": g["period"],
           "eigenvalues": [{"real": float(c.real), "imag": float(c.imag)} for c in ev],
           "eigenvalues_method": g["eigenvalues_method"], "iterations": g["iterations"],
           "change": g["change"], "guess": list(guess), "tol": tol, "max_iter": max_iter}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"{args.system}, slope {slope:g} rad, dt {dt:g} τ: period-one gait just after a "
          "heel strike")
    print(f"  theta   {g['theta']:.10f} rad")
    print(f"  dtheta  {g['dtheta']:.10f} rad/τ")
    print(f"  period  {g['period']:.10f} τ")
    text = ", ".join(f"{c.real:.5f} {'+' if c.imag >= 0 else '-'} {abs(c.imag):.5f}i"
                     for c in ev)
    print(f"  eigenvalues  {text}  (modulus {max(abs(c) for c in ev):.5f}; "
          f"{g['eigenvalues_method']})")
    print(f"  iterations {g['iterations']}" + ("" if g["change"] is None
                                             else f", last |P(z) - z| {g['change']:.2g}"))
    return 0
