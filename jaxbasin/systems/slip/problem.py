"""vibly's SLIP runner as a problem of the library: ``jaxbasin viability slip``
(docs/viability.md); its entry of ``jaxbasin reproduce`` is in ``reproduce.py``."""

from __future__ import annotations

from jaxbasin.core.system import system_parameters
from jaxbasin.problems.problem import Problem
from jaxbasin.problems.registry import register
from jaxbasin.problems.viability import viability_plan
from jaxbasin.transitions.viability import Conventions

from .dynamics import Slip, vibly_grids
from .reproduce import REPRODUCTIONS


def slip_transition(s, a):
    """One apex-to-apex step of the default SLIP from normalized height ``s`` (1,) with
    angle of attack ``a`` (1,): (next normalized height (1,), failed ())."""
    return Slip().step(s, a)


PROBLEM = register(Problem(
    name="slip",
    order=91,
    description="vibly's SLIP runner: apex height -> apex height, angle of attack (vibly)",
    system=Slip,
    engine="simulate",
    viability=viability_plan(
        slip_transition, vibly_grids,
        # vibly's demo: compute_QV(Q_map, grids), starting from Q_map != 0
        conventions=Conventions(start="nonzero_bin"),
        labels=("normalized apex height s", "angle of attack a (rad)"),
        reference="vibly demos/computeQ_slip.py (github:sheim/vibly 73d5c15)",
        settings={"parameters": system_parameters(Slip()), "energy_J": Slip().energy},
        help="vibly's SLIP: kernel over 180 apex heights x 161 angles of attack (its demo "
             "grids)",
        summary="vibly's kernel of the SLIP runner (its demo grids)"),
    reproductions=REPRODUCTIONS,
))
