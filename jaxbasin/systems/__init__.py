"""The systems (docs/systems.md), each a frozen parameter pytree with pure dynamics.

Command-line names, descriptions and learning tasks belong to the problems
(``jaxbasin.experiments.problem``); systems know nothing about learning.
"""

from __future__ import annotations

import dataclasses

from jaxbasin.systems.base import FAIL, GOAL, HALT, RUNNING, STATUS_NAMES, UNSOLVED, ZENO
from jaxbasin.systems.bouncing_ball import BouncingBall, MultiSurfaceBall
from jaxbasin.systems.compass_walker import CompassWalker
from jaxbasin.systems.cubic import CubicLinear
from jaxbasin.systems.gridworld import Gridworld


def system_parameters(system) -> dict:
    """The system's parameters as a plain dict (for summaries and the systems table)."""
    out = {}
    for f in dataclasses.fields(system):
        v = getattr(system, f.name)
        out[f.name] = list(v) if isinstance(v, tuple) else v
    return out


__all__ = [
    "BouncingBall", "CompassWalker", "CubicLinear", "Gridworld", "MultiSurfaceBall",
    "system_parameters",
    "RUNNING", "GOAL", "FAIL", "ZENO", "HALT", "UNSOLVED", "STATUS_NAMES",
]
