"""The command-line side of ``jaxbasin.cluster`` (docs/cluster.md): the options every
command that hands out tasks shares (``--scheduler``, ``--scheduler-file``, ``--jobs``,
``--resume``), the backend they name, and what a worker process loads first (the problem
files the parent loaded, so that a ``--problems`` system runs on the workers too).
"""

from __future__ import annotations

from jaxbasin.problems.checks import positive_int
from jaxbasin.problems.problem import Option


def cluster_options(jobs: int | None = 1, jobs_help: str | None = None) -> tuple[Option, ...]:
    """``--scheduler``, ``--scheduler-file``, ``--resume`` and (``jobs`` not None) ``--jobs``
    with default ``jobs``."""
    options = [
        Option(("--scheduler",), {
            "default": None, "metavar": "tcp://HOST:PORT",
            "help": "run the tasks on this Dask scheduler's workers (pip install -e "
                    "\".[cluster]\"; --out on a file system they all see; docs/cluster.md)"}),
        Option(("--scheduler-file",), {
            "default": None, "metavar": "FILE",
            "help": "the same, with the scheduler named in the file 'dask scheduler "
                    "--scheduler-file FILE' wrote"}),
        Option(("--resume",), {
            "action": "store_true",
            "help": "keep the finished tasks already under --out (same settings) and run "
                    "only the others"}),
    ]
    if jobs is not None:
        options.append(Option(("--jobs",), {
            "type": positive_int, "default": None,
            "help": jobs_help or f"local worker processes when no scheduler is given "
                                 f"(default {jobs}: this process)"}))
    return tuple(options)


def backend_of(args, jobs: int = 1):
    """The backend the parsed options name (``jaxbasin.cluster.backends.make_backend``):
    Dask for ``--scheduler`` / ``--scheduler-file``, else local with ``--jobs`` (default
    ``jobs``) processes."""
    import os

    from jaxbasin.cluster.backends import make_backend

    n = getattr(args, "jobs", None) or jobs
    most = 4 * (os.cpu_count() or 1)
    if n > most:
        raise ValueError(f"--jobs {n}: at most {most} local processes (4 per core of this "
                         "machine); for more, start a Dask cluster and give --scheduler")
    return make_backend(getattr(args, "scheduler", None), getattr(args, "scheduler_file", None),
                        n)


def worker_init() -> tuple:
    """``(callable, args)`` a worker runs before its first task: load the problem files
    loaded here (``registry.load_problem_files``) and draw figures to files only."""
    from jaxbasin.problems import registry

    return (load_worker, (tuple(registry.loaded_problem_files()),))


def load_worker(problem_files) -> None:
    """A worker process: figures to files only, ``problem_files`` loaded."""
    import matplotlib

    from jaxbasin.problems.registry import load_problem_files

    matplotlib.use("Agg")
    if problem_files:
        load_problem_files(list(problem_files))


def close_backend(backend) -> None:
    """Close a backend's connection if it has one (a ``DaskBackend`` it opened)."""
    close = getattr(backend, "close", None)
    if close is not None:
        close()


__all__ = ["backend_of", "close_backend", "cluster_options", "load_worker", "worker_init"]
