"""Commands built from the problems' plans: ``jaxbasin COMMAND SYSTEM [options]`` offers
every registered problem that has ``COMMAND``'s plan (``Problem.plan``), with that plan's
options (``Option``: argparse's flags and keyword arguments, as data) after the command's
own. No command names a system: a new system's package declares its plans and every
command that has one finds it.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence

from jaxbasin.problems import registry
from jaxbasin.problems.problem import Option


def add_options(parser: argparse.ArgumentParser, options: Sequence[Option]) -> None:
    """``parser.add_argument(*o.flags, **o.kwargs)`` for each option."""
    for o in options:
        parser.add_argument(*o.flags, **o.kwargs)


def add_plan_command(subparsers, command: str, help: str, *, description: str | None = None,
                     common: Sequence[Option] = (), run: Callable | None = None,
                     epilog: str | None = None) -> argparse.ArgumentParser:
    """Add ``command`` with one sub-command per problem that has its plan.

    Each system's parser gets ``common`` (the command's own options) and then the plan's
    ``options`` (a ``CommandPlan``'s; plans that are data, e.g. the balance plan, have
    none), and runs ``run(problem, args)`` (default: ``plan.run(problem, args)``). ``args``
    carries ``system`` (the problem's name) and ``command``. Returns the command's parser."""
    p = subparsers.add_parser(command, help=help, description=description or help,
                              epilog=epilog)
    systems = p.add_subparsers(dest="system", required=True, metavar="SYSTEM",
                               help="one of: " + ", ".join(
                                   q.name for q in registry.with_plan(command)))
    for problem in registry.with_plan(command):
        plan = problem.plan(command)
        c = systems.add_parser(problem.name, help=getattr(plan, "help", "") or
                               problem.description, description=getattr(plan, "help", "")
                               or problem.description)
        add_options(c, common)
        add_options(c, getattr(plan, "options", ()))
        c.set_defaults(func=_runner(problem.name, command, run))
    return p


def _runner(name: str, command: str, run: Callable | None):
    def call(args):
        problem = registry.get_with_plan(name, command)
        if run is not None:
            return run(problem, args)
        return problem.plan(command).run(problem, args)

    return call


def check_plan_argv(argv: Sequence[str], commands: Sequence[str]) -> None:
    """Before argparse sees ``argv``: ``COMMAND SYSTEM`` for a registered system without
    that plan raises a ``ValueError`` naming the plan and the systems that have it (argparse
    would only say 'invalid choice')."""
    if len(argv) < 2 or argv[0] not in commands or argv[1].startswith("-"):
        return
    if argv[1] in registry.names():
        registry.get_with_plan(argv[1], argv[0])
