"""Discretization sweeps: does the reconstructed basin converge as cells shrink? (thesis
§7.2, its first open question; docs/learning.md, "Discretization sweeps").

For each grid size N the problem's experiment is rerun with the grid its ``SweepPlan`` gives
for N cells on the first axis (e.g. the compass walker's: θ, φ: N; θ', φ': round(17 N / 24),
kept odd so that 0 stays inside a cell as in the thesis grid), with a number of
episodes proportional to the cells of the start region (``episodes_per_cell`` per cell),
and compared with the same reference.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from jaxbasin.problems.registry import get, names
from jaxbasin.problems.setup import run_experiment


@dataclass(frozen=True)
class SweepRow:
    grid: list[int]
    cells: int
    cell_size: float  # mean width of a cell along the first axis
    episodes: int
    seconds: float
    iou: float
    precision: float
    recall: float
    seed: int = 0

    def as_dict(self) -> dict:
        return asdict(self)


def sweep_problem(system: str):
    """The problem called ``system`` if it can be swept (ValueError naming those that can)."""
    problem = get(system)
    if problem.sweep is None:
        sweepable = [n for n in names("q") if get(n).sweep is not None]
        raise ValueError(f"sweep knows {', '.join(sweepable)}, got {system!r}")
    return problem


def sweep_plan(system: str, n: int, episodes_per_cell: int) -> tuple[tuple[int, ...], int,
                                                                     float]:
    """The grid (cells per axis), the episodes and the cell size along the first axis of
    the sweep's run with ``n`` cells on the first axis (module docstring)."""
    problem = sweep_problem(system)
    plan = problem.sweep
    counts = tuple(plan.counts(n)) if plan.counts else (n,) * len(problem.grid_axes)
    start = plan.start_cells(counts) if plan.start_cells else math.prod(counts)
    return counts, episodes_per_cell * start, plan.cell_size(n) if plan.cell_size else 1 / n


def sweep_setup(system: str, counts, batch: int | None = None):
    """The setup of one sweep run on grid ``counts`` (the plan's, else the problem's)."""
    problem = sweep_problem(system)
    plan = problem.sweep
    return (plan.setup(counts, batch) if plan.setup else
            problem.make_setup(grid=counts, batch=batch))


def sweep_row_task(settings: dict, folder) -> dict:
    """One sweep row as a task (``jaxbasin.cluster.Task``'s ``fn``): learn on the grid of
    ``settings["n"]`` cells on the first axis with ``episodes_per_cell`` and ``seed``
    (``batch``: None for the setup's) and score against the reference; returns the row
    (``SweepRow.as_dict``). Writes nothing but the task's record."""
    system, n = settings["system"], settings["n"]
    counts, episodes, size = sweep_plan(system, n, settings["episodes_per_cell"])
    setup = sweep_setup(system, counts, settings["batch"])
    # The rows score the max-Q read-out only, so the verified one is not computed.
    exp = run_experiment(setup, episodes=episodes, seed=settings["seed"], verify=False)
    c = exp.comparison
    return SweepRow(list(counts), exp.setup.task.n_cells, size, episodes, exp.result.seconds,
                    c.iou, c.precision, c.recall, settings["seed"]).as_dict()


def sweep_tasks(system: str, grids, episodes_per_cell: int, seeds=(0,),
                batch: int | None = None) -> list:
    """The tasks of a sweep: one ``sweep_row_task`` per (grid, seed), grids outermost,
    keyed ``grid-<n>-seed-<seed>``; the cost (for the order) is the grid's episodes."""
    from jaxbasin.cluster.tasks import Task

    tasks = []
    for n in grids:
        _, episodes, _ = sweep_plan(system, n, episodes_per_cell)
        for seed in seeds:
            tasks.append(Task(f"grid-{n}-seed-{seed}", sweep_row_task,
                              {"system": system, "n": int(n),
                               "episodes_per_cell": int(episodes_per_cell),
                               "seed": int(seed), "batch": batch}, cost=float(episodes)))
    return tasks


def sweep(system: str, grids=None, episodes_per_cell: int | None = None, seed: int = 0,
          batch: int | None = None, on_row=None, *, seeds=None, backend=None, out=None,
          resume: bool = False) -> list[SweepRow]:
    """Learn and compare on each grid (default: the problem's) and each seed (``seeds``;
    default ``(seed,)``); returns one row per (grid, seed), grids outermost (see module
    docstring). The rows are tasks (``sweep_tasks``) run on ``backend``
    (``jaxbasin.cluster``; default: this process, one after another) with their records
    under ``out`` (default: a temporary folder of this machine: give workers on other
    machines an ``out`` they all see); ``resume`` keeps the rows already there.
    ``on_row(row)`` is called as each row is in (in the order they finish)."""
    import tempfile

    from jaxbasin.cluster.tasks import run_tasks
    from jaxbasin.problems.distribute import worker_init

    problem = sweep_problem(system)
    plan = problem.sweep
    grids = plan.grids if grids is None else grids
    episodes_per_cell = plan.episodes_per_cell if episodes_per_cell is None else \
        episodes_per_cell
    seeds = (seed,) if seeds is None else tuple(seeds)
    if not grids or min(grids) < 2:
        raise ValueError(f"grids must be cell counts >= 2, got {list(grids)}")
    if episodes_per_cell < 1:
        raise ValueError(f"episodes_per_cell must be >= 1, got {episodes_per_cell}")
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct, got {list(seeds)}")
    tasks = sweep_tasks(system, grids, episodes_per_cell, seeds, batch)

    def done(task, record, reused):
        if on_row is not None:
            on_row(SweepRow(**record["summary"]))

    with tempfile.TemporaryDirectory(prefix="jaxbasin-sweep-") as tmp:
        records = run_tasks(tasks, tmp if out is None else out, backend, resume=resume,
                            init=worker_init(), on_done=done)
    return [SweepRow(**r["summary"]) for r in records]


def sweep_curves(rows: list[SweepRow]) -> dict:
    """``plot_sweep``'s data: cell sizes (R,), cells in each grid (R,), the grids' counts
    per axis (R lists) and per score ("iou", "precision", "recall") its values (R,)."""
    return {"cell_size": np.array([r.cell_size for r in rows]),
            "cells": np.array([r.cells for r in rows]), "grid": [list(r.grid) for r in rows],
            **{k: np.array([getattr(r, k) for r in rows]) for k in ("iou", "precision",
                                                                      "recall")}}
