"""``jaxbasin simulate SYSTEM [options]``: time-stepped simulations (thesis §2.4.1), one
sub-command per problem with a simulate plan (``Problem.simulate``); the options and what
is written are the plan's (e.g. ``trajectory.npz``, a JSON file of settings and figures in
``--out``; ``jaxbasin.problems.simulate`` holds the shared parts). Wire it into the main
parser with ``add_simulate_parser(subparsers)``.
"""

from __future__ import annotations

import argparse

from jaxbasin.cli.plans import add_plan_command


def add_simulate_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``simulate`` with one sub-command per problem that has a simulate plan on
    an ``add_subparsers()`` object."""
    return add_plan_command(subparsers, "simulate",
                            "time-stepped simulation (Moreau midpoint, thesis §2.4.1)")
