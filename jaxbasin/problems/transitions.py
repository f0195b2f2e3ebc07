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

import json
from collections.abc import Callable
from dataclasses import dataclass, field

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
    from jaxbasin.transitions.io import save_table

    plan = problem.plan("transitions")
    counts = problem.parse_grid(args.grid)
    ts = plan.table_setup(problem, counts,
                          **{k: getattr(args, k) for k in plan.setup_options})
    table, readout = build_problem_table(ts, args.samples, args.seed, args.hold)
    hold = ts.hold if args.hold is None else args.hold
    settings = table_settings(problem.name, ts, table, args.samples, args.seed, hold)
    save_table(args.out, table, settings, readout)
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
    setup's default ``hold``) and the system's ``options``."""
    return TablePlan(table_setup=table_setup, setup_options=setup_options, help=help,
                     summary=summary, options=(grid_option(), hold_option(hold), *options))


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
