"""The balance toy as a problem: a point mass on a floor beside a wall whose touch is a fall
(thesis §6.3 in miniature; docs/balance.md). It has no learning task of its own; its plan
is ``jaxbasin balance balance-toy`` (``balance_plan.TOY_PLAN``), and the balance tests use
its ``dynamics.toy_task``.
"""

from __future__ import annotations

from jaxbasin.problems.problem import Problem
from jaxbasin.problems.registry import register

from .balance_plan import TOY_PLAN
from .dynamics import BalanceToy

PROBLEM = register(Problem(
    name="balance-toy",
    order=100,
    balance=TOY_PLAN,
    description="point mass on a floor by a wall whose touch is a fall, Moreau "
                "time-stepping (§6.3 in miniature; jaxbasin balance balance-toy): 4 subtasks",
    system=BalanceToy,
    engine="simulate",
))
