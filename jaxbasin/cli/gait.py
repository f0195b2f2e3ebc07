"""``jaxbasin gait SYSTEM [--slope G] [--dt DT] [--guess TH,DTH] [--tol TOL] [--max-iter N]
[--json]``: the passive period-one gait of a system on a slope and its step map's
eigenvalues (issue 15), one sub-command per problem with a gait plan (``Problem.gait``;
the defaults of ``--dt``, ``--tol`` and ``--max-iter`` are the plan's). The report and the
``--json`` object are ``jaxbasin.problems.gait``'s. Wire it into the main parser with
``add_gait_parser(subparsers)``.
"""

from __future__ import annotations

import argparse

from jaxbasin.cli.plans import add_plan_command


def add_gait_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``gait`` with one sub-command per problem that has a gait plan on an
    ``add_subparsers()`` object."""
    return add_plan_command(subparsers, "gait", "the passive period-one gait on a slope and "
                                                "its step map's eigenvalues")
