"""Transition tables of the registered problems (thesis §7.2; docs/transitions.md): the
generic part of ``jaxbasin transitions SYSTEM``, and what ``jaxbasin basin`` reads
(``jaxbasin.transitions``'s ``table``, ``reach`` and ``io`` know no problem).

A problem offers ``jaxbasin transitions`` through its ``transitions`` plan. A ``TablePlan``
builds one grid table: its ``table_setup(problem, grid, **options) -> TableSetup`` (the
task, cell geometry, read-out slice, reference and default query; ``options`` the plan's
``setup_options``, read from the command line) is the system's part, and
``run_grid_table`` builds, saves and reports the table. ``learning_table_setup`` is the
default: the problem's learning task and grid, one decision per transition, to the fixed
point; ``table_from_setup`` turns a learning ``Setup`` into a ``TableSetup`` with a
system's own hold, horizon and boundary cells. A system whose tables are of another kind
(several subtasks, e.g. the multi-surface ball's) declares a plain ``CommandPlan``.

``build_problem_table`` also simulates each slice point's first decision exactly (the point
read-out, ``reach.point_basins``); ``witnessed_basin`` simulates a basin's controller from
the slice, so every point it returns has a witness trajectory.
"""

from __future__ import annotations

import functools
import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from jaxbasin.basins.basin import cells_at
from jaxbasin.problems.checks import positive_int
from jaxbasin.problems.problem import CommandPlan, Option
from jaxbasin.transitions.table import GridCells, TransitionTable, build_table, point_keys


@dataclass(frozen=True)
class TableSetup:
    """What ``jaxbasin transitions SYSTEM`` builds and ``jaxbasin basin`` reads."""

    name: str
    task: object
    cells: object
    axes: dict
    slice_states: np.ndarray
    reference: np.ndarray | None
    reference_name: str
    horizon: int | None = None
    hold: int = 1
    labels: dict = field(default_factory=dict)
    extras: dict = field(default_factory=dict)


def build_problem_table(ts: TableSetup, samples: int, seed: int = 0,
                        hold: int | None = None) -> tuple[TransitionTable, dict]:
    """The table of a ``TableSetup`` and its read-out dict for ``io.save_table``, with the
    slice points' exact first decisions (``point_keys``; ``reach.point_basins``)."""
    hold = ts.hold if hold is None else hold
    table = build_table(ts.task, ts.cells, samples, seed, hold=hold)
    readout = {"axes": ts.axes, "slice_cells": cells_at(ts.task, ts.slice_states),
               "point_keys": point_keys(ts.task, ts.cells, ts.slice_states, hold),
               "reference": ts.reference, "cell_centres": ts.task.grid.centres()}
    return table, readout


#: Result folders of the range tasks under the table folder (removed once it is saved).
CHUNKS_FOLDER = "chunks"


@functools.lru_cache(maxsize=4)
def _worker_table_setup(name: str, grid, options) -> TableSetup:
    return table_setup(name, None if grid is None else tuple(grid), **dict(options))


def range_task(settings: dict, folder) -> dict:
    """A range task (``jaxbasin.cluster.Task``'s ``fn``): the table rows of cells
    ``settings["lo"] .. settings["hi"] - 1`` of problem ``settings["system"]``'s table
    setup on ``settings["grid"]`` (with its ``options``), ``samples`` points per cell from
    ``seed``, ``hold``; written to ``folder/part.npz``. The setup is built once per
    process."""
    from jaxbasin.transitions.chunks import range_part, save_part

    ts = _worker_table_setup(settings["system"], None if settings["grid"] is None else
                             tuple(settings["grid"]),
                             tuple(sorted(settings["options"].items())))
    part = range_part(ts.task, ts.cells, settings["samples"], settings["seed"],
                      settings["lo"], settings["hi"], settings["hold"],
                      settings["chunk_decisions"])
    save_part(folder, part)
    return {"lo": part.lo, "hi": part.hi, "stored_successors": int(part.keys.size)}


def table_tasks(name: str, grid, samples: int, seed: int, hold: int, chunks: int,
                options: dict | None = None, ts: TableSetup | None = None,
                chunk_decisions: int = 1 << 18) -> list:
    """The range tasks (``chunks/<i>``) of problem ``name``'s table on ``grid`` (counts;
    None: its default): about ``chunks`` cell ranges (``chunks.cell_ranges``), each a
    ``range_task``. ``ts``: the table setup if built already; ``chunk_decisions``:
    ``build_table``'s (decisions per compiled call)."""
    from jaxbasin.cluster.tasks import Task
    from jaxbasin.transitions.chunks import cell_ranges
    from jaxbasin.transitions.table import chunk_cells

    options = dict(options or {})
    ts = table_setup(name, grid, **options) if ts is None else ts
    ranges = cell_ranges(ts.task.n_cells, chunk_cells(ts.task, samples, chunk_decisions),
                         chunks)
    width = len(str(len(ranges) - 1))
    base = {"system": name, "grid": None if grid is None else [int(n) for n in grid],
            "options": options, "samples": samples, "seed": seed, "hold": hold,
            "chunk_decisions": chunk_decisions}
    return [Task(f"{CHUNKS_FOLDER}/{i:0{width}d}", range_task, base | {"lo": lo, "hi": hi},
                 cost=hi - lo) for i, (lo, hi) in enumerate(ranges)]


def build_chunked_table(name: str, grid, samples: int, seed: int = 0, hold: int | None = None,
                        chunks: int = 8, options: dict | None = None, *, out, backend=None,
                        resume: bool = False, ts: TableSetup | None = None,
                        on_done=None, chunk_decisions: int = 1 << 18
                        ) -> tuple[TransitionTable, dict]:
    """``build_problem_table`` of problem ``name``'s table setup, built as ``chunks`` range
    tasks (``table_tasks``) on ``backend`` (``jaxbasin.cluster``; default this process)
    with their results under ``out/chunks/`` and merged (``chunks.merge_parts``): the same
    table, bit for bit. ``resume``: keep the ranges already finished there. Returns
    (table, read-out) like ``build_problem_table``; ``table.info`` has the tasks' records'
    times (``task_seconds``, ``task_cpu_seconds``) and the merge time."""
    import time
    from pathlib import Path

    from jaxbasin.cluster.tasks import result_folder, run_tasks
    from jaxbasin.problems.distribute import worker_init
    from jaxbasin.transitions.chunks import load_part, merge_parts
    from jaxbasin.transitions.table import goal_count

    options = dict(options or {})
    ts = table_setup(name, grid, **options) if ts is None else ts
    hold = ts.hold if hold is None else hold
    t0 = time.perf_counter()
    tasks = table_tasks(name, grid, samples, seed, hold, chunks, options, ts, chunk_decisions)
    records = run_tasks(tasks, out, backend, resume=resume, init=worker_init(),
                        on_done=on_done)
    t1 = time.perf_counter()
    parts = [load_part(result_folder(out, t.key)) for t in tasks]
    table = merge_parts(parts, ts.task.n_cells, ts.task.n_actions, goal_count(ts.task),
                        samples)
    del parts
    seconds = time.perf_counter() - t0
    info = {"seed": seed, "hold": hold, "chunks": len(tasks),
            "task_seconds": [r["seconds"] for r in records],
            "task_cpu_seconds": [r["cpu_seconds"] for r in records],
            "tasks_wall_seconds": t1 - t0, "merge_seconds": seconds - (t1 - t0)}
    table = TransitionTable(table.n_cells, table.n_actions, table.n_goal, samples,
                            table.indptr, table.keys, table.counts, seconds, info)
    readout = {"axes": ts.axes, "slice_cells": cells_at(ts.task, ts.slice_states),
               "point_keys": point_keys(ts.task, ts.cells, ts.slice_states, hold),
               "reference": ts.reference, "cell_centres": ts.task.grid.centres()}
    Path(out).mkdir(parents=True, exist_ok=True)
    return table, readout


def table_from_setup(name: str, setup, *, horizon: int | None = None, hold: int = 1,
                     outer=None) -> TableSetup:
    """The ``TableSetup`` of a learning ``Setup`` (``jaxbasin.problems.setup``): its task on
    its grid (``GridCells``; ``outer``: per axis the (low, high) the boundary cells stand
    for, None: the grid's edges), its slice, reference and labels; ``horizon``: the default
    query's decisions (None: the fixed point); ``hold``: decisions a transition may hold its
    action while it stays in its cell."""
    task = setup.task
    return TableSetup(name, task, GridCells(task, outer), dict(setup.axes),
                      np.asarray(setup.slice_states), np.asarray(setup.reference),
                      setup.reference_name, horizon, hold,
                      dict(setup.labels) or {k: k for k in setup.axes},
                      {"outer": outer})


def learning_table_setup(problem, grid=None) -> TableSetup:
    """The default table setup: ``problem``'s learning task on ``grid`` (counts; None: its
    default), one decision per transition, queried to the fixed point."""
    return table_from_setup(problem.name, problem.make_setup(grid=grid))


def grid_option() -> Option:
    """``--grid``: the table's cell counts."""
    return Option(("--grid",), {"default": None,
                                "help": "cell counts N1,N2,... or a named grid (default: "
                                        "the problem's)"})


def hold_option(hold: int) -> Option:
    """``--hold``: decisions a transition may hold its action in its cell (None: the table
    setup's, ``hold``)."""
    return Option(("--hold",), {"type": positive_int, "default": None,
                                "help": "decisions a transition may hold its action while "
                                        f"it stays in its cell (default {hold})"})


def table_settings(name: str, ts: TableSetup, table: TransitionTable, samples: int,
                   seed: int, hold: int) -> dict:
    """``settings.json`` of a grid table: the grid and its edges, the sampling, the query
    defaults (``hold``, ``outer``, ``horizon``), the table's size and time, and what
    ``jaxbasin basin`` reads back (``reference``, ``labels``)."""
    from jaxbasin.transitions.table import bitset_nbytes, qtable_nbytes

    return {
        "system": name, "grid": ts.task.grid.describe()["shape"],
        "edges": [np.asarray(e).tolist() for e in ts.task.grid.edges],
        "samples": samples, "seed": seed, "hold": hold,
        "outer": ts.extras.get("outer"), "horizon": ts.horizon,
        "cells": table.n_cells, "actions": table.n_actions,
        "decisions": table.n_rows * table.samples, "seconds": table.seconds,
        "stored_successors": int(table.keys.size),
        "bytes_csr": table.nbytes, "bytes_bitset": bitset_nbytes(table),
        "bytes_qtable": qtable_nbytes(table.n_cells, table.n_actions),
        "reference": ts.reference_name, "labels": ts.labels,
    }


def run_grid_table(problem, args) -> int:
    """``jaxbasin transitions SYSTEM`` for a ``TablePlan``: the table of the plan's
    ``table_setup`` on ``--grid`` with ``--samples`` points per cell and ``--hold``, saved
    in ``--out`` (``io.save_table``: table, read-out, ``table_settings``) and reported in
    one line (``--json``: the settings without the edges)."""
    from jaxbasin.problems.distribute import backend_of, close_backend
    from jaxbasin.transitions.io import save_table

    plan = problem.plan("transitions")
    counts = problem.parse_grid(args.grid)
    options = {k: getattr(args, k) for k in plan.setup_options}
    ts = plan.table_setup(problem, counts, **options)
    hold = ts.hold if args.hold is None else args.hold
    chunks = getattr(args, "chunks", None)
    local = getattr(args, "scheduler", None) is None and \
        getattr(args, "scheduler_file", None) is None and (getattr(args, "jobs", None) or 1) == 1
    if chunks is None and local and not getattr(args, "resume", False):
        table, readout = build_problem_table(ts, args.samples, args.seed, args.hold)
        extra = {}
    else:
        backend = backend_of(args)
        try:
            chunks = chunks or 4 * backend.workers
            table, readout = build_chunked_table(
                problem.name, counts, args.samples, args.seed, hold, chunks, options,
                out=args.out, backend=backend, resume=args.resume, ts=ts)
            extra = {"chunks": table.info["chunks"], **backend.describe(),
                     "tasks_wall_seconds": table.info["tasks_wall_seconds"],
                     "merge_seconds": table.info["merge_seconds"],
                     "task_seconds": table.info["task_seconds"],
                     "task_cpu_seconds": table.info["task_cpu_seconds"]}
        finally:
            close_backend(backend)
    settings = table_settings(problem.name, ts, table, args.samples, args.seed, hold) | extra
    save_table(args.out, table, settings, readout)
    shutil.rmtree(Path(args.out) / CHUNKS_FOLDER, ignore_errors=True)
    if args.json:
        print(json.dumps(settings | {"edges": None}))
    else:
        print(f"{problem.name}: {table.n_cells} cells x {table.n_actions} actions x "
              f"{table.samples} samples in {table.seconds:.1f} s; "
              f"{table.keys.size} successors, {table.nbytes / 1e6:.1f} MB (Q-table "
              f"{settings['bytes_qtable'] / 1e6:.1f} MB) -> {args.out}")
    return 0


@dataclass(frozen=True)
class TablePlan(CommandPlan):
    """A transitions plan that builds one grid table (module docstring):
    ``table_setup(problem, grid, **options) -> TableSetup`` with ``options`` the parsed
    options named in ``setup_options`` (argparse's names: ``outer_speed`` for
    ``--outer-speed``); ``run`` is ``run_grid_table``. Build one with ``table_plan``."""

    run: Callable = run_grid_table
    table_setup: Callable = learning_table_setup
    setup_options: tuple[str, ...] = ()


def table_plan(table_setup: Callable = learning_table_setup, *, hold: int = 1,
               options: tuple[Option, ...] = (), setup_options: tuple[str, ...] = (),
               help: str = "", summary: str = "") -> TablePlan:
    """A ``TablePlan`` with the options ``--grid``, ``--hold`` (its help naming the table
    setup's default ``hold``), the system's ``options`` and those of a build in cell
    ranges (``chunk_options``)."""
    return TablePlan(table_setup=table_setup, setup_options=setup_options, help=help,
                     summary=summary, options=(grid_option(), hold_option(hold), *options,
                                               *chunk_options()))


def chunk_options() -> tuple[Option, ...]:
    """``--chunks`` and the cluster options (``distribute.cluster_options``): the table
    built as cell-range tasks and merged (``build_chunked_table``), locally or on Dask."""
    from jaxbasin.problems.distribute import cluster_options

    return (Option(("--chunks",), {
        "type": positive_int, "default": None,
        "help": "build the table as this many cell-range tasks and merge them (the same "
                "table, bit for bit; default: one piece in this process, or 4 per worker "
                "with --jobs or --scheduler)"}),
        *cluster_options(1, "cell-range tasks run at once in local worker processes "
                            "(default 1: this process)"))


#: The default transitions plan of a Q problem: ``learning_table_setup``.
LEARNING_TABLE_PLAN = table_plan(
    summary="one grid table of the learning task (one decision per transition)")


def table_setup(name: str, grid=None, **options) -> TableSetup:
    """The table setup of registered problem ``name`` on ``grid`` (counts; None: its
    default) through its ``TablePlan`` (``options``: those of its ``setup_options``, e.g.
    ``outer_speed``); ValueError if it has no transitions plan or one of another kind."""
    from jaxbasin.problems import registry

    problem = registry.get_with_plan(name, "transitions")
    plan = problem.plan("transitions")
    if not isinstance(plan, TablePlan):
        raise ValueError(f"{name}: its transitions plan builds no single grid table (it is "
                         "not a TablePlan)")
    return plan.table_setup(problem, grid, **options)


def witnessed_basin(ts: TableSetup, table: TransitionTable, mode: str = "pessimistic",
                    out: str | None = None, graph=None) -> np.ndarray:
    """Slice points (P,) bool with a witness trajectory: some first action, then the
    table's controller (``reach.reach_policy`` of ``mode``: in a cell of level j the action
    that led every sampled point of it to a lower level), reaches the goal within the
    setup's horizon in direct simulation (``jaxbasin.basins.verified.verified_basin``, one
    decision per step, so for ``hold`` 1 tables). Every such point is in the true basin of
    the task as posed: the sampling's errors only cost coverage."""
    from jaxbasin.basins.verified import verified_basin
    from jaxbasin.transitions.reach import Goal, reach_policy

    if ts.horizon is None:
        raise ValueError(f"{ts.name}: the witness needs a horizon (the setup has none)")
    _, action = reach_policy(table, Goal(), mode, ts.horizon, out, graph)
    q = np.zeros((table.n_cells, table.n_actions), np.float32)
    has = action >= 0
    q[np.flatnonzero(has), action[has]] = 1.0
    return verified_basin(ts.task, q, ts.slice_states, ts.horizon)
