"""The two carts' entry of ``jaxbasin reproduce`` (thesis §2.4.1, Fig. 2.8–2.10): Moreau
time-stepping against the exact event-driven solution, and its convergence order in dt.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxbasin.problems.reproduce import (
    Check,
    Outcome,
    Reproduction,
    save_png,
    within,
)


def _two_carts(quick: bool, out: Path) -> Outcome:
    """Fig. 2.8–2.10 at dt = 1 ms (``--quick``: 15 s instead of 60 s) against the exact
    solution, and the convergence study in float64."""
    from . import plots
    from .exact import errors_against_exact, exact_solution
    from .simulate import convergence_study, thesis_figures_data

    dt, t_final = 1e-3, 15.0 if quick else 60.0
    dts, t_conv = ((4e-3, 2e-3, 1e-3) if quick else (4e-3, 2e-3, 1e-3, 5e-4)), 15.0
    exact = exact_solution(t_final=t_final)
    data = thesis_figures_data(dt, t_final, exact=exact)
    errors = errors_against_exact(data, exact)
    study = convergence_study(dts, t_conv, dtype="float64")
    figures = [save_png(f(data), out, name) for f, name in (
        (plots.plot_time_histories, "positions_velocities.png"),
        (plots.plot_phase_planes, "phase_planes.png"), (plots.plot_impulses, "impulses.png"))]
    figures.append(save_png(plots.plot_convergence(study), out, "convergence.png"))
    v_max = float(np.abs(data["v"][:, 0]).max())
    exact_total = float(np.sum(exact.impact_impulses))
    total = float(data["impulse"].sum())
    checks = [
        within(f"max position error vs the exact solution over {t_final:g} s (m)",
               errors["q_max"], 0.0, 1e-3, "1 mm"),
        within("total wall impulse vs exact (N s)", total, exact_total, 0.01 * exact_total,
               "1 %"),
        within("largest penetration of the wall (m)", errors["penetration"], 0.0,
               0.5 * dt * v_max, "dt·max|v1|/2"),
        Check(f"convergence order over {t_conv:g} s (log-log slope of max |Δq|)",
              study["slope_q_max"], 1.0, "in (0.8, 1.5): first order", None,
              bool(0.8 < study["slope_q_max"] < 1.5)),
    ]
    numbers = {"errors_vs_exact": errors, "impulse_total": total,
               "impulse_total_exact": exact_total, "impacts_exact": len(exact.impact_times),
               "convergence": {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                               for k, v in study.items()}}
    return Outcome(
        f"max |Δq| {1e3 * errors['q_max']:.2f} mm at dt = 1 ms over {t_final:g} s; wall "
        f"impulse {total:.4f} N s (exact {exact_total:.4f}); order "
        f"{study['slope_q_max']:.2f}", numbers, checks, None, figures,
        {"dt": dt, "t_final": t_final, "dtype": "float32", "convergence_dts": list(dts),
         "convergence_t_final": t_conv, "convergence_dtype": "float64"})


TWO_CARTS = Reproduction(
    "two-carts", "Fig. 2.8–2.10", "two carts and a wall: Moreau time-stepping", "§2.4.1",
    "Time-stepping shows \"the jumps in the velocity x1' when the first cart impacts the "
    "wall\" (Fig. 2.8), the wall as \"the dense region right of the line x1 = 0\" (Fig. 2.9) "
    "and the impact times and impulses (Fig. 2.10).",
    "jaxbasin simulate two-carts --convergence", _two_carts,
    "15 s instead of the thesis's 60 s; convergence at dt = 4, 2, 1 ms (not 0.5)", ("two-carts",))

#: The entries of ``jaxbasin reproduce`` (``Problem.reproductions``).
REPRODUCTIONS = (TWO_CARTS,)
