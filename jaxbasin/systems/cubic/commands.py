"""The cubic system's command plans: ``jaxbasin transitions cubic`` (thesis §5.1.1, §7.2;
docs/transitions.md).

The table is the controlled system on its learning grid; a transition holds its input
while the state stays in its cell (``HOLD`` decisions at most): the flow near the stable
nodes is slow against the 0.1-wide cells, and a one-decision successor set that contains
the cell itself can never be pessimistic. Goal: the goal square (status GOAL), to the fixed
point; reference ``cubic_reference`` (closed form).
"""

from __future__ import annotations

from jaxbasin.problems.transitions import TableSetup, table_from_setup, table_plan

#: Decisions a transition may hold its input while the state stays in its cell.
HOLD = 40


def cubic_table_setup(problem, grid=None) -> TableSetup:
    """The learning task on ``grid`` (counts; None: the default 40 x 40), ``HOLD``
    decisions per transition at most, queried to the fixed point."""
    return table_from_setup(problem.name, problem.make_setup(grid=grid), hold=HOLD)


TRANSITIONS_PLAN = table_plan(
    cubic_table_setup, hold=HOLD,
    help="the controlled cubic system on its learning grid (§5.1.1): transitions hold the "
         f"input up to {HOLD} decisions while in their cell",
    summary=f"grid table, hold {HOLD}, against the closed-form basin")
