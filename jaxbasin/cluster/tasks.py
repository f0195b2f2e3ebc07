"""Independent tasks with atomic results: the one way jaxbasin hands out a bag of work
(sweep rows, transition-table chunks, reproduce entries) to local processes or a Dask
cluster (``jaxbasin.cluster.backends``; docs/cluster.md).

A ``Task`` is a pure function of its settings: ``fn(settings, folder) -> summary`` computes
from ``settings`` (JSON-able: grid, seed, cell range, entry key) alone, writes whatever it
produces into ``folder`` and returns a small JSON-able summary. ``run_task`` gives it a
fresh staging folder next to its result folder ``out/<key>``, writes the record
(``task.json``: key, settings, summary, times, host) into it last and renames the staging
folder to ``out/<key>`` (``os.replace``: atomic on one file system). So a result folder
either holds a whole result or does not exist: a task whose process dies mid-way leaves
only a staging folder (``.<name>.part-<id>``), which nothing reads and ``run_tasks``
removes at the end of the run. Two attempts at the same task (a worker presumed dead that
was only slow) both compute the same bits; the second rename finds the first's folder and
its own staging folder is dropped.

``run_tasks(tasks, out, backend, resume=...)`` runs the tasks and returns their records in
the tasks' order. With ``resume`` a task whose result folder exists is not rerun (its
record is read back; ValueError if it was made with other settings); without it, old
result folders of the tasks are removed first, so every number comes from this run.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import time
import uuid
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from jaxbasin.core.jsonio import dumps, json_safe, write_json

#: The record a finished task leaves in its result folder (written last, before the rename).
RECORD_FILE = "task.json"
#: Infix of a task's staging folder name: ``.<name>.part-<id>``.
PART = ".part-"


@dataclass(frozen=True)
class Task:
    """One independent piece of work (module docstring).

    key: its result folder under ``out``, a relative POSIX path such as ``grid-24-seed-0``
    or ``chunks/00003`` (unique within a run); fn: ``fn(settings, folder) -> summary``, a
    module-level function (workers import it by name); settings: its only input,
    JSON-able; cost: a rough relative run time (the longest start first)."""

    key: str
    fn: Callable[[dict, Path], dict]
    settings: dict = field(default_factory=dict)
    cost: float = 0.0

    def __post_init__(self):
        p = PurePosixPath(self.key)
        if not self.key or p.is_absolute() or any(s in ("", ".", "..") or s.startswith(".")
                                                   for s in self.key.split("/")):
            raise ValueError(f"task key must be a relative path of plain names (no '..', "
                             f"no leading '.'), got {self.key!r}")


def plain_settings(settings: dict) -> dict:
    """``settings`` as they read back from JSON (tuples as lists, NumPy values as Python
    ones): the form ``--resume`` compares."""
    return json.loads(dumps(settings, indent=None))


def result_folder(out, key: str) -> Path:
    """The result folder ``out/<key>`` of a task."""
    return Path(out).joinpath(*key.split("/"))


def read_record(folder) -> dict | None:
    """The record of a finished task's result folder, None if there is none (no folder, or
    one without a readable ``task.json``)."""
    path = Path(folder) / RECORD_FILE
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def run_task(task: Task, out) -> dict:
    """Run ``task`` into a staging folder and rename it to ``out/<key>`` (module
    docstring); returns the record: ``key``, ``settings``, ``summary`` (what ``fn``
    returned), ``seconds`` (wall), ``cpu_seconds`` (this process), ``host``, ``pid``,
    ``peak_rss_mb`` (the process's peak memory so far)."""
    final = result_folder(out, task.key)
    done = read_record(final)
    if done is not None and done.get("settings") == plain_settings(task.settings):
        return done  # another attempt finished it (a worker presumed dead was only slow)
    final.parent.mkdir(parents=True, exist_ok=True)
    staging = final.with_name(f".{final.name}{PART}{uuid.uuid4().hex[:12]}")
    staging.mkdir()
    t0, c0 = time.perf_counter(), time.process_time()
    summary = task.fn(dict(task.settings), staging)
    record = {"key": task.key, "settings": plain_settings(task.settings),
              "summary": json_safe(summary), "seconds": time.perf_counter() - t0,
              "cpu_seconds": time.process_time() - c0, "host": socket.gethostname(),
              "pid": os.getpid(), "peak_rss_mb": _peak_rss_mb()}
    write_json(staging / RECORD_FILE, record)
    try:
        os.replace(staging, final)
    except OSError:
        if read_record(final) is None:
            raise
        shutil.rmtree(staging, ignore_errors=True)  # the other attempt won: same bits
    return record | {"summary": summary}  # the file's is strict JSON (NaN as null)


def _peak_rss_mb() -> float | None:
    """The process's peak resident memory so far, MB (None where ``resource`` is missing)."""
    try:
        import resource
    except ImportError:
        return None
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB


_initialised: set = set()


def execute(task: Task, out: str, init=None) -> dict:
    """What a worker runs: ``init`` (``(callable, args)`` or None: e.g. loading the
    problem files the parent loaded) once per process, then ``run_task``."""
    if init is not None:
        fn, args = init
        marker = (getattr(fn, "__module__", ""), getattr(fn, "__qualname__", repr(fn)),
                  repr(args))
        if marker not in _initialised:
            fn(*args)
            _initialised.add(marker)
    return run_task(task, out)


def _remove_staging(out, tasks: Iterable[Task]) -> None:
    """Remove the staging folders the tasks' attempts left (killed processes)."""
    for parent in {result_folder(out, t.key).parent for t in tasks}:
        if parent.is_dir():
            for p in parent.iterdir():
                if p.name.startswith(".") and PART in p.name:
                    shutil.rmtree(p, ignore_errors=True)


def run_tasks(tasks, out, backend=None, *, resume: bool = False, init=None,
              on_start: Callable | None = None, on_done: Callable | None = None
              ) -> list[dict]:
    """Run ``tasks`` (a list of ``Task``) with results under ``out`` on ``backend``
    (default: this process, one task after another; ``backends.LocalBackend``,
    ``backends.DaskBackend``) and return their records in the tasks' order.

    resume: keep the tasks whose result folder exists (ValueError if one was made with
    other settings: give another ``--out`` or leave ``--resume`` out); otherwise remove
    them first. init: ``(callable, args)`` a worker process runs once before its first
    task. on_start(task) when a task is handed out; on_done(task, record, reused) when its
    record is in (``reused``: read back under ``resume``). A task's exception propagates
    (the others' finished results stay on disk for ``--resume``)."""
    from jaxbasin.cluster.backends import LocalBackend

    tasks = list(tasks)
    keys = [t.key for t in tasks]
    if len(set(keys)) != len(keys):
        raise ValueError(f"task keys must be unique, got {keys}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    records: dict[int, dict] = {}
    todo = []
    for i, task in enumerate(tasks):
        final = result_folder(out, task.key)
        old = read_record(final) if final.exists() else None
        if resume and old is not None:
            if old.get("settings") != plain_settings(task.settings):
                raise ValueError(f"--resume: {final} was made with other settings "
                                 f"({old.get('settings')} instead of "
                                 f"{plain_settings(task.settings)}); give another --out or "
                                 "leave --resume out")
            records[i] = old
            if on_done:
                on_done(task, old, True)
            continue
        if final.exists():
            shutil.rmtree(final)
        todo.append(i)
    backend = LocalBackend(1) if backend is None else backend
    try:
        for j, record in backend.run([tasks[i] for i in todo], out, init, on_start):
            records[todo[j]] = record
            if on_done:
                on_done(tasks[todo[j]], record, False)
    finally:
        _remove_staging(out, tasks)
    return [records[i] for i in range(len(tasks))]


__all__ = ["PART", "RECORD_FILE", "Task", "execute", "plain_settings", "read_record",
           "result_folder", "run_task", "run_tasks"]
