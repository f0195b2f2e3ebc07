"""The compass walker's command plans (thesis §2.3.1, §5.2.1):

- ``jaxbasin gait compass-walker``: the passive period-one gait of the ODE walker by
  Newton's method on the RK4 step map with located strikes, in float64
  (``gait.find_period_one_gait``); ``--dt`` is the RK4 step ``h`` (default 0.01 τ); the
  eigenvalues are those of the exact Jacobian of that map (``jax.jacfwd``). The default
  guess is ``(θ0, -θ0)`` with ``θ0 = 0.2 (γ / 0.009)^(1/3)`` (``default_gait_guess``: the
  gait's cube-root scaling with the slope, Garcia et al. 1998).
- ``jaxbasin transitions compass-walker``: the thesis grid, one decision of 0.1 s per
  transition, a heel strike within the learning horizon (10 decisions); the boundary cells
  of θ' and φ' stand for everything out to ±``OUTER_SPEED`` (the grid clips states there,
  ``GridCells.outer``); read on the double-stance slice against the actuated bound.
"""

from __future__ import annotations

import math

from jaxbasin.problems.gait import gait_plan
from jaxbasin.problems.problem import Option
from jaxbasin.problems.transitions import TableSetup, table_from_setup, table_plan

#: |θ'|, |φ'| (rad/τ) the boundary speed cells stand for (the thesis grid ends at 1.5).
OUTER_SPEED = 4.0
#: The gait search's defaults: the RK4 step (τ), Newton's tolerance and iterations.
GAIT_DT, GAIT_TOL, GAIT_MAX_ITER = 1e-2, 1e-11, 20


def outer_box(speed: float | None) -> tuple | None:
    """Per axis (θ, φ, θ', φ') the (low, high) the boundary cells stand for, out to
    ±``speed`` rad/τ in the rates (None: ``OUTER_SPEED``; 0: none, the grid's edges)."""
    v = OUTER_SPEED if speed is None else float(speed)
    if v < 0:
        raise ValueError(f"outer speed must be >= 0, got {v}")
    if v == 0:
        return None
    return ((-math.pi / 2, math.pi / 2), (-math.pi, math.pi), (-v, v), (-v, v))


def walker_table_setup(problem, grid=None, outer_speed: float | None = None) -> TableSetup:
    """The learning task on ``grid`` (counts; None: the thesis grid), queried within the
    learning horizon, with boundary speed cells out to ``outer_speed`` (``outer_box``)."""
    outer = outer_box(outer_speed)
    setup = problem.make_setup(grid=grid)
    return table_from_setup(problem.name, setup, horizon=setup.cfg.horizon, outer=outer)


TRANSITIONS_PLAN = table_plan(
    walker_table_setup,
    options=(Option(("--outer-speed",), {
        "type": float, "default": None,
        "help": "the boundary speed cells stand for |speed| up to this, rad/τ (default "
                f"{OUTER_SPEED:g}; 0: the grid's edges)"}),),
    setup_options=("outer_speed",),
    help="the thesis grid, a heel strike within 10 decisions, against the actuated bound "
         "(§5.2.1)",
    summary="grid table with boundary speed cells, against the actuated bound")


def default_gait_guess(slope: float) -> tuple[float, float]:
    """``(θ0, -θ0)``, ``θ0 = 0.2 (γ / 0.009)^(1/3)`` rad: the passive gait's cube-root
    scaling with the slope γ (rad; Garcia et al. 1998)."""
    theta0 = 0.2 * (slope / 0.009) ** (1.0 / 3.0)
    return (theta0, -theta0)


def find_gait(slope: float, dt: float, tol: float, max_iter: int, guess) -> dict:
    """The passive gait of the ODE walker on ``slope`` (``problems.gait``'s ``find``)."""
    import jax

    from .dynamics import CompassWalker
    from .gait import find_period_one_gait

    with jax.enable_x64(True):
        g = find_period_one_gait(CompassWalker(slope=slope, torques=(0.0,)), guess=guess,
                                 h=dt, tol=tol, max_iter=max_iter)
    return {"theta": g.theta, "dtheta": g.dtheta, "period": g.period,
            "eigenvalues": g.eigenvalues, "iterations": g.newton_iterations, "change": None,
            # find_period_one_gait raises unless its last Newton correction was below tol
            "converged": True, "uncertainty": tol,
            "eigenvalues_method": "exact Jacobian of the RK4 step map (jax.jacfwd)"}


GAIT_PLAN = gait_plan(
    find_gait, default_gait_guess, dt=GAIT_DT, dt_meaning="the RK4 step", tol=GAIT_TOL,
    max_iter=GAIT_MAX_ITER, guess_default="(θ0, -θ0), θ0 = 0.2 (γ/0.009)^(1/3)",
    help="the ODE walker: Newton's method on the RK4 step map, float64, exact Jacobian",
    summary="Newton on the RK4 step map (float64)")
