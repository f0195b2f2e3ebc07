"""The multi-surface bouncing ball as a problem (thesis §6.2, Fig. 6.5-6.13;
docs/multi_surface_ball.md): M-table subtasks (``task``), connected by ``connect``, checked
against the energy oracle of ``exact``, benchmarked against the NumPy bitset twin
(``bench``, ``numpy_twin``).
"""

from __future__ import annotations

from jaxbasin.problems.problem import BenchPlan, Problem
from jaxbasin.problems.registry import register

from .bench import FLIGHT_OPTION
from .commands import CONNECT_PLAN, TRANSITIONS_PLAN
from .dynamics import MultiSurfaceBall
from .reproduce import REPRODUCTIONS

# ---- the flight by the event-located RK4, events taken out of the step loop ---------------
#
# ``integrate_until_stop`` runs, in every step, the full event search of
# ``hybrid.hybrid_step`` (a while loop over segments, the Hermite bracket and Newton root of
# both guards, the location, the reset); under ``vmap`` every ball pays it at every step,
# although a ball meets two events per flight (the bounce and the apex). ``apex_flight``
# computes the same trajectory with the same method, in rounds: plain RK4 steps with a cheap
# test that is a *superset* of the integrator's event detection (``_may_cross``), until every
# ball's next step may hold an event; then that step by the integrator's own segments
# (``_event_segment``: the bracket, root, location and reset of ``hybrid._segment`` on the
# ballistic field), for every ball at once. A step the test lets through has no event for
# the integrator either, so it is the integrator's plain step; a step it flags (falsely, at
# worst) is taken by the integrator's own segments. The flight therefore agrees with
# ``flight`` to float32 rounding (XLA rounds the two programs' arithmetic slightly
# differently: 95 % bit for bit, at most 8 ulp, tests/test_multi_surface.py), at two event
# segments per flight instead of the full event search in every step. A bounce leaves the
# rest of its step to the next segment (plain or event), without counting a new step.


# ---- analytic oracle (tests and drawn boundaries only; never the implementation) ----------


# ---- figure data ---------------------------------------------------------------------------


def _bench(batches, devices, repeats, **kw):
    from .bench import bench_mtable

    return bench_mtable(batches, devices, repeats, **kw)


PROBLEM = register(Problem(
    name="multi-surface-ball",
    order=50,
    connect=CONNECT_PLAN, transitions=TRANSITIONS_PLAN,
    reproductions=REPRODUCTIONS,
    description="ball over 3 switchable surfaces, shifts at apexes (§6.2.2; jaxbasin connect)",
    system=MultiSurfaceBall,
    engine="m",
    bench=BenchPlan(runner=_bench, batches=(4096,), episodes=1 << 21,
                    options=(FLIGHT_OPTION,)),
))
