"""Transition tables of the registered problems: which task, cell geometry, read-out slice,
reference and default query each system uses (the experiments layer of
``jaxbasin.transitions``; ``table``, ``reach`` and ``io`` know no system).

- ``cubic`` (thesis §5.1.1): the controlled system on its learning grid; a transition holds
  its input while the state stays in its cell (``hold`` = 40 decisions at most): the
  flow near the stable nodes is slow against the 0.1-wide cells, and a one-decision
  successor set that contains the cell itself can never be pessimistic. Goal: the goal
  square (status GOAL), to the fixed point; reference ``cubic_reference`` (closed form).
- ``compass-walker`` (§5.2.1): the thesis grid, one decision of 0.1 s per transition, a
  heel strike within 10 decisions; the boundary cells of θ' and φ' stand for everything out
  to ±``WALKER_OUTER_SPEED`` (the grid clips states there, ``GridCells.outer``); read on
  the double-stance slice against the actuated bound (``walker_actuated_bound``).
- any other Q problem: its learning task and grid, one decision, to the fixed point.
- the multi-surface ball's subtasks (§6.2): ``SwitchCells`` samples apex heights inside a
  height cell (``SwitchTask`` has no ``at``); used by ``multi_surface_tables``.

``build_problem_table`` also simulates each slice point's first decision exactly (the point
read-out, ``reach.point_basins``); ``witnessed_basin`` simulates a basin's controller from
the slice, so every point it returns has a witness trajectory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import jax.numpy as jnp
import numpy as np

from jaxbasin.basins.basin import cells_at
from jaxbasin.core.pytree import pytree_dataclass
from jaxbasin.core.system import RUNNING
from jaxbasin.transitions.table import GridCells, TransitionTable, build_table, point_keys

#: |θ'|, |φ'| (rad/τ) the walker's boundary speed cells stand for (the grid ends at 1.5).
WALKER_OUTER_SPEED = 4.0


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


def table_setup(name: str, grid=None, outer_speed: float | None = None) -> TableSetup:
    """The table setup of registered Q problem ``name`` on ``grid`` (counts; None: its
    default). ``outer_speed``: the walker's boundary speed cells (default
    ``WALKER_OUTER_SPEED``; 0: none, the grid's edges)."""
    from jaxbasin.problems import registry

    problem = registry.get(name, "q")
    setup = problem.make_setup(grid=grid)
    task = setup.task
    horizon, hold, outer = None, 1, None
    if name == "compass-walker":
        horizon = setup.cfg.horizon
        v = WALKER_OUTER_SPEED if outer_speed is None else float(outer_speed)
        if v < 0:
            raise ValueError(f"outer speed must be >= 0, got {v}")
        if v > 0:
            outer = ((-math.pi / 2, math.pi / 2), (-math.pi, math.pi), (-v, v), (-v, v))
    elif name == "cubic":
        hold = 40
    return TableSetup(name, task, GridCells(task, outer), dict(setup.axes),
                      np.asarray(setup.slice_states), np.asarray(setup.reference),
                      setup.reference_name, horizon, hold,
                      dict(setup.labels) or {k: k for k in setup.axes},
                      {"outer": outer})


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


@pytree_dataclass
class SwitchCells:
    """Cell geometry of a multi-surface-ball ``SwitchTask``: cell (k, S, height cell c)
    -> the state at an apex height uniform in cell c, on surface S, k apexes waited, with
    its next flight simulated as the task does; nothing is "outside" (heights above the
    window end by ``allowed``)."""

    task: object

    @property
    def n_uniforms(self) -> int:
        return 1

    def state(self, cell, u):
        from jaxbasin.systems.multi_surface_ball.task import SwitchState

        t = self.task
        n = t.n_heights
        c = cell % n
        surface = (cell // n) % t.n_surfaces
        k = cell // (n * t.n_surfaces)
        e = jnp.asarray(t.edges, jnp.float32)
        lo, hi = e[c], e[c + 1]
        h = jnp.maximum(jnp.minimum(lo + u[0] * (hi - lo), jnp.nextafter(hi, lo)),
                        1e-6 * t.h_max)
        s = surface.astype(jnp.int32)
        return SwitchState(h, s, k.astype(jnp.int32), t._flight(h, s),
                           jnp.asarray(RUNNING, jnp.int32))

    def outside(self, state):
        return jnp.asarray(False)


def multi_surface_tables(setup, pairs, samples: int, seed: int = 0) -> dict:
    """Transition tables {(i, j): TransitionTable} of the subtasks ``pairs`` (0-based) of
    a ``MultiSurfaceSetup``."""
    out = {}
    for i, j in pairs:
        task = setup.task(i, j)
        out[(i, j)] = build_table(task, SwitchCells(task), samples, seed)
    return out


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
