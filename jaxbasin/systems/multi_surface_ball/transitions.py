"""Transition tables of the multi-surface ball's subtasks (thesis §6.2, §7.2;
docs/transitions.md): ``SwitchCells`` samples apex heights inside a height cell
(``SwitchTask`` has no ``at``), ``subtask_tables`` builds one table per subtask, and
``transitions_run`` is ``jaxbasin transitions multi-surface-ball``'s computation: the
tables, their M-tables as fixed points and the connect verdict drawn from them.
"""

from __future__ import annotations

import time

import jax.numpy as jnp

from jaxbasin.core.pytree import pytree_dataclass
from jaxbasin.core.system import RUNNING
from jaxbasin.transitions.table import build_table


@pytree_dataclass
class SwitchCells:
    """Cell geometry of a ``SwitchTask``: cell (k, S, height cell c) -> the state at an
    apex height uniform in cell c, on surface S, k apexes waited, with its next flight
    simulated as the task does; nothing is "outside" (heights above the window end by
    ``allowed``)."""

    task: object

    @property
    def n_uniforms(self) -> int:
        return 1

    def state(self, cell, u):
        from .task import SwitchState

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


def subtask_tables(setup, pairs, samples: int, seed: int = 0) -> dict:
    """Transition tables {(i, j): TransitionTable} of the subtasks ``pairs`` (0-based) of
    a ``MultiSurfaceSetup``."""
    out = {}
    for i, j in pairs:
        task = setup.task(i, j)
        out[(i, j)] = build_table(task, SwitchCells(task), samples, seed)
    return out


def transitions_run(setup, pairs, samples: int, seed: int, cyclic: bool) -> dict:
    """The tables of ``pairs`` (``subtask_tables``), their M-tables as fixed points
    (``reach.mtable_fixed_point``) and the connect verdict drawn from them: a dict with
    ``tables``, ``mtables`` (both by pair), ``verdict`` (``connect.connect``'s dict) and
    ``seconds`` (tables and fixed points)."""
    from jaxbasin.transitions.reach import mtable_fixed_point

    from .connect import connect

    t0 = time.perf_counter()
    tables = subtask_tables(setup, pairs, samples, seed)
    fixed = {p: mtable_fixed_point(t)[0] for p, t in tables.items()}
    seconds = time.perf_counter() - t0
    return {"tables": tables, "mtables": fixed, "seconds": seconds,
            "verdict": connect(setup, pairs, fixed, cyclic=cyclic)}
