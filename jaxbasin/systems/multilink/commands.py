"""The four- and seven-link walkers' command plans (thesis §2.3.2-2.3.3; issue 15):
``jaxbasin simulate four-link|seven-link``, a time-stepped run in m and s (default dt 5 ms,
the push-recovery step; float32) that without ``--state`` stands at rest in the walker's
stance (``stance_q``). Files: ``problems.simulate.run_contact_trajectory``.
"""

from __future__ import annotations

from functools import partial

from jaxbasin.problems.problem import CommandPlan
from jaxbasin.problems.simulate import contact_trajectory_options, run_contact_trajectory

#: The simulation's defaults (s): the time step (the push-recovery step) and the end time.
SIMULATE_DT, SIMULATE_T_FINAL = 5e-3, 1.0


def simulate_stance(walker, state, dt: float, t_final: float) -> tuple[dict, object]:
    """A run of ``walker`` from ``state`` ((q, v) or None: at rest in its stance) as plain
    arrays (with ``dt``), and its stick-figure strip."""
    from .plots import plot_stick_strip
    from .simulate import simulate_multilink

    q0, v0 = (None, None) if state is None else state
    run = simulate_multilink(walker, q0, v0, t_final=t_final, dt=dt)
    run["dt"] = dt
    return run, plot_stick_strip(run, walker.contact_names)


def simulate_plan(name: str, help: str) -> CommandPlan:
    """The simulate plan of the walker called ``name`` (its default ``--out`` is
    ``runs/<name>``)."""
    return CommandPlan(
        run=partial(run_contact_trajectory, simulate=simulate_stance), help=help,
        options=contact_trajectory_options(SIMULATE_DT, SIMULATE_T_FINAL, "s",
                                           "standing at rest", f"runs/{name}"),
        summary="time-stepped run from the stance (trajectory.npz, walk.png)")


FOUR_LINK_SIMULATE = simulate_plan(
    "four-link", "four-link walker standing on flat ground (thesis §2.3.2, Fig. 2.3)")
SEVEN_LINK_SIMULATE = simulate_plan(
    "seven-link", "seven-link walker with feet (thesis §2.3.3, Fig. 2.4)")
