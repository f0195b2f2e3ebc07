"""Balance as contact modes (thesis §6.3; docs/balance.md): subtasks between non-fall
contact configurations, learned in one batched run, their queries (Algorithms 6.1/6.2),
their uses in a controller (§6.3.1, eqs. 6.9, 6.10) and evidence by direct simulation."""

from jaxbasin.balance.modes import ModeSpace
from jaxbasin.balance.queries import (
    SequenceAnswer,
    check_configurations,
    next_configurations,
    subtask_basins,
)
from jaxbasin.balance.subtasks import (
    ContactModes,
    ModeState,
    ModeTask,
    SubtaskTables,
    learn_subtasks,
)

__all__ = ["ContactModes", "ModeSpace", "ModeState", "ModeTask", "SequenceAnswer",
           "SubtaskTables", "check_configurations", "learn_subtasks", "next_configurations",
           "subtask_basins"]
