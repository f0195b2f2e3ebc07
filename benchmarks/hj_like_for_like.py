"""hj_reachability and the transition table like for like on the controlled cubic system
(issue 25, item 4; benchmarks/RESULTS.md, "Transition tables", "like for like").

    python benchmarks/hj_like_for_like.py run --hj-python /tmp/hjvenv/bin/python
        [--grids 80,201] [--rounds 2] [--once 201] [--hj-jobs "10;20;40"] [--holds 40,1]
        [--edges 201] [--out docs/results/hj_like_for_like.json] [--key interleaved]
    python benchmarks/hj_like_for_like.py sweep --configs 402:4:1,402:4:1:16,...
        [--points 402,201] [--out FILE] [--key sweep]
    python benchmarks/hj_like_for_like.py floor [--points 402] [--substeps 4,16,64]

The question of thesis §5.1.1 (x1' = -x1³ + a² x1 + u, |u| <= 0.5, x2' = -x2, a = 1, goal
square |x - (a, 0)|_inf < 0.15, sink square around (-a, 0)), asked of both tools the same way:

- the same grid: the table's n × n cells over [-2, 2]² and hj's n × n nodes at those cells'
  centres (spacing 4/n; hj's domain is [-2 + 2/n, 2 - 2/n]², extrapolated beyond);
- the same horizon: T = 10 time units, for hj the solve to t = -T; for the table
  H = ceil(T / (hold · dt)) steps (dt = 0.25, the decision interval: with hold = 1, H = 40
  decisions is exactly T; with hold = h a step lasts 1..h decisions, so H steps bound the time
  by H·h·dt only from above) and the fixed point (no time limit: ``basins(horizon=None)``).
  The closed form has no time limit, and it is also the T = 10 reference: the slowest point of
  the window needs t* = 6.70 < 10 (``slowest_time``: max push from x1 = -2 to the goal edge,
  ``max_push_time``; |x2| < r is reached by ln(2/0.15) = 2.59), so at T = 10 the time limit
  removes no point of the basin. hj is also solved to T = 20 to show its own fixed point;
- the same points: every tool is read on the same rasters (cell centres of M × M cells over
  [-2, 2]², ``--points``; M = 2n is run C's raster, M = n hj's own nodes) and scored there
  against ``jaxbasin.systems.cubic.dynamics.controlled_basin``. hj: the sign of its value
  interpolated bilinearly (``hj.Grid.interpolate``, points clipped into its domain); the
  table: its cell read-out (a point gets its cell's verdict) and its point read-out (the first
  decision simulated from the point itself), each optimistic and pessimistic;
- timed in fresh processes, alternating hj and table solves (``run``), compile separately:
  hj is first solved to t = -0.001 with the same shapes (compiles, a few steps) and then timed;
  the table is built twice in one process (the second build is warm; compile = first - second).

hj_reachability is not a dependency: ``--hj-python`` is an interpreter with it (0.7.0 here);
its worker imports no jaxbasin (same jax as the project's here: 0.10.2). ``sweep`` builds
tables only (what the table needs to match hj: grid n, K, hold and the task's RK4 substeps,
``n:K:hold[:substeps]``), scored on the rasters of ``--points``. ``floor`` counts the raster
points outside the closed-form basin that the decision task itself reaches under the max
push, because it tests the terminal sets only every interval / substeps (a floor under every
table of that task). Each command stores its rows under ``--key`` in ``--out`` with the
command line and the load average before and after every solve.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

A, UMAX, R, HALF = 1.0, 0.5, 0.15, 2.0
DT = 0.25  # the table's decision interval (CubicLinear.interval)
ROOT = Path(__file__).resolve().parents[1]


def centres(m: int) -> np.ndarray:
    """Cell centres (m,) of m equal cells on [-2, 2]."""
    return -HALF + 2 * HALF / m * (np.arange(m) + 0.5)


def raster_points(m: int) -> np.ndarray:
    """(m², 2) points of the m × m centre raster, x1 major (C order of (m, m))."""
    c = centres(m)
    return np.stack(np.meshgrid(c, c, indexing="ij"), -1).reshape(-1, 2)


def loadavg() -> str:
    try:
        return Path("/proc/loadavg").read_text().strip()
    except OSError:
        return "?"


# --------------------------------------------------------------------------- hj worker
def hj_worker(args) -> dict:
    """One hj solve (its own process, hj's interpreter): value at t = -T for every T of
    ``--horizons`` on n × n nodes at the cell centres, and its sign on the rasters."""
    import hj_reachability as hj
    import jax
    import jax.numpy as jnp

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from transitions_hj import Cubic  # the same hj model as run H (needs hj_reachability)

    n = args.n
    h = 2 * HALF / n
    # "centres": the nodes at the table's cell centres; "edges": run H's layout, n nodes
    # from -2 to 2 (spacing 4/(n - 1)), scored on those nodes ("T.._edgenodes")
    lo, hi = (-HALF + h / 2, HALF - h / 2) if args.layout == "centres" else (-HALF, HALF)
    grid = hj.Grid.from_lattice_parameters_and_boundary_conditions(
        hj.sets.Box(np.array([lo, lo]), np.array([hi, hi])), (n, n))
    x = grid.states
    goal = jnp.maximum(jnp.abs(x[..., 0] - A), jnp.abs(x[..., 1])) - R  # < 0 inside
    sink = R - jnp.maximum(jnp.abs(x[..., 0] + A), jnp.abs(x[..., 1]))  # > 0 inside

    def post(t, v):
        return jnp.minimum(jnp.maximum(v, -goal), -sink)

    settings = hj.SolverSettings.with_accuracy(args.accuracy, value_postprocessor=post)
    horizons = [float(v) for v in args.horizons.split(",")]
    times = np.array([0.0] + [-t for t in horizons])
    t0 = time.perf_counter()  # same shapes, t = -0.001: compiles, then a few steps
    hj.solve(settings, Cubic(), grid, times * (1e-3 / horizons[-1]), -goal,
             progress_bar=False).block_until_ready()
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    vs = hj.solve(settings, Cubic(), grid, times, -goal, progress_bar=False)
    vs.block_until_ready()
    solve_s = time.perf_counter() - t0
    interp = jax.jit(jax.vmap(grid.interpolate, in_axes=(None, 0)))
    out = {"tool": "hj_reachability", "version": getattr(hj, "__version__", "?"),
           "jax": jax.__version__, "accuracy": args.accuracy, "n": n,
           "layout": args.layout, "nodes": f"{n}x{n} at the centres of {n}x{n} cells on "
           "[-2, 2]^2" if args.layout == "centres" else f"{n}x{n} from -2 to 2",
           "compile_s": first, "solve_s": solve_s, "horizons": horizons,
           "load_before": args.load_before, "load_after": loadavg()}
    arrays = {}
    for i, t in enumerate(horizons):
        v = vs[i + 1]
        arrays[f"T{t:g}_{'nodes' if args.layout == 'centres' else 'edgenodes'}"] = (
            np.asarray(v) > 0)
        for m in args.points:
            pts = np.clip(raster_points(m), lo, hi)  # beyond the outer nodes: the edge value
            arrays[f"T{t:g}_raster{m}"] = np.asarray(interp(v, jnp.asarray(pts))) > 0
    np.savez_compressed(args.arrays, **arrays)
    return out


# ------------------------------------------------------------------------ table worker
def table_worker(args) -> dict:
    """Build the cubic table on n × n cells (twice: cold, then warm), query both basins at
    the fixed point and at H = ceil(T / (hold·dt)) steps for each T, and read them on the
    rasters by cells and by points."""
    from jaxbasin.basins.basin import cells_at
    from jaxbasin.systems.cubic.problem import cubic_setup
    from jaxbasin.tasks import HybridTask
    from jaxbasin.transitions import GridCells, basins, build_table, point_basins, point_keys
    from jaxbasin.transitions.reach import ReverseIndex

    n, k, hold = args.n, args.samples, args.hold
    setup = cubic_setup(passive=False, counts=(n, n))
    task = setup.task
    if args.substeps is not None:  # the terminal sets are tested every interval / substeps
        task = HybridTask(dataclasses.replace(task.system, substeps=args.substeps), task.grid,
                          task.sampler)
    if abs(float(task.system.interval) - DT) > 1e-12:
        raise ValueError(f"the cubic's decision interval is {task.system.interval}, not {DT}")
    cells = GridCells(task)
    builds = []
    for _ in range(args.repeat):
        table = build_table(task, samples=k, hold=hold)
        builds.append(table.seconds)
    t0 = time.perf_counter()
    graph = ReverseIndex(table)
    index_s = time.perf_counter() - t0
    horizons = {"fixed": None}
    for t in (float(v) for v in args.horizons.split(",")):
        horizons[f"T{t:g}"] = math.ceil(t / (hold * DT) - 1e-9)
    out = {"tool": "table", "n": n, "samples": k, "hold": hold,
           "substeps": int(task.system.substeps),
           "build_s": builds, "compile_s": builds[0] - builds[-1] if len(builds) > 1 else None,
           "index_s": index_s, "stored_successors": int(table.keys.size),
           "bytes_csr": table.nbytes, "horizon_steps": horizons, "query_s": {},
           "point_keys_s": {}, "fixed_point_steps": None,
           "load_before": args.load_before}
    arrays = {}
    per_raster = {}
    for m in args.points:
        pts = raster_points(m)
        pk = []
        for _ in range(2 if m == args.points[0] and args.repeat > 1 else 1):  # cold, warm
            t0 = time.perf_counter()
            keys = point_keys(task, cells, pts, hold)
            pk.append(time.perf_counter() - t0)
        out["point_keys_s"][str(m)] = pk
        per_raster[m] = (keys, cells_at(task, pts))
    for name, hz in horizons.items():
        b = basins(table, horizon=hz, graph=graph)
        out["query_s"][name] = b.seconds
        if hz is None:
            out["fixed_point_steps"] = list(b.steps)
        for m, (keys, pc) in per_raster.items():
            pb = point_basins(table, keys, horizon=None if hz is None else max(hz, 1),
                              point_cells=pc, graph=graph)
            arrays[f"{name}_raster{m}_cell_optimistic"] = b.optimistic[pc]
            arrays[f"{name}_raster{m}_cell_pessimistic"] = b.pessimistic[pc]
            arrays[f"{name}_raster{m}_point_optimistic"] = pb.optimistic
            arrays[f"{name}_raster{m}_point_pessimistic"] = pb.pessimistic
    out["load_after"] = loadavg()
    np.savez_compressed(args.arrays, **arrays)
    return out


# ------------------------------------------------------------------------------ scoring
def reference(m: int) -> np.ndarray:
    """The closed-form basin (m²,) bool on the m × m centre raster (no time limit)."""
    sys.path.insert(0, str(ROOT))
    from jaxbasin.systems.cubic.dynamics import controlled_basin

    p = raster_points(m)
    return controlled_basin(A, UMAX, R, p[:, 0], p[:, 1])


def slowest_time() -> dict:
    """The longest optimal time to the goal over the window (closed form, ``max_push_time``):
    from x1 <= a - r the max push reaches a - r soonest (comparison theorem), from x1 >= a + r
    the least input reaches a + r soonest, and |x2| < r needs ln(|x2| / r); x1 = ±2 are the
    slowest starts. Where this is below T the T-limited basin equals the unlimited one."""
    from scipy.integrate import quad, solve_ivp

    from jaxbasin.systems.cubic.dynamics import max_push_time

    left = float(max_push_time(A, UMAX, -HALF, A - R))
    right = quad(lambda x: 1.0 / abs(-x**3 + A * A * x - UMAX), A + R, HALF)[0]
    # the same time by simulating the max push (float64 scipy, shares nothing with the above)
    hit = lambda t, x: x[0] - (A - R)  # noqa: E731
    hit.terminal = True
    sim = solve_ivp(lambda t, x: [-x[0]**3 + A * A * x[0] + UMAX], (0, 50), [-HALF],
                    events=hit, rtol=1e-10, atol=1e-12).t_events[0][0]
    return {"max_push_from_-2": left, "max_push_from_-2_simulated": float(sim),
            "min_push_from_2": right,
            "x2_entry_from_2": math.log(HALF / R), "t_star": max(left, right,
                                                                 math.log(HALF / R))}


def scores(mask: np.ndarray, ref: np.ndarray) -> dict:
    mask, ref = np.asarray(mask, bool), np.asarray(ref, bool)
    inter = int((mask & ref).sum())
    return {"precision": inter / max(int(mask.sum()), 1), "recall": inter / int(ref.sum()),
            "false_in": int((mask & ~ref).sum()), "missed": int((ref & ~mask).sum()),
            "points": int(mask.size)}


def spawn(python: str, argv: list[str], timeout: float) -> tuple[dict, dict]:
    """Run a worker in a fresh process; its JSON result and its arrays."""
    with tempfile.TemporaryDirectory() as tmp:
        arrays = os.path.join(tmp, "a.npz")
        cmd = [python, str(Path(__file__).resolve()), *argv, "--arrays", arrays,
               "--load-before", loadavg()]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                              cwd=str(ROOT), env={**os.environ, "PYTHONPATH": str(ROOT)})
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stderr[-4000:]}")
        row = json.loads(proc.stdout.strip().splitlines()[-1])
        row["process_wall_s"] = wall
        with np.load(arrays) as z:
            return row, {key: z[key] for key in z.files}


def edge_reference(n: int) -> np.ndarray:
    """The closed-form basin (n²,) on run H's nodes, n from -2 to 2 per axis."""
    from jaxbasin.systems.cubic.dynamics import controlled_basin

    c = np.linspace(-HALF, HALF, n)
    p = np.stack(np.meshgrid(c, c, indexing="ij"), -1).reshape(-1, 2)
    return controlled_basin(A, UMAX, R, p[:, 0], p[:, 1])


def score_row(row: dict, arrays: dict, refs: dict) -> dict:
    row["scores"] = {}
    for key, mask in arrays.items():
        if key.endswith("_edgenodes"):
            row["scores"][key] = scores(mask.reshape(-1), edge_reference(row["n"]))
            continue
        if key.endswith("_nodes"):
            m = row["n"]
            mask = mask.reshape(-1)
            label = key.replace("_nodes", f"_raster{m}")
        else:
            m = int(key.split("_raster")[1].split("_")[0])
            label = key
        row["scores"][label] = scores(mask, refs[m])
    return row


# ---------------------------------------------------------------------------- drivers
def hj_argv(n, args, horizons, layout="centres"):
    return ["hj-worker", "--n", str(n), "--accuracy", args.accuracy, "--horizons", horizons,
            "--layout", layout,
            "--points", ",".join(str(m) for m in points_for(n, args))]


def table_argv(n, k, hold, args, repeat):
    return ["table-worker", "--n", str(n), "--samples", str(k), "--hold", str(hold),
            "--horizons", "10", "--repeat", str(repeat),
            "--points", ",".join(str(m) for m in points_for(n, args))]


def points_for(n, args):
    extra = [int(v) for v in args.points.split(",") if v] if args.points else []
    return list(dict.fromkeys([2 * n, n, *extra]))


def run(args):
    grids = [int(v) for v in args.grids.split(",")]
    refs = {}
    rows = []
    for r in range(args.rounds):
        for n in grids:
            if r >= 1 and n in args.once:
                continue
            for m in points_for(n, args):
                refs.setdefault(m, reference(m))
            jobs = [(f"hj-T{hz}", args.hj_python, hj_argv(n, args, hz))
                    for hz in args.hj_jobs.split(";")]
            jobs += [(f"table-hold{hold}", sys.executable, table_argv(n, args.samples, hold, args,
                                                          args.repeat))
                     for hold in (int(v) for v in args.holds.split(","))]
            if r == 0 and n in args.edges:  # once: run H's node layout, for continuity
                jobs.append((f"hj-edges-T{args.hj_jobs.split(';')[0]}", args.hj_python,
                             hj_argv(n, args, args.hj_jobs.split(";")[0], "edges")))
            if r % 2 == 1:
                jobs.reverse()
            for job, python, argv in jobs:
                row, arrays = spawn(python, argv, args.timeout)
                row.update(round=r, job=job, order=[j[0] for j in jobs])
                rows.append(score_row(row, arrays, refs))
                print(json.dumps(summary(rows[-1])), flush=True)
    return rows


def sweep(args):
    refs = {}
    rows = []
    for spec in args.configs.split(","):
        n, k, hold, *sub = (int(v) for v in spec.split(":"))
        pts = [int(v) for v in args.points.split(",")]
        for m in pts:
            refs.setdefault(m, reference(m))
        argv = ["table-worker", "--n", str(n), "--samples", str(k), "--hold", str(hold),
                "--horizons", "10", "--repeat", "1", *(["--substeps", str(sub[0])] if sub else []),
                "--points", ",".join(str(m) for m in pts)]
        row, arrays = spawn(sys.executable, argv, args.timeout)
        rows.append(score_row(row, arrays, refs))
        print(json.dumps(summary(rows[-1])), flush=True)
    return rows


def floor(args):
    """The task's own error against the closed form, whatever the table: points of the M × M
    raster outside the closed-form basin that the constant max push reaches the goal from in
    the decision task (terminal sets tested every interval / substeps; a path inside the sink
    for less than one test interval is not stopped), for each number of substeps."""
    import jax
    import jax.numpy as jnp

    from jaxbasin.core.system import GOAL, RUNNING
    from jaxbasin.systems.cubic.dynamics import max_push_time
    from jaxbasin.systems.cubic.problem import cubic_setup
    from jaxbasin.tasks import HybridTask

    m = int(args.points)
    pts, ref = raster_points(m), reference(m)
    base = cubic_setup(passive=False, counts=(40, 40)).task
    top = int(np.argmax(np.asarray(base.system.controls)))
    rows = []
    for sub in (int(v) for v in args.substeps.split(",")):
        task = HybridTask(dataclasses.replace(base.system, substeps=sub), base.grid,
                          base.sampler)

        @jax.jit
        def final_status(p, task=task):
            def body(st, _):
                run = jax.vmap(task.status)(st) == RUNNING
                nxt = jax.vmap(lambda x: task.step(x, top))(st)
                return jax.tree.map(lambda a, b: jnp.where(
                    run.reshape((-1,) + (1,) * (a.ndim - 1)), a, b), nxt, st), None

            st, _ = jax.lax.scan(body, jax.vmap(task.at)(p), None, length=40)
            return jax.vmap(task.status)(st)

        goal = np.asarray(final_status(jnp.asarray(pts, jnp.float32))) == GOAL
        bad = pts[goal & ~ref]
        margin = (max_push_time(A, UMAX, bad[:, 0], -A + R)
                  - np.log(np.abs(bad[:, 1]) / R)) if len(bad) else np.zeros(0)
        rows.append({"substeps": sub, "test_interval": DT / sub, "raster": m,
                     "max_push_goal_outside_reference": int(len(bad)),
                     "basin_points": int(ref.sum()),
                     "margin_max": float(margin.max()) if len(bad) else None})
        print(json.dumps(rows[-1]), flush=True)
    return rows


def summary(row):
    keep = {k: row[k] for k in ("tool", "n", "samples", "hold", "accuracy", "compile_s",
                                "solve_s", "build_s", "query_s", "load_before", "load_after",
                                "process_wall_s", "substeps") if k in row}
    keep["scores"] = {k: (round(v["precision"], 5), round(v["recall"], 5))
                      for k, v in row["scores"].items()}
    return keep


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name in ("hj-worker", "table-worker"):
        w = sub.add_parser(name)
        w.add_argument("--n", type=int, required=True)
        w.add_argument("--accuracy", default="low")
        w.add_argument("--layout", choices=("centres", "edges"), default="centres")
        w.add_argument("--horizons", default="10")
        w.add_argument("--samples", type=int, default=4)
        w.add_argument("--hold", type=int, default=40)
        w.add_argument("--substeps", type=int, default=None)
        w.add_argument("--repeat", type=int, default=2)
        w.add_argument("--points", required=True)
        w.add_argument("--arrays", required=True)
        w.add_argument("--load-before", default="?")
    p = sub.add_parser("run")
    p.add_argument("--hj-python", required=True)
    p.add_argument("--grids", default="80,201")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--once", default="", help="grids run in the first round only")
    p.add_argument("--edges", default="", help="grids where hj also runs once on run H's "
                   "node layout (n nodes from -2 to 2)")
    p.add_argument("--accuracy", default="low")
    p.add_argument("--hj-jobs", default="10;20;40", help="one hj process per horizon list "
                   "(';'-separated; each list solved once, timed to its largest T)")
    p.add_argument("--samples", type=int, default=4)
    p.add_argument("--holds", default="40,1", help="one table per hold (1: H = T/dt "
                   "decisions, exactly the horizon T)")
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--points", default="", help="extra rasters M (M x M centres) to score on")
    p.add_argument("--timeout", type=float, default=1800)
    p.add_argument("--key", default="interleaved", help="the run's key in OUT "
                   "(other keys are kept)")
    p.add_argument("--out", default="docs/results/hj_like_for_like.json")
    f = sub.add_parser("floor")
    f.add_argument("--points", default="402")
    f.add_argument("--substeps", default="4,16,64")
    f.add_argument("--out", required=True)
    f.add_argument("--key", default="floor")
    s = sub.add_parser("sweep")
    s.add_argument("--configs", required=True, help="n:K:hold[:substeps],...")
    s.add_argument("--points", default="402,201")
    s.add_argument("--timeout", type=float, default=1800)
    s.add_argument("--key", default="sweep", help="the run's key in OUT "
                   "(other keys are kept)")
    s.add_argument("--out", required=True)
    args = ap.parse_args()
    if args.cmd in ("hj-worker", "table-worker"):
        args.points = [int(v) for v in args.points.split(",")]
        row = (hj_worker if args.cmd == "hj-worker" else table_worker)(args)
        print(json.dumps(row), flush=True)
        return
    if args.cmd == "run":
        args.once = {int(v) for v in args.once.split(",") if v}
        args.edges = {int(v) for v in args.edges.split(",") if v}
    t0 = time.perf_counter()
    load0 = loadavg()
    rows = {"run": run, "sweep": sweep, "floor": floor}[args.cmd](args)
    result = {"command": " ".join(["python", "benchmarks/hj_like_for_like.py", *sys.argv[1:]]),
              "date_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
              "load_start": load0, "load_end": loadavg(), "cores": os.cpu_count(),
              "wall_s": time.perf_counter() - t0, "slowest_optimal_time": slowest_time(),
              "rows": rows}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    runs = json.loads(out.read_text())["runs"] if out.exists() else {}
    runs[args.key] = result  # one file for all runs, each under its key with its command
    out.write_text(json.dumps({"about": __doc__.split("\n\n")[0], "runs": runs}, indent=1)
                   + "\n")
    print(f"{out} [{args.key}]")


if __name__ == "__main__":
    main()
