"""``jaxbasin viability``: viability kernels of a one-step map on a grid, as vibly computes
them, from one batched evaluation of every (state, action) pair (docs/viability.md).

    jaxbasin viability SYSTEM [--states N] [--actions M] [--out DIR] [--json]
                              [--outside clamp|fail] [--bins bracket|nearest]

offers every problem with a viability plan (``Problem.viability``, a
``jaxbasin.problems.viability.ViabilityPlan``; e.g. vibly's SLIP and hovership) and writes
``DIR/kernel.npz`` (vibly's array names), ``DIR/summary.json`` and ``DIR/viability.png``.
Wire it into the main parser with ``add_viability_parser(subparsers)``.
"""

from __future__ import annotations

from jaxbasin.cli.plans import add_plan_command
from jaxbasin.problems.problem import Option
from jaxbasin.transitions.viability import BIN_RULES, OUTSIDE_RULES

#: The options every viability plan gets before its own.
COMMON_OPTIONS = (
    Option(("--out",), {"default": None, "metavar": "DIR",
                        "help": "folder for kernel.npz, summary.json and viability.png "
                                "(default runs/viability-SYSTEM)"}),
    Option(("--json",), {"action": "store_true", "help": "print the summary as JSON"}),
    Option(("--outside",), {"choices": OUTSIDE_RULES, "default": None,
                            "help": "a successor beyond the grid: clamp (judged by the edge "
                                    "grid point, vibly's rule) or fail (ours); default: "
                                    "the system's"}),
    Option(("--bins",), {"choices": BIN_RULES, "default": None,
                         "help": "a successor is judged by its bracketing grid points "
                                 "(bracket, vibly's rule) or its nearest one (nearest); "
                                 "default: the system's"}),
)


def add_viability_parser(subparsers) -> None:
    """Register ``viability`` (one sub-command per problem with a viability plan) on an
    ``add_subparsers()`` object."""
    add_plan_command(subparsers, "viability", "viability kernel, viable set and measure of "
                     "a one-step map on a grid (vibly's algorithm, batched)",
                     common=COMMON_OPTIONS)
