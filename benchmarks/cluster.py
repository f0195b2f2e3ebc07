"""Tasks on a Dask LocalCluster against the local run (benchmarks/RESULTS.md, "Tasks on a
Dask cluster"; docs/cluster.md).

    python benchmarks/cluster.py sweep OUT [--grids 6,8,10,12] [--per-cell 1000] [--rounds 2]
    python benchmarks/cluster.py table OUT [--chunks 64]

sweep: ``jaxbasin sweep compass-walker --grids G --seeds 0,1`` in one local process, then
on a fresh ``LocalCluster`` of 2 worker processes (one thread each), alternating, ROUNDS
times; wall clock and CPU (the CLI process; the workers' own CPU via ``Client.run``), the
rows compared without their times, the per-task overhead of 200 trivial tasks (cluster and
this process). Writes OUT/bench.json, one JSON line per round on stdout.

table: the fine walker table (48, 48, 34, 34) at K = 4 on a LocalCluster of 2 workers,
``--chunks`` cell ranges, into OUT; prints the workers' and the client's peak memory. Its
brackets: ``jaxbasin basin --from OUT --json``.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import time
from pathlib import Path


def trivial(settings, folder):
    """A task that does nothing: what is left is the per-task overhead."""
    return {"i": settings["i"]}


def cli(args) -> tuple[float, float]:
    """Wall clock and CPU seconds of ``jaxbasin ARGS`` in a subprocess."""
    t0 = time.perf_counter()
    c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(["jaxbasin", *args], check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (time.perf_counter() - t0,
            (c1.ru_utime + c1.ru_stime) - (c0.ru_utime + c0.ru_stime))


def load() -> list[str]:
    return Path("/proc/loadavg").read_text().split()[:3]


def self_cpu() -> float:
    u = resource.getrusage(resource.RUSAGE_SELF)
    return u.ru_utime + u.ru_stime


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def local_cluster():
    import distributed

    return distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                    dashboard_address=":0", silence_logs=40)


def sweep_bench(out: Path, grids: str, per_cell: str, rounds: int) -> None:
    import distributed

    from jaxbasin.cluster.backends import DaskBackend, LocalBackend
    from jaxbasin.cluster.tasks import Task, run_tasks

    base = ["sweep", "compass-walker", "--grids", grids, "--seeds", "0,1",
            "--episodes-per-cell", per_cell]
    tasks = [Task(f"t{i}", trivial, {"i": i}) for i in range(200)]
    result = {"grids": grids, "per_cell": per_cell, "rounds": []}
    for r in range(rounds):
        row = {"load_before": load()}
        row["local_wall"], row["local_cpu"] = cli(base + ["--out", str(out / f"local{r}")])
        t0 = time.perf_counter()
        with local_cluster() as lc:
            row["cluster_start"] = time.perf_counter() - t0
            row["cluster_wall"], row["client_cpu"] = cli(
                base + ["--out", str(out / f"cluster{r}"), "--scheduler", lc.scheduler_address])
            with distributed.Client(lc.scheduler_address) as c:
                row["worker_cpu"] = c.run(self_cpu)
                row["worker_peak_rss_mb"] = c.run(peak_mb)
            backend = DaskBackend(lc.scheduler_address)
            t1 = time.perf_counter()
            run_tasks(tasks, out / f"trivial-cluster{r}", backend)
            row["overhead_cluster_ms"] = (time.perf_counter() - t1) / len(tasks) * 1e3
            backend.close()
        t2 = time.perf_counter()
        run_tasks(tasks, out / f"trivial-local{r}", LocalBackend(1))
        row["overhead_local_ms"] = (time.perf_counter() - t2) / len(tasks) * 1e3
        row["load_after"] = load()
        local = json.loads((out / f"local{r}" / "sweep.json").read_text())["rows"]
        remote = json.loads((out / f"cluster{r}" / "sweep.json").read_text())["rows"]

        def strip(rows):
            return [{k: v for k, v in x.items() if k != "seconds"} for x in rows]

        row["rows_equal"] = strip(local) == strip(remote)
        result["rounds"].append(row)
        print(json.dumps(row), flush=True)
    result["rows"] = local
    (out / "bench.json").write_text(json.dumps(result, indent=1))


def table_bench(out: Path, chunks: int) -> None:
    import distributed

    from jaxbasin.cli.main import main

    t0 = time.perf_counter()
    with local_cluster() as lc:
        code = main(["transitions", "compass-walker", "--grid", "48,48,34,34", "--samples",
                     "4", "--chunks", str(chunks), "--scheduler", lc.scheduler_address,
                     "--out", str(out), "--json"])
        with distributed.Client(lc.scheduler_address) as c:
            print(json.dumps({"worker_peak_rss_mb": c.run(peak_mb),
                              "worker_cpu": c.run(self_cpu)}), flush=True)
    print(json.dumps({"client_peak_rss_mb": peak_mb(), "exit": code,
                      "wall": time.perf_counter() - t0, "load": load()}), flush=True)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("part", choices=("sweep", "table"))
    ap.add_argument("out", type=Path)
    ap.add_argument("--grids", default="6,8,10,12")
    ap.add_argument("--per-cell", default="1000")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--chunks", type=int, default=64)
    a = ap.parse_args()
    if a.part == "sweep":
        sweep_bench(a.out, a.grids, a.per_cell, a.rounds)
    else:
        table_bench(a.out, a.chunks)
