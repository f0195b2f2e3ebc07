"""Where ``run_tasks`` runs its tasks (docs/cluster.md): this process or a pool of local
processes (``LocalBackend``, the default), or a Dask cluster started by the user
(``DaskBackend``: ``dask scheduler`` / ``dask worker`` by hand, dask-jobqueue's
``SLURMCluster`` / ``PBSCluster`` on a batch system, or a ``distributed.LocalCluster``).

Dask is an optional extra (``pip install -e ".[cluster]"``): it is imported only when a
``DaskBackend`` connects, and a missing install or a scheduler that does not answer within
``timeout`` seconds is a ``ValueError`` with one line saying so, never a hang. The Dask
engine reruns a task whose worker dies (up to its ``distributed.scheduler.allowed-failures``,
3 by default); the task's atomic result (``jaxbasin.cluster.tasks``) means its half-written
output is never read. Results go to files under ``out``, so every worker must see ``out``
on a shared file system (one machine: any folder).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from jaxbasin.cluster.tasks import Task, execute

#: Seconds a ``DaskBackend`` waits for its scheduler before giving up.
CONNECT_TIMEOUT = 5.0


class LocalBackend:
    """``jobs`` 1: every task in this process, one after another (what the commands did
    before tasks existed); ``jobs`` > 1: that many spawned worker processes (each compiles
    its own programs), the costliest task first, the next one whenever a worker is free."""

    def __init__(self, jobs: int = 1):
        if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs < 1:
            raise ValueError(f"jobs must be a positive integer, got {jobs!r}")
        self.jobs = jobs

    @property
    def workers(self) -> int:
        return self.jobs

    def describe(self) -> dict:
        return {"backend": "local", "jobs": self.jobs}

    def run(self, tasks: list[Task], out: Path, init=None, on_start: Callable | None = None):
        """Yield (index in ``tasks``, record) as the tasks finish."""
        if self.jobs == 1 or len(tasks) <= 1:
            for i, task in enumerate(tasks):
                if on_start:
                    on_start(task)
                yield i, execute(task, str(out))  # this process has loaded what init would
            return
        import multiprocessing
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

        pool = ProcessPoolExecutor(self.jobs, mp_context=multiprocessing.get_context("spawn"))
        todo = sorted(range(len(tasks)), key=lambda i: -tasks[i].cost)
        running = {}
        try:
            while todo or running:
                while todo and len(running) < self.jobs:
                    i = todo.pop(0)
                    if on_start:
                        on_start(tasks[i])
                    running[pool.submit(execute, tasks[i], str(out), init)] = i
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in done:
                    yield running.pop(future), future.result()
        finally:
            pool.shutdown(wait=not todo and not running, cancel_futures=True)


def import_distributed():
    """The ``distributed`` module, or ValueError saying how to install it."""
    try:
        import distributed
    except ImportError:
        raise ValueError("--scheduler needs Dask's distributed package, which is not "
                         "installed: pip install -e \".[cluster]\"") from None
    return distributed


class DaskBackend:
    """Tasks on a Dask cluster: the scheduler at ``address`` (``tcp://HOST:PORT``), the one
    named in ``scheduler_file`` (what ``dask scheduler --scheduler-file FILE`` writes), or
    an existing ``distributed.Client`` (``client``; not closed here). Connects on first
    use, waiting at most ``timeout`` seconds (module docstring)."""

    def __init__(self, address: str | None = None, scheduler_file: str | None = None,
                 client=None, timeout: float = CONNECT_TIMEOUT):
        if sum(x is not None for x in (address, scheduler_file, client)) != 1:
            raise ValueError("give one of --scheduler ADDRESS and --scheduler-file FILE")
        self.address, self.scheduler_file, self.timeout = address, scheduler_file, timeout
        self._client, self._owned = client, client is None

    def describe(self) -> dict:
        return {"backend": "dask", "scheduler": self.address or self.scheduler_file or
                getattr(self._client, "scheduler", None) and self._client.scheduler.address,
                "workers": self.workers}

    def _where(self) -> str:
        return (f"--scheduler {self.address}" if self.address else
                f"--scheduler-file {self.scheduler_file}")

    def client(self):
        """The connected ``distributed.Client`` (ValueError if none answers in time)."""
        if self._client is not None:
            return self._client
        distributed = import_distributed()
        if self.scheduler_file is not None and not Path(self.scheduler_file).is_file():
            raise ValueError(f"--scheduler-file {self.scheduler_file}: no such file (start "
                             "the scheduler with 'dask scheduler --scheduler-file FILE')")
        if self.address is not None and "://" not in self.address:
            raise ValueError(f"--scheduler must be an address like tcp://HOST:8786, got "
                             f"{self.address!r}")
        address = self.address or scheduler_file_address(self.scheduler_file)
        try:
            probe(address, self.timeout)  # refused or unresolvable: fail before Dask tries
            self._client = distributed.Client(address, timeout=self.timeout,
                                              set_as_default=False)
        except Exception as err:  # OSError, TimeoutError, ValueError for a bad address ...
            why = str(err).splitlines()[0][:160] if str(err) else type(err).__name__
            raise ValueError(f"{self._where()}: no Dask scheduler answered within "
                             f"{self.timeout:g} s ({why}); start one with 'dask scheduler' "
                             "and workers with 'dask worker ADDRESS' (docs/cluster.md)"
                             ) from None
        return self._client

    @property
    def workers(self) -> int:
        """Worker threads the scheduler knows now (at least 1)."""
        info = self.client().scheduler_info()
        return max(1, sum(w.get("nthreads", 1) for w in info.get("workers", {}).values()))

    def run(self, tasks: list[Task], out: Path, init=None, on_start: Callable | None = None):
        """Yield (index in ``tasks``, record) as the tasks finish; pending tasks are
        cancelled if the caller stops early (Ctrl-C, a task's exception)."""
        import uuid

        distributed = import_distributed()
        client = self.client()
        run = uuid.uuid4().hex[:8]
        order = sorted(range(len(tasks)), key=lambda i: -tasks[i].cost)
        futures = {}
        for i in order:
            if on_start:
                on_start(tasks[i])
            # pure=False and a key per run: a rerun recomputes (results are on disk)
            futures[client.submit(execute, tasks[i], str(Path(out).resolve()), init,
                                  key=f"jaxbasin-{run}-{tasks[i].key}", pure=False)] = i
        try:
            for future in distributed.as_completed(list(futures), loop=client.loop):
                yield futures[future], future.result()
        finally:
            client.cancel([f for f in futures if not f.done()])

    def close(self) -> None:
        if self._client is not None and self._owned:
            self._client.close()
            self._client = None


def scheduler_file_address(path) -> str:
    """The scheduler address in a scheduler file (``dask scheduler --scheduler-file``)."""
    import json

    try:
        return str(json.loads(Path(path).read_text())["address"])
    except (OSError, ValueError, KeyError, TypeError):
        raise ValueError(f"--scheduler-file {path}: not a Dask scheduler file (JSON with an "
                         "'address')") from None


def probe(address: str, timeout: float) -> None:
    """Open and close a TCP connection to a ``tcp://HOST:PORT`` address (OSError if it is
    refused, unresolvable or silent for ``timeout`` seconds); other protocols: nothing."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(address)
    if parts.scheme != "tcp":
        return
    try:
        port = parts.port
    except ValueError:
        port = None
    if not parts.hostname or port is None:
        raise OSError(f"no HOST:PORT in {address!r}")
    with socket.create_connection((parts.hostname, port), timeout=timeout):
        pass


def make_backend(scheduler: str | None = None, scheduler_file: str | None = None,
                 jobs: int = 1, timeout: float = CONNECT_TIMEOUT):
    """The backend of the command-line options: ``DaskBackend`` for ``--scheduler`` or
    ``--scheduler-file`` (not both), else ``LocalBackend(jobs)``."""
    if scheduler is not None and scheduler_file is not None:
        raise ValueError("give one of --scheduler and --scheduler-file, not both")
    if scheduler is not None or scheduler_file is not None:
        return DaskBackend(scheduler, scheduler_file, timeout=timeout)
    return LocalBackend(jobs)


__all__ = ["CONNECT_TIMEOUT", "DaskBackend", "LocalBackend", "import_distributed",
           "make_backend"]
