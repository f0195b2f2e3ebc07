"""The bouncing ball (thesis §6.2.1, Fig. 6.5; docs/systems.md): x'' = -g, bounce
x'+ = -ε x'-. A system of the library (``jaxbasin systems``), simulated by the hybrid
integrator; its learning tasks are the multi-surface ball's
(``jaxbasin.systems.multi_surface_ball``).
"""

from __future__ import annotations

from jaxbasin.problems.problem import Problem
from jaxbasin.problems.registry import register

from .dynamics import BouncingBall
from .reproduce import REPRODUCTIONS

PROBLEM = register(Problem(
    name="bouncing-ball",
    order=40,
    description="x'' = -g, bounce x'+ = -ε x'-; goal: rebound faster than c (§6.2.1)",
    system=BouncingBall,
    engine="simulate",
    reproductions=REPRODUCTIONS,
))
