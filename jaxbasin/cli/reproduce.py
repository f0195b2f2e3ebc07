"""``jaxbasin reproduce``: every experiment of the thesis the library implements, with one
report (``jaxbasin.problems.reproduce``, ``jaxbasin.problems.report``).

    jaxbasin reproduce [SYSTEM ...] [--quick] [--only KEY,KEY] [--out runs/reproduce]
                       [--jobs N | --scheduler tcp://HOST:PORT | --scheduler-file FILE]
                       [--resume] [--list]

The experiments are the entries the systems' problems declare (``Problem.reproductions``),
in the problems' order; ``SYSTEM ...`` keeps those of the systems named, ``--only`` those
of the keys named. Writes ``DIR/<key>/`` per experiment (its arrays, ``summary.json`` or
``sweep.json``, PNGs), ``DIR/report.md``, ``DIR/report.html`` (self-contained: figures
embedded) and ``DIR/reproduce.json`` (every experiment's settings and numbers). One
progress line per experiment on stderr. Two experiments run at once by default
(``--jobs``), each in its own process: compiling, most of a quick run, uses one core;
``--scheduler`` hands them to a Dask cluster instead and ``--resume`` keeps the
experiments that finished under ``--out`` (docs/cluster.md). Exit
status 0 if every experiment ran (whatever its comparisons say), 1 if one failed, 130 if
interrupted (the report then covers the finished ones).
Wire it into the main parser with ``add_reproduce_parser(subparsers)``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

DEFAULT_OUT = "runs/reproduce"


def add_reproduce_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``reproduce`` sub-command on an ``add_subparsers()`` object."""
    from jaxbasin.problems.checks import positive_int

    p = subparsers.add_parser(
        "reproduce", help="run every thesis experiment the library implements and write "
                          "report.md / report.html")
    p.add_argument("systems", nargs="*", metavar="SYSTEM",
                   help="run only the experiments of these systems (default: all; --list "
                        "names each experiment's system)")
    p.add_argument("--quick", action="store_true",
                   help="smaller sizes (each experiment's report says which): under 2 "
                        "minutes on 2 quiet cores (README, 'Time, measured'); default: the "
                        "thesis's sizes")
    p.add_argument("--only", metavar="KEY[,KEY]",
                   help="run only these experiments (--list names them)")
    p.add_argument("--out", default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    p.add_argument("--jobs", type=positive_int, default=None,
                   help="experiments run at once, each in its own process (default: 2 on "
                        "a machine with 2 or more cores, else 1; with --scheduler: the "
                        "cluster's workers)")
    from jaxbasin.cli.plans import add_options
    from jaxbasin.problems.distribute import cluster_options

    add_options(p, cluster_options(None))
    p.add_argument("--list", action="store_true",
                   help="list the experiments (key, system, figures, full-size command) and "
                        "exit")
    p.set_defaults(func=cmd_reproduce)
    return p


class ProgressLines:
    """The run's progress on ``stream``: a line when an experiment starts, ``[k/n]`` with k
    counting the experiments started so far (so k rises from 1 to n whatever order the
    workers take them in), and one when it ends, with the same ``[k/n]``, its time, how many
    are done and its headline or error."""

    def __init__(self, stream=None):
        self.stream = sys.stderr if stream is None else stream
        self.t0 = time.perf_counter()
        self.started: dict[str, int] = {}  # key -> k, its place in the starting order
        self.finished = 0

    def __call__(self, kind, i, n, entry, record):
        elapsed = time.perf_counter() - self.t0
        if entry.key not in self.started:
            self.started[entry.key] = len(self.started) + 1
        tag = f"[{self.started[entry.key]}/{n}] {entry.figure} {entry.key}"
        if kind == "start":
            text = f"{tag} ... (elapsed {elapsed:.0f} s)"
        else:
            self.finished += 1
            done = f" ({self.finished} of {n} done, elapsed {elapsed:.0f} s)"
            if record["status"] == "ok":
                text = f"{tag}: {record['seconds']:.1f} s; {record['headline']}{done}"
            else:
                text = f"{tag}: FAILED after {record['seconds']:.1f} s: {record['error']}{done}"
        print(text, file=self.stream, flush=True)


def cmd_reproduce(args) -> int:
    import matplotlib

    from jaxbasin.problems.checks import prepare_out
    from jaxbasin.problems.report import write_report
    from jaxbasin.problems.reproduce import (
        owned_reproductions,
        planned,
        reproduce,
        reproductions,
    )

    only = None if args.only is None else args.only.split(",")
    systems = args.systems or None
    entries = reproductions(only, systems)  # ValueError naming the systems or the known keys
    if args.list:
        owner = {e.key: name for name, e in owned_reproductions(systems)}
        for e in entries:
            print(f"{e.key:<16} {owner[e.key]:<18} {e.figure:<22} {e.command}")
        return 0
    matplotlib.use("Agg")  # files only; the library never picks a backend at import
    out = prepare_out(args.out)
    progress = ProgressLines()
    mode = "quick sizes" if args.quick else "thesis sizes"
    runs, left_out = planned(only, systems, args.quick)  # what reproduce() will run
    skipped = (f" ({len(left_out)} left out: {', '.join(e.key for e in left_out)}; "
               "--list names them, --only runs them)") if left_out else ""
    print(f"jaxbasin reproduce: {len(runs)} experiment(s) at {mode} into {out}/{skipped}",
          file=sys.stderr, flush=True)
    from jaxbasin.problems.distribute import backend_of, close_backend

    jobs = args.jobs or min(2, os.cpu_count() or 1)
    backend = backend_of(args, jobs if len(runs) > 1 else 1)
    try:
        record = reproduce(out, quick=args.quick, only=only, on_event=progress, jobs=jobs,
                           systems=systems, backend=backend, resume=args.resume)
    finally:
        close_backend(backend)
    command = ["jaxbasin reproduce"] + list(args.systems) + \
        (["--quick"] if args.quick else []) + \
        ([f"--only {args.only}"] if args.only else []) + [f"--out {args.out}"]
    record["command_line"] = " ".join(command)
    paths = write_report(record, out)
    failed = [r["key"] for r in record["experiments"] if r["status"] != "ok"]
    print(f"{len(record['experiments'])} experiment(s) in {record['seconds']:.0f} s"
          f"{'; FAILED: ' + ', '.join(failed) if failed else ''}; wrote "
          + ", ".join(paths))
    if record["interrupted"]:
        return 130
    return 1 if failed else 0


__all__ = ["add_reproduce_parser", "cmd_reproduce"]
