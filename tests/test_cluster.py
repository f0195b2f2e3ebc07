"""Independent tasks (jaxbasin.cluster) on this process and on a real Dask cluster: atomic
results and --resume, the chunked transition table equal to the one-shot build bit for
bit, a sweep on a LocalCluster equal to the local one, a worker killed mid-task whose task
is rerun with the same result, and a bad scheduler address that fails within seconds.

The reference of every comparison is the plain local run: ``build_table`` in one piece
(one process, no tasks, no merge) and the sweep's rows learned in this process."""

from __future__ import annotations

import dataclasses
import os
import runpy
import shutil
import signal
import socket
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from jaxbasin.cluster.backends import DaskBackend
from jaxbasin.cluster.tasks import PART, RECORD_FILE, Task, read_record, run_tasks
from jaxbasin.problems import distribute, registry
from jaxbasin.problems import reproduce as rp
from jaxbasin.problems.transitions import build_chunked_table, table_setup, table_tasks
from jaxbasin.transitions.chunks import cell_ranges, merge_parts
from jaxbasin.transitions.table import build_table

CALLS: list[str] = []


def square(settings, folder):
    """A test task: writes x² to value.npy and returns it."""
    CALLS.append(settings["name"])
    np.save(Path(folder) / "value.npy", np.asarray(settings["x"]) ** 2)
    return {"square": settings["x"] ** 2}


def _square_tasks(xs):
    return [Task(f"sq/{i}", square, {"name": f"sq{i}", "x": x}) for i, x in enumerate(xs)]


def test_results_are_atomic_and_resume_reruns_only_the_unfinished(tmp_path):
    CALLS.clear()
    records = run_tasks(_square_tasks([1, 2, 3]), tmp_path)
    assert [r["summary"]["square"] for r in records] == [1, 4, 9]
    assert CALLS == ["sq0", "sq1", "sq2"]
    assert float(np.load(tmp_path / "sq" / "2" / "value.npy")) == 9
    # a killed attempt: its staging folder holds a wrong half result, the result is gone
    (tmp_path / "sq" / "1" / RECORD_FILE).unlink()
    half = tmp_path / "sq" / f".1{PART}deadbeef"
    half.mkdir()
    np.save(half / "value.npy", np.asarray(-1))
    CALLS.clear()
    records = run_tasks(_square_tasks([1, 2, 3]), tmp_path, resume=True)
    assert CALLS == ["sq1"]  # the finished ones are not rerun
    assert [r["summary"]["square"] for r in records] == [1, 4, 9]
    assert float(np.load(tmp_path / "sq" / "1" / "value.npy")) == 4
    assert not half.exists()
    with pytest.raises(ValueError, match="--resume: .* other settings"):
        run_tasks(_square_tasks([1, 5, 3]), tmp_path, resume=True)
    CALLS.clear()
    run_tasks(_square_tasks([1, 2, 3]), tmp_path)  # without --resume: all again
    assert CALLS == ["sq0", "sq1", "sq2"]
    with pytest.raises(ValueError, match="task key"):
        Task("../x", square)
    with pytest.raises(ValueError, match="unique"):
        run_tasks(_square_tasks([1]) * 2, tmp_path)


def _assert_same_table(a, b):
    assert (a.n_cells, a.n_actions, a.n_goal, a.samples) == \
        (b.n_cells, b.n_actions, b.n_goal, b.samples)
    for name in ("indptr", "keys", "counts"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and np.array_equal(x, y), name


#: A small table split into several compiled calls: the cubic system's 20 × 20 grid at
#: K = 4 with 64 decisions per call (3 cells), so the ranges have whole calls of 3 cells.
SMALL = {"name": "cubic", "grid": (20, 20), "samples": 4, "seed": 3, "chunk_decisions": 64}


@pytest.fixture(scope="module")
def one_shot():
    ts = table_setup(SMALL["name"], SMALL["grid"])
    return build_table(ts.task, ts.cells, SMALL["samples"], SMALL["seed"],
                       SMALL["chunk_decisions"], ts.hold)


def test_cell_ranges_cover_every_cell_once_on_call_boundaries():
    for n, step, parts in [(400, 3, 7), (10, 4, 100), (5, 5, 1), (1000, 7, 13)]:
        ranges = cell_ranges(n, step, parts)
        assert ranges[0][0] == 0 and ranges[-1][1] == n
        assert all(hi == lo2 for (_, hi), (lo2, _) in zip(ranges, ranges[1:], strict=False))
        assert all(lo % step == 0 and lo < hi for lo, hi in ranges)
        assert len(ranges) <= parts
    with pytest.raises(ValueError, match="--chunks"):
        cell_ranges(10, 2, 0)


def test_chunked_table_equals_the_one_shot_build(tmp_path, one_shot):
    table, readout = build_chunked_table(SMALL["name"], SMALL["grid"], SMALL["samples"],
                                         SMALL["seed"], chunks=6, out=tmp_path,
                                         chunk_decisions=SMALL["chunk_decisions"])
    assert table.info["chunks"] == 6
    _assert_same_table(table, one_shot)
    assert readout["point_keys"].shape[1] == one_shot.n_actions
    parts = sorted((tmp_path / "chunks").iterdir())
    assert len(parts) == 6 and all(read_record(p) for p in parts)
    with pytest.raises(ValueError, match="cover"):
        merge_parts([], one_shot.n_cells, one_shot.n_actions, 1, 4)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_bad_scheduler_address_fails_within_seconds(tmp_path, capsys):
    pytest.importorskip("distributed")
    from jaxbasin.cli.main import main

    port = _free_port()  # nothing listens there
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=f"--scheduler tcp://127.0.0.1:{port}: no Dask "):
        DaskBackend(f"tcp://127.0.0.1:{port}", timeout=3).client()
    with pytest.raises(ValueError, match="no such file"):
        DaskBackend(scheduler_file=str(tmp_path / "none.json")).client()
    with pytest.raises(ValueError, match="tcp://HOST"):
        DaskBackend("127.0.0.1:8786").client()
    code = main(["transitions", "cubic", "--grid", "8,8", "--out", str(tmp_path / "t"),
                 "--scheduler", f"tcp://127.0.0.1:{port}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "no Dask scheduler answered" in err[0]
    assert time.perf_counter() - t0 < 20


# ---- a real cluster: distributed.LocalCluster with two worker processes -----------------


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    import cloudpickle

    # the workers unpickle this module's test tasks by value (tests/ is not on their path)
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0", silence_logs=40) as lc:
        yield lc
    cloudpickle.unregister_pickle_by_value(sys.modules[__name__])


@pytest.mark.slow
def test_sweep_and_chunked_table_on_a_local_cluster_equal_the_local_runs(cluster, tmp_path,
                                                                         one_shot):
    from jaxbasin.problems.sweep import sweep

    local = sweep("cubic", [6], 20, seeds=(0, 1))
    backend = DaskBackend(cluster.scheduler_address)
    try:
        assert backend.workers == 2
        remote = sweep("cubic", [6], 20, seeds=(0, 1), backend=backend, out=tmp_path / "s")
        table, _ = build_chunked_table(SMALL["name"], SMALL["grid"], SMALL["samples"],
                                       SMALL["seed"], chunks=4, out=tmp_path / "t",
                                       backend=backend,
                                       chunk_decisions=SMALL["chunk_decisions"])
    finally:
        backend.close()
    strip = [dataclasses.replace(r, seconds=0.0) for r in local]
    assert [dataclasses.replace(r, seconds=0.0) for r in remote] == strip
    assert [r.seed for r in remote] == [0, 1]
    _assert_same_table(table, one_shot)
    pids = {read_record(p)["pid"] for p in (tmp_path / "t" / "chunks").iterdir()}
    assert os.getpid() not in pids  # the chunks ran in the workers


def stalled_range_task(settings, folder):
    """The range task of ``settings``, but the first attempt of the range starting at
    ``settings["stall_lo"]`` leaves a wrong half result, tells its pid and waits to be
    killed."""
    from jaxbasin.problems.transitions import range_task

    if settings["lo"] == settings["stall_lo"]:
        flag = Path(settings["flag"])
        if not (flag / "released").exists():
            np.savez(Path(folder) / "part.npz", lo=0, hi=0, indptr=np.zeros(1),
                     keys=np.zeros(0), counts=np.zeros(0))
            (flag / "pid.tmp").write_text(str(os.getpid()))
            os.replace(flag / "pid.tmp", flag / "pid")
            for _ in range(600):  # killed here
                time.sleep(0.1)
    return range_task({k: v for k, v in settings.items()
                       if k not in ("stall_lo", "flag")}, folder)


@pytest.mark.slow
def test_a_killed_worker_task_is_rerun_and_its_half_output_never_read(cluster, tmp_path,
                                                                      one_shot):
    import threading

    from jaxbasin.cluster.tasks import result_folder

    ts = table_setup(SMALL["name"], SMALL["grid"])
    tasks = table_tasks(SMALL["name"], SMALL["grid"], SMALL["samples"], SMALL["seed"],
                        ts.hold, 4, ts=ts, chunk_decisions=SMALL["chunk_decisions"])
    flag = tmp_path / "flag"
    flag.mkdir()
    stall = tasks[1].settings["lo"]
    tasks = [dataclasses.replace(t, fn=stalled_range_task,
                                 settings=t.settings | {"stall_lo": stall, "flag": str(flag)})
             for t in tasks]
    killed = []

    def kill_when_stalled():
        for _ in range(600):
            if (flag / "pid").exists():
                pid = int((flag / "pid").read_text())
                (flag / "released").touch()
                os.kill(pid, signal.SIGKILL)  # a worker process of the cluster started here
                killed.append(pid)
                return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_when_stalled)
    killer.start()
    backend = DaskBackend(cluster.scheduler_address)
    try:
        records = run_tasks(tasks, tmp_path / "t", backend)
    finally:
        killer.join()
        backend.close()
    assert killed and killed[0] != records[1]["pid"]  # rerun by another worker process
    from jaxbasin.transitions.chunks import load_part

    parts = [load_part(result_folder(tmp_path / "t", t.key)) for t in tasks]
    table = merge_parts(parts, one_shot.n_cells, one_shot.n_actions, one_shot.n_goal,
                        one_shot.samples)
    _assert_same_table(table, one_shot)
    assert not [p for p in (tmp_path / "t" / "chunks").iterdir() if PART in p.name]


#: A problem file with two synthetic reproduce entries (no JAX): each records the process
#: it ran in.
FAKE_PROBLEM = """
import os

from jaxbasin.problems import reproduce as rp
from jaxbasin.problems.problem import Problem
from jaxbasin.problems.registry import register

RUNS = []


class FakeSystem:
    state_names = ("x",)


def run(quick, out):
    RUNS.append(os.getpid())
    (out / "value.txt").write_text("2.5")
    return rp.Outcome("headline", {"value": 2.5 if quick else 5.0, "pid": os.getpid()},
                      [rp.at_least("score", 0.97, 0.95)], None, [], {"quick": quick})


register(Problem(name="cluster-fake", description="synthetic", system=FakeSystem,
                 engine="simulate", order=5001, reproductions=tuple(
                     rp.Reproduction(k, "Fig. 0.1", "fake " + k, "§0", "a claim",
                                     "jaxbasin " + k, run) for k in ("cl-a", "cl-b"))))
"""


def _fake_problem(tmp_path):
    path = tmp_path / "fake_problem.py"
    path.write_text(FAKE_PROBLEM)
    return path, runpy.run_path(str(path))


def _numbers(record):
    return [(r["key"], r["status"], r["numbers"]["value"], r["checks"])
            for r in record["experiments"]]


def test_reproduce_resume_keeps_the_finished_experiments(tmp_path):
    _, module = _fake_problem(tmp_path)
    try:
        first = rp.reproduce(tmp_path / "r", quick=True, systems=["cluster-fake"])
        assert len(module["RUNS"]) == 2
        shutil.rmtree(tmp_path / "r" / "cl-b")  # as if the run stopped before cl-b ended
        again = rp.reproduce(tmp_path / "r", quick=True, systems=["cluster-fake"],
                             resume=True)
        assert len(module["RUNS"]) == 3  # only cl-b ran again
        assert _numbers(again) == _numbers(first)
        assert [r.get("reused", False) for r in again["experiments"]] == [True, False]
        with pytest.raises(ValueError, match="other settings"):
            rp.reproduce(tmp_path / "r", quick=False, systems=["cluster-fake"], resume=True)
    finally:
        registry.PROBLEMS.pop("cluster-fake", None)


@pytest.mark.slow
def test_reproduce_on_a_local_cluster_equals_the_local_run(cluster, tmp_path, monkeypatch):
    path, _ = _fake_problem(tmp_path)
    # the workers load the problem file as they would after 'jaxbasin --problems FILE'
    monkeypatch.setattr(distribute, "worker_init",
                        lambda: (distribute.load_worker, ((str(path),),)))
    backend = DaskBackend(cluster.scheduler_address)
    try:
        local = rp.reproduce(tmp_path / "l", quick=True, systems=["cluster-fake"])
        remote = rp.reproduce(tmp_path / "c", quick=True, systems=["cluster-fake"],
                              backend=backend)
    finally:
        backend.close()
        registry.PROBLEMS.pop("cluster-fake", None)
    assert _numbers(remote) == _numbers(local)
    assert remote["scheduler"] == cluster.scheduler_address
    assert os.getpid() not in {r["numbers"]["pid"] for r in remote["experiments"]}
    assert (tmp_path / "c" / "cl-a" / "value.txt").read_text() == "2.5"
