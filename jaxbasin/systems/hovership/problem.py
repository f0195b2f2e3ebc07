"""vibly's hovership as a problem of the library: ``jaxbasin viability hovership``
(docs/viability.md); its entry of ``jaxbasin reproduce`` is in ``reproduce.py``."""

from __future__ import annotations

from jaxbasin.core.system import system_parameters
from jaxbasin.problems.problem import Problem
from jaxbasin.problems.registry import register
from jaxbasin.problems.viability import viability_plan
from jaxbasin.transitions.viability import Conventions

from .dynamics import Hovership, vibly_grids
from .reproduce import REPRODUCTIONS


def hovership_transition(s, a):
    """One control interval of the default hovership from height ``s`` (1,) with thrust
    ``a`` (1,): (height (1,), failed ())."""
    return Hovership().step(s, a)


PROBLEM = register(Problem(
    name="hovership",
    order=92,
    description="vibly's hovership: 1-D height, thrust; viability kernel x >= x* (vibly)",
    system=Hovership,
    engine="simulate",
    viability=viability_plan(
        hovership_transition, vibly_grids,
        # vibly's demo: check_grid=True and compute_QV(Q_map, grids, ~Q_F, Q_on_grid)
        conventions=Conventions(exact_hit=True, start="not_failed"),
        labels=("height x", "thrust a"),
        reference="vibly demos/computeQ_hovership.py (github:sheim/vibly 73d5c15)",
        settings={"parameters": system_parameters(Hovership())},
        help="vibly's hovership: kernel over 201 heights x 161 thrusts (its demo grids)",
        summary="vibly's kernel of the hovership (its demo grids)"),
    reproductions=REPRODUCTIONS,
))
