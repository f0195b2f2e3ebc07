"""Decision tasks: the one seam between problems and learning engines (docs/tasks.md).

``contract`` states what a task is; the adapters build tasks from systems: ``HybridTask``
(event-located RK4; decisions at a fixed interval or at an event), ``DiscreteTask`` (a
transition function), ``TimeSteppedTask`` (Moreau time-stepping with contacts).
"""

from jaxbasin.tasks.contract import DecisionTask, check_task
from jaxbasin.tasks.discrete import DiscreteTask
from jaxbasin.tasks.hybrid import HybridTask
from jaxbasin.tasks.timestepped import TimeSteppedTask

__all__ = ["DecisionTask", "DiscreteTask", "HybridTask", "TimeSteppedTask", "check_task"]
