"""Command line: a thin layer over the public API (everything here is callable from Python).

    jaxbasin systems                 the systems, the commands each offers, their parameters
    jaxbasin learn SYSTEM            learn a basin by batched Q-learning and compare it with
                                     the reference; Ctrl-C and --resume continue a run
    jaxbasin sweep SYSTEM            the same on several grids: agreement against cell size
    jaxbasin bench [SYSTEM ...]      throughput against the NumPy and scipy twins, same run
    jaxbasin simulate SYSTEM         a time-stepped run (trajectory.npz, summary.json, figures)
    jaxbasin gait SYSTEM             a walker's passive period-one gait and its eigenvalues
    jaxbasin transitions SYSTEM      sample the transition table of every cell and action
    jaxbasin basin --from DIR        optimistic and pessimistic basins of a stored table
    jaxbasin connect SYSTEM          check a sequence of subtasks with M-tables (§6.2)
    jaxbasin balance SYSTEM          balance as contact modes: subtasks, queries, evidence
    jaxbasin viability SYSTEM        viability kernel of a one-step map on a grid (vibly's)
    jaxbasin reproduce [SYSTEM ...]  every thesis experiment, one report

Each command offers the systems whose ``Problem`` has its plan (``jaxbasin systems`` prints
the table; docs/architecture.md); ``--problems FILE|DIR`` adds systems from outside the
package. One module per command: ``jaxbasin.cli.<command>``; ``jaxbasin.cli.plans`` builds
them from the plans.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import traceback

from jaxbasin.cli.balance import add_balance_parser
from jaxbasin.cli.bench import add_bench_parser
from jaxbasin.cli.connect import add_connect_parser
from jaxbasin.cli.gait import add_gait_parser
from jaxbasin.cli.learn import add_learn_parser
from jaxbasin.cli.plans import check_plan_argv
from jaxbasin.cli.reproduce import add_reproduce_parser
from jaxbasin.cli.simulate import add_simulate_parser
from jaxbasin.cli.sweep import add_sweep_parser
from jaxbasin.cli.systems import add_systems_parser
from jaxbasin.cli.transitions import add_transitions_parser
from jaxbasin.cli.viability import add_viability_parser
from jaxbasin.problems import registry


class Parser(argparse.ArgumentParser):
    """argparse with the CLI's error format: one line ``jaxbasin: error: ...`` naming the
    option and the value (argparse's own wording), and where the options are explained;
    exit status 2. Sub-command parsers are made of this class too."""

    def error(self, message):
        self.exit(2, f"jaxbasin: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    from jaxbasin import __version__

    parser = Parser(
        prog="jaxbasin",
        description="Basins of attraction and balance of hybrid systems by batched tabular RL.",
    )
    parser.add_argument("--version", action="version", version=f"jaxbasin {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="after an error line, print its traceback (e.g. of a problem "
                             "file that fails to load)")
    parser.add_argument("--problems", metavar="FILE[,FILE]",
                        help="problem files to load (each registers systems: see 'Adding a "
                             f"system' in the README; also ${registry.ENV_VAR})")
    sub = parser.add_subparsers(dest="command", required=True)
    add_systems_parser(sub)
    add_learn_parser(sub)
    add_sweep_parser(sub)
    add_bench_parser(sub)
    add_connect_parser(sub)
    add_balance_parser(sub)
    add_transitions_parser(sub)
    add_reproduce_parser(sub)
    add_simulate_parser(sub)
    add_gait_parser(sub)
    add_viability_parser(sub)
    return parser


def use_host_devices(n: int) -> None:
    """Ask XLA for ``n`` CPU devices (one per core). Must run before JAX's first computation;
    nothing in jaxbasin computes at import, so ``main`` can call it after parsing."""
    flag = f"--xla_force_host_platform_device_count={n}"
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} {flag}".strip()


#: Commands of the form ``jaxbasin COMMAND SYSTEM``, built from the plans (``cli.plans``).
PLAN_SUBCOMMANDS = ("simulate", "gait", "transitions", "connect", "balance", "viability")


def problem_files_in(argv: list[str]) -> str | None:
    """The value of the global ``--problems`` option in ``argv`` (None if absent)."""
    for i, a in enumerate(argv):
        if a == "--problems" and i + 1 < len(argv):
            return argv[i + 1]
        if a.startswith("--problems="):
            return a.split("=", 1)[1]
    return None


def _after_globals(argv: list[str]) -> list[str]:
    """``argv`` without the global options before the command."""
    i = 0
    while i < len(argv) and argv[i].startswith("-"):
        i += 2 if argv[i] == "--problems" else 1
    return argv[i:]


def debug_in(argv: list[str]) -> bool:
    """Whether the global ``--debug`` option is among the options before the command."""
    i = 0
    while i < len(argv) and argv[i].startswith("-"):
        if argv[i] == "--debug":
            return True
        i += 2 if argv[i] == "--problems" else 1
    return False


def _error(message, debug: bool = False) -> int:
    """Print the one error line (with ``debug``, the traceback of the exception being
    handled first) and return exit status 2."""
    if debug:
        traceback.print_exc()
    print(f"jaxbasin: error: {message}", file=sys.stderr, flush=True)
    return 2


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); returns the exit status: 0,
    2 with one ``jaxbasin: error: ...`` line for bad input, files or sizes, 130 when
    interrupted; ``--help`` and ``--version`` return 0 once printed."""
    interactive = argv is None
    if interactive and not os.environ.get("MPLBACKEND"):
        # The command line only writes figure files: the Agg backend, chosen here and not at
        # import, so that notebooks keep their inline backend.
        os.environ["MPLBACKEND"] = "agg"
        if "matplotlib" in sys.modules:  # imported already (e.g. by a problem file)
            sys.modules["matplotlib"].use("agg")
    debug = False
    try:
        argv = list(sys.argv[1:] if argv is None else argv)
        debug = debug_in(argv)
        files = problem_files_in(argv)
        if files:  # before the parser: the commands are built from the problems' plans
            registry.load_problem_files(files)
        check_plan_argv(_after_globals(argv), PLAN_SUBCOMMANDS)
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as stop:  # argparse: --help, --version, or its error line
            return stop.code if isinstance(stop.code, int) else 2
        devices = getattr(args, "devices", 1) or 1
        if devices > 1 and getattr(args, "num_processes", 1) == 1:
            cores = os.cpu_count() or 1
            if devices > cores and "xla_force_host_platform_device_count" not in \
                    os.environ.get("XLA_FLAGS", ""):
                return _error(f"--devices {devices}: this machine has {cores} CPU core(s), "
                              f"one device each; give --devices 1..{cores}")
            use_host_devices(devices)
        return int(args.func(args) or 0)
    except ValueError as err:  # bad input: one clear line, no traceback (but with --debug)
        return _error(err, debug)
    except OSError as err:  # a file or folder that cannot be read or written
        where = f" {err.filename}" if getattr(err, "filename", None) else ""
        return _error(f"cannot access{where}: {err.strerror or err}", debug)
    except MemoryError:
        return _error("out of memory: give a smaller --grid or --batch", debug)
    except KeyboardInterrupt:
        print("jaxbasin: interrupted", file=sys.stderr, flush=True)
        return 130
    except Exception as err:  # XLA's out-of-memory errors are runtime errors
        if "RESOURCE_EXHAUSTED" in str(err) or "Out of memory" in str(err):
            return _error(f"out of memory ({str(err).splitlines()[0][:200]}): give a "
                          "smaller --grid or --batch", debug)
        raise
    finally:
        if interactive:
            # A Ctrl-C while the interpreter shuts down (JAX's atexit callbacks) would print
            # 'Exception ignored in atexit callback ... KeyboardInterrupt'.
            signal.signal(signal.SIGINT, signal.SIG_IGN)


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["build_parser", "main"]
