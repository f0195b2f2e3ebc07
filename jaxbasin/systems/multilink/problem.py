"""The four-link and seven-link walkers as problems (thesis §2.3.2-2.3.3): listed by
``jaxbasin systems`` with Winter's segment table (``anthropometry``), benchmarked
(``bench``); the four-link walker's push-recovery basin is ``push_recovery``, runs are
``simulate``.
"""

from __future__ import annotations

from jaxbasin.problems.problem import BenchPlan, Problem
from jaxbasin.problems.registry import register

from .commands import FOUR_LINK_SIMULATE, SEVEN_LINK_SIMULATE
from .dynamics import FourLinkWalker, SevenLinkWalker
from .reproduce import REPRODUCTIONS


def _bench(batches, devices, repeats, **kw):
    from .bench import bench_multilink

    return bench_multilink(batches, devices, repeats, **kw)


FOUR_LINK = register(Problem(
    name="four-link",
    order=80,
    simulate=FOUR_LINK_SIMULATE,
    reproductions=REPRODUCTIONS,
    description="four-link walker: torso, thighs, shanks, point feet; Moreau time-stepping "
                "with Coulomb friction (§2.3.2, Fig. 2.3; Winter 2009 segments)",
    system=FourLinkWalker,
    engine="simulate",
    bench=BenchPlan(runner=_bench, batches=(1024,), episodes=2),
))

SEVEN_LINK = register(Problem(
    name="seven-link",
    order=90,
    simulate=SEVEN_LINK_SIMULATE,
    description="seven-link walker: four-link plus feet with heel and toe contacts "
                "(§2.3.3, Fig. 2.4; Winter 2009 segments)",
    system=SevenLinkWalker,
    engine="simulate",
    bench=BenchPlan(runner=_bench, batches=(512,), episodes=1),
))
