"""``jaxbasin connect SYSTEM [options]``: can a (cyclic) sequence of subtasks be executed?
Checked with learned M-tables (thesis §6.1-6.2, Algorithms 6.1/6.2; docs/mtables.md), one
sub-command per problem with a connect plan (``Problem.connect``; e.g. ``jaxbasin connect
multi-surface-ball --sequence 2,3,1,2 --cyclic``), whose options and output are the
plan's. Wire it into the main parser with ``add_connect_parser(subparsers)``.
"""

from __future__ import annotations

import argparse

from jaxbasin.cli.plans import add_plan_command


def add_connect_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``connect`` with one sub-command per problem that has a connect plan on an
    ``add_subparsers()`` object."""
    return add_plan_command(subparsers, "connect", "check a (cyclic) sequence of subtasks "
                                                   "with learned M-tables (Algorithms "
                                                   "6.1/6.2)")
