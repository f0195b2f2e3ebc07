"""Independent tasks on local processes or a Dask cluster (docs/cluster.md): ``Task``,
``run_tasks`` (``jaxbasin.cluster.tasks``) and the backends (``jaxbasin.cluster.backends``).
Sweeps, chunked transition tables and ``jaxbasin reproduce`` hand out their work through
them; Dask is imported only when a ``DaskBackend`` connects."""

from jaxbasin.cluster.backends import DaskBackend, LocalBackend, make_backend
from jaxbasin.cluster.tasks import Task, read_record, result_folder, run_task, run_tasks

__all__ = ["DaskBackend", "LocalBackend", "Task", "make_backend", "read_record",
           "result_folder", "run_task", "run_tasks"]
