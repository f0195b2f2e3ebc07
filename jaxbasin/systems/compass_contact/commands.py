"""The three-contact compass walker's command plans (thesis §2.3.1, §6.3 Fig. 6.14; issue
15):

- ``jaxbasin simulate compass-contact``: a time-stepped walking run (float32, as the
  experiments run it) in the leg length and τ = sqrt(l/g) (default dt 1e-3 τ); without
  ``--state`` it starts on the double-stance slice at ``(θ, θ') = (0.2, -0.2)``, next to its
  passive gait; the legs are relabelled at every heel strike, so ``q[:, 2]`` is always the
  stance leg. Files: ``problems.simulate.run_contact_trajectory``.
- ``jaxbasin gait compass-contact``: the passive gait on Moreau time-stepping
  (``gait.find_contact_gait``: averaged fixed-point iteration, float64); ``--dt`` is the
  time step (default 1e-3 τ). Its map jumps by O(dt) where a strike moves to the next step,
  so the iteration settles to about that, and the eigenvalues are **finite-difference
  estimates** (``contact_gait_eigenvalues``: central differences with steps 5e-4 and 2e-2
  along the map's steep and flat directions), uncertain by a few 0.01 at the default dt.
  The default guess is the ODE walker's (``compass_walker.commands.default_gait_guess``).
"""

from __future__ import annotations

from functools import partial

from jaxbasin.problems.gait import gait_plan
from jaxbasin.problems.problem import CommandPlan
from jaxbasin.problems.simulate import contact_trajectory_options, run_contact_trajectory
from jaxbasin.systems.compass_walker.commands import default_gait_guess

#: The simulation's defaults (τ): the time step and the end time.
SIMULATE_DT, SIMULATE_T_FINAL = 1e-3, 12.0
#: The gait search's defaults: the time step (τ), the tolerance and the iterations.
GAIT_DT, GAIT_TOL, GAIT_MAX_ITER = 1e-3, 1e-6, 25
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


def find_gait(slope: float, dt: float, tol: float, max_iter: int, guess) -> dict:
    """The passive gait of the time-stepped walker on ``slope`` (``problems.gait``'s
    ``find``), with finite-difference eigenvalues."""
    from .dynamics import CompassContact
    from .gait import (
        FD_FLAT_STEP,
        FD_STEEP_STEP,
        contact_gait_eigenvalues,
        find_contact_gait,
    )
    from .stepper import contact_walker_settings

    walker, settings = CompassContact(slope=slope), contact_walker_settings(dt=dt)
    g = find_contact_gait(walker, settings, guess=guess, tol=tol, max_iter=max_iter)
    ev = contact_gait_eigenvalues(g["theta"], g["dtheta"], walker, settings)
    return {"theta": g["theta"], "dtheta": g["dtheta"], "period": g["period"],
            "eigenvalues": ev, "iterations": g["iterations"], "change": g["change"],
            "eigenvalues_method": (
                f"finite-difference estimate: central differences of the step map, steps "
                f"{FD_STEEP_STEP:g} and {FD_FLAT_STEP:g} along its steep and flat "
                "directions; the map's O(dt) jumps leave it uncertain by a few 0.01")}


GAIT_PLAN = gait_plan(
    find_gait, default_gait_guess, dt=GAIT_DT, dt_meaning="the time step", tol=GAIT_TOL,
    max_iter=GAIT_MAX_ITER, guess_default="(θ0, -θ0), θ0 = 0.2 (γ/0.009)^(1/3)",
    help="Moreau time-stepping: averaged fixed-point iteration, finite-difference "
         "eigenvalues",
    summary="fixed-point iteration on the time-stepped step map")
