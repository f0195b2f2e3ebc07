"""The systems of SPEC §2, each a frozen parameter pytree with pure dynamics.

``SYSTEMS`` maps the command-line names to their classes; ``make_system(name, **params)``
builds one with validated parameters.
"""

from __future__ import annotations

import dataclasses

from jaxbasin.systems.base import FAIL, GOAL, HALT, RUNNING, STATUS_NAMES, UNSOLVED, ZENO
from jaxbasin.systems.bouncing_ball import BouncingBall, MultiSurfaceBall
from jaxbasin.systems.compass_walker import CompassWalker
from jaxbasin.systems.cubic import CubicLinear
from jaxbasin.systems.gridworld import Gridworld

SYSTEMS = {
    "gridworld": Gridworld,
    "cubic": CubicLinear,
    "compass-walker": CompassWalker,
    "bouncing-ball": BouncingBall,
    "multi-surface-ball": MultiSurfaceBall,
}

DESCRIPTIONS = {
    "gridworld": "5x5 navigation to the centre cell, actions N/W/S/E (§4.4)",
    "cubic": "x1' = -x1(x1+a)(x1-a) + u, x2' = -x2; goal near (a, 0) (§5.1.1)",
    "compass-walker": "point-mass-hip walker on slope γ with hip torque (§2.3.1, §5.2.1)",
    "bouncing-ball": "x'' = -g, bounce x'+ = -ε x'-; goal: rebound faster than c (§6.2.1)",
    "multi-surface-ball": "ball over 3 switchable surfaces, shifts at apexes (§6.2.2)",
}


def make_system(name: str, **params):
    """Build the system called ``name`` (see ``SYSTEMS``) with parameters ``params``."""
    if name not in SYSTEMS:
        raise ValueError(f"unknown system {name!r}; known systems: {', '.join(SYSTEMS)}")
    return SYSTEMS[name](**params)


def system_parameters(system) -> dict:
    """The system's parameters as a plain dict (for summaries and the systems table)."""
    out = {}
    for f in dataclasses.fields(system):
        v = getattr(system, f.name)
        out[f.name] = list(v) if isinstance(v, tuple) else v
    return out


__all__ = [
    "BouncingBall", "CompassWalker", "CubicLinear", "Gridworld", "MultiSurfaceBall",
    "SYSTEMS", "DESCRIPTIONS", "make_system", "system_parameters",
    "RUNNING", "GOAL", "FAIL", "ZENO", "HALT", "UNSOLVED", "STATUS_NAMES",
]
