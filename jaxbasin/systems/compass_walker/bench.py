"""The compass walker's benchmark options (its ``BenchPlan.options``, ``jaxbasin bench
compass-walker --slope ... --interval ... --substeps ...``): the walker parameters the
benchmarked setup takes (``problem._bench_setup``); None keeps the walker's default."""

from __future__ import annotations

from jaxbasin.problems.checks import finite_float, positive_float, positive_int
from jaxbasin.problems.problem import Option

BENCH_OPTIONS = (
    Option(("--slope",), {"type": finite_float, "help": "slope (rad; default 0.009)"}),
    Option(("--interval",), {"type": positive_float,
                             "help": "decision interval (τ; default 0.3132 = 0.1 s)"}),
    Option(("--substeps",), {"type": positive_int,
                             "help": "RK4 substeps per decision (default 4)"}),
)
