"""The three-contact compass walker's command plans (thesis §2.3.1, §6.3 Fig. 6.14; issue
15):

- ``jaxbasin simulate compass-contact``: a time-stepped walking run (float32, as the
  experiments run it) in the leg length and τ = sqrt(l/g) (default dt 1e-3 τ); without
  ``--state`` it starts on the double-stance slice at ``(θ, θ') = (0.2, -0.2)``, next to its
  passive gait; the legs are relabelled at every heel strike, so ``q[:, 2]`` is always the
  stance leg. Files: ``problems.simulate.run_contact_trajectory``.
- ``jaxbasin gait compass-contact``: the passive gait on Moreau time-stepping with the
  heel strike located inside its step (``gait.located_step_map``: a map continuous in the
  state), found by Newton's method (``gait.find_contact_gait``, float64; converged when the
  Newton correction is below ``--tol``, default 1e-9, which is also the ``uncertainty``
  reported); ``--dt`` is the time step (default 1e-3 τ). The eigenvalues are
  **finite-difference estimates** (``contact_gait_eigenvalues``: central differences with
  steps 5e-4 and 2e-2 along the map's steep and flat directions). The record's
  ``dt_limit`` is the gait as dt -> 0 (``gait.contact_gait_limit``: gaits at dt, dt/2,
  dt/4 and their Richardson extrapolation, with its uncertainty and observed order). An
  unconverged search says ``"converged": false`` and exits 1 (``--allow-unconverged``: 0).
  The default guess is the ODE walker's (``compass_walker.commands.default_gait_guess``).
"""

from __future__ import annotations

from functools import partial

from jaxbasin.problems.gait import gait_plan
from jaxbasin.problems.problem import CommandPlan, Option
from jaxbasin.problems.simulate import contact_trajectory_options, run_contact_trajectory
from jaxbasin.systems.compass_walker.commands import default_gait_guess

#: The simulation's defaults (τ): the time step and the end time.
SIMULATE_DT, SIMULATE_T_FINAL = 1e-3, 12.0
#: The gait search's defaults: the time step (τ), the tolerance and the iterations.
GAIT_DT, GAIT_TOL, GAIT_MAX_ITER = 1e-3, 1e-9, 12
#: Time steps of the dt -> 0 estimate (``--richardson-levels``): default and most.
GAIT_LEVELS, MAX_LEVELS = 3, 5
#: Frames of the stick figure drawn over a run (about).
FRAMES = 40


def simulate_walk(walker, state, dt: float, t_final: float) -> tuple[dict, object]:
    """A walking run of ``walker`` from ``state`` ((q, v) or None: the slice default) as
    plain arrays, and its stick figure."""
    from .plots import plot_walk
    from .simulate import simulate_contact_walker
    from .stepper import contact_walker_settings

    run = simulate_contact_walker(t_final=t_final, walker=walker,
                                  settings=contact_walker_settings(dt=dt), state=state)
    return run, plot_walk(run, every=max(1, (len(run["t"]) - 1) // FRAMES))


SIMULATE_PLAN = CommandPlan(
    run=partial(run_contact_trajectory, simulate=simulate_walk),
    help="three-contact compass walker on a slope (thesis §2.3.1, Fig. 6.14)",
    options=contact_trajectory_options(
        SIMULATE_DT, SIMULATE_T_FINAL, "τ",
        "(θ, θ') = (0.2, -0.2) on the double-stance slice", "runs/compass-contact"),
    summary="time-stepped walking run (trajectory.npz, walk.png)")


def find_gait(slope: float, dt: float, tol: float, max_iter: int, guess,
              richardson_levels: int = GAIT_LEVELS) -> dict:
    """The passive gait of the time-stepped walker on ``slope`` (``problems.gait``'s
    ``find``): Newton on the located map, finite-difference eigenvalues, and (for
    ``richardson_levels`` >= 2 and a converged gait) the limit as dt -> 0 in ``extra``."""
    from .dynamics import CompassContact
    from .gait import (
        FD_FLAT_STEP,
        FD_STEEP_STEP,
        contact_gait_eigenvalues,
        contact_gait_limit,
        find_contact_gait,
    )
    from .stepper import contact_walker_settings

    levels = int(richardson_levels)
    if levels != 0 and not 2 <= levels <= MAX_LEVELS:
        raise ValueError(f"--richardson-levels must be 0 or in [2, {MAX_LEVELS}], got "
                         f"{richardson_levels!r}")
    walker, settings = CompassContact(slope=slope), contact_walker_settings(dt=dt)
    g = find_contact_gait(walker, settings, guess=guess, tol=tol, max_iter=max_iter)
    ev = contact_gait_eigenvalues(g["theta"], g["dtheta"], walker, settings)
    converged, extra = g["converged"], {}
    if levels and converged:
        lim = contact_gait_limit(walker, settings, guess=(g["theta"], g["dtheta"]),
                                 levels=levels, tol=tol, max_iter=max_iter, first=g)
        converged = lim["converged"]
        extra["dt_limit"] = {
            "method": "Richardson extrapolation of the gaits at dt/2^i for a first-order "
                      "error: 2 z(h/2) - z(h) at the two smallest steps; uncertainty: its "
                      "change from the step before",
            "theta": lim["theta"], "dtheta": lim["dtheta"], "period": lim["period_limit"],
            "uncertainty": lim["uncertainty"], "period_uncertainty": lim["period_uncertainty"],
            "order": lim["order"],
            "converged": lim["converged"],
            "levels": [{"dt": float(h), "theta": float(z[0]), "dtheta": float(z[1]),
                        "period": float(p), "uncertainty": float(u)}
                       for h, z, p, u in zip(lim["dt"], lim["gaits"], lim["period"],
                                             lim["fixed_point_uncertainty"], strict=True)]}
    return {"theta": g["theta"], "dtheta": g["dtheta"], "period": g["period"],
            "eigenvalues": ev, "iterations": g["iterations"], "change": g["change"],
            "converged": converged, "uncertainty": g["uncertainty"], "extra": extra,
            "eigenvalues_method": (
                f"finite-difference estimate on the located step map: central differences, "
                f"steps {FD_STEEP_STEP:g} and {FD_FLAT_STEP:g} along its steep and flat "
                "directions")}


GAIT_PLAN = gait_plan(
    find_gait, default_gait_guess, dt=GAIT_DT, dt_meaning="the time step", tol=GAIT_TOL,
    max_iter=GAIT_MAX_ITER, guess_default="(θ0, -θ0), θ0 = 0.2 (γ/0.009)^(1/3)",
    help="Moreau time-stepping, strikes located inside the step: Newton on the step map, "
         "finite-difference eigenvalues, Richardson extrapolation to dt -> 0",
    summary="Newton on the located time-stepped step map, with its dt -> 0 limit",
    extra_options=(Option(("--richardson-levels",), {
        "type": int, "default": GAIT_LEVELS,
        "help": "gaits at dt, dt/2, ..., dt/2^(N-1) for the dt -> 0 estimate (Richardson); "
                f"N in [2, {MAX_LEVELS}], 0: none (default {GAIT_LEVELS})"}),),
    extra_names=("richardson_levels",))
