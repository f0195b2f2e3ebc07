"""Transition-table basins against references, Q-learning and M-learning (issue 13).

    python benchmarks/transitions.py [--parts cubic,walker,ball,walker-q]
                                     [--walker-samples 4,8,16,32]
                                     [--walker-grid thesis|N1,N2,N3,N4] [--out DIR]
                                     [--figures docs/figures] [--rows A.jsonl,...]

- cubic (closed-form reference): the bracket on grids 20, 40, 80 for K = 4, 16 (the gap
  plot), cell and point read-outs, and Q-learning's read-out on the 40 x 40 grid.
- walker: the compass walker (heel strike within 10 decisions) against the actuated bound
  for each K, cell read-out and exact-first-decision point read-out, out-of-range speeds
  as failures ("fail") or clipped ("clip"); Q-learning on the same grid; the basin figure.
- walker-q: Q-learning on the walker's grid (the thesis run, 5·10^6 episodes).
- walker-visited: an experiment, the walker's table with each cell's points drawn from the
  states random-action episodes from the slice visit (``walker_visited``).
- ball: the multi-surface ball (256 height cells): M-tables as fixed points of the table
  against M-learning (``learn_subtask``), and the connect verdict from both.

Prints one JSON line per measurement (also appended to OUT/rows.jsonl) and writes
OUT/gap.png, FIGURES/transitions_gap.png (from this run's rows and those of ``--rows``:
``--parts none --rows a.jsonl,b.jsonl`` only replots) and FIGURES/transitions_walker.png;
every time is measured in this run on this machine.
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path

import numpy as np

from jaxbasin.basins.basin import cells_at, compare_masks
from jaxbasin.problems.setup import run_experiment
from jaxbasin.problems.transitions import build_problem_table, table_setup, witnessed_basin
from jaxbasin.systems.cubic.problem import cubic_setup
from jaxbasin.systems.multi_surface_ball.transitions import subtask_tables
from jaxbasin.transitions import (
    GridCells,
    basins,
    build_table,
    mtable_fixed_point,
    point_basins,
    point_keys,
    qtable_nbytes,
)
from jaxbasin.transitions.table import bitset_nbytes

ROWS: list[dict] = []
OUT = Path("runs/transitions_bench")


def emit(**row):
    row["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps(row), flush=True)
    with open(OUT / "rows.jsonl", "a") as f:
        f.write(json.dumps(row) + "\n")
    ROWS.append(row)
    return row


def _scores(mask, ref):
    c = compare_masks(mask, ref)
    return {"precision": c.precision, "recall": c.recall, "iou": c.iou}


def cubic():
    rows = []
    for n in (20, 40, 80):
        setup = cubic_setup(passive=False, counts=(n, n))
        cells = GridCells(setup.task)
        ref = setup.reference.ravel()
        slice_cells = cells_at(setup.task, setup.slice_states)
        for k in (4, 16):
            table = build_table(setup.task, samples=k, hold=40)
            b = basins(table)
            t0 = time.perf_counter()
            keys = point_keys(setup.task, cells, setup.slice_states, 40)
            t_keys = time.perf_counter() - t0
            pb = point_basins(table, keys, point_cells=slice_cells)
            o, p = _scores(b.optimistic[slice_cells], ref), _scores(b.pessimistic[slice_cells],
                                                                   ref)
            po, pp = _scores(pb.optimistic, ref), _scores(pb.pessimistic, ref)
            rows.append(emit(system="cubic", grid=f"{n}x{n}", samples=k,
                             build_s=table.seconds, query_s=b.seconds,
                             point_keys_s=t_keys, point_query_s=pb.seconds,
                             optimistic_precision=o["precision"],
                             optimistic_recall=o["recall"],
                             pessimistic_precision=p["precision"],
                             pessimistic_recall=p["recall"],
                             point_optimistic=po, point_pessimistic=pp,
                             stored_successors=int(table.keys.size),
                             bytes_csr=table.nbytes, bytes_bitset=bitset_nbytes(table),
                             bytes_q=qtable_nbytes(table.n_cells, table.n_actions, 2)))
    setup = cubic_setup(passive=False, counts=(40, 40))
    t0 = time.perf_counter()
    exp = run_experiment(setup)
    emit(system="cubic", grid="40x40", method="q-learning", learn_s=exp.result.seconds,
         wall_s=time.perf_counter() - t0, episodes=setup.episodes,
         q=exp.comparison.as_dict(), verified=exp.verified_comparison.as_dict())
    return rows


def walker(samples, counts=None, figures: Path | None = None, figure_samples: int = 8):
    rows = []
    ts = table_setup("compass-walker", counts)
    ref = ts.reference.ravel()
    grid = "x".join(str(n) for n in ts.task.grid.shape)
    last = None
    for k in samples:
        table, readout = build_problem_table(ts, k)
        keys, cells = readout["point_keys"], readout["slice_cells"]
        for out in ("fail", "clip"):
            b = basins(table, horizon=ts.horizon, out_pessimistic=out)
            pb = point_basins(table, keys, horizon=ts.horizon, point_cells=cells,
                              out_pessimistic=out)
            rows.append(emit(
                system="compass-walker", grid=grid, samples=k, outer=ts.extras["outer"],
                out=out, build_s=table.seconds, query_s=b.seconds,
                point_query_s=pb.seconds, stored_successors=int(table.keys.size),
                cell_optimistic=_scores(b.optimistic[cells], ref),
                cell_pessimistic=_scores(b.pessimistic[cells], ref),
                point_optimistic=_scores(pb.optimistic, ref),
                point_pessimistic=_scores(pb.pessimistic, ref),
                bytes_csr=table.nbytes, bytes_bitset=bitset_nbytes(table),
                bytes_q=qtable_nbytes(table.n_cells, table.n_actions)))
            if out == "fail":
                t0 = time.perf_counter()
                wit = witnessed_basin(ts, table, "pessimistic", out)
                t_wit = time.perf_counter() - t0
                wit_opt = witnessed_basin(ts, table, "optimistic")
                rows.append(emit(
                    system="compass-walker", grid=grid, samples=k, witness_s=t_wit,
                    witnessed_pessimistic=_scores(wit, ref),
                    witnessed_optimistic=_scores(wit_opt, ref),
                    pessimistic_points_witnessed=float(wit[pb.pessimistic].mean())
                    if pb.pessimistic.any() else None,
                    witnessed_outside_pessimistic=int((wit & ~pb.pessimistic).sum())))
                if k == figure_samples or last is None:
                    last = (k, pb, wit)
        del table
    if figures is not None and last is not None:
        from jaxbasin.plots.transitions import plot_bracket, save_figure_to

        k, pb, wit = last
        shape = tuple(len(v) for v in ts.axes.values())
        arrays = {**ts.axes, "mask": pb.optimistic.reshape(shape),
                  "lower": pb.pessimistic.reshape(shape), "witnessed": wit.reshape(shape)}
        fig = plot_bracket(arrays, list(ts.axes), ts.reference.reshape(shape),
                           [ts.labels[a] for a in ts.axes],
                           title=f"compass walker, grid {grid}, K = {k}: heel strike within "
                                 f"{ts.horizon} decisions\n(exact first decision; reference:"
                                 f" actuated bound)")
        print(save_figure_to(fig, figures / "transitions_walker.png"))
    return rows


def _visited_points(task, episodes: int, horizon: int, seed: int = 7):
    """States (E·H, n) float32 before each decision of ``episodes`` random-action episodes
    from the task's start distribution (the slice), and whether each was still running."""
    import jax
    import jax.numpy as jnp

    from jaxbasin.learn.rng import stream_uniform

    e = jnp.arange(episodes)
    u0 = stream_uniform(jnp.uint32(seed), e[:, None], jnp.arange(task.n_uniforms)[None])
    ua = stream_uniform(jnp.uint32(seed + 1), e[:, None], jnp.arange(horizon)[None])
    acts = jnp.minimum((ua * task.n_actions).astype(jnp.int32), task.n_actions - 1)

    @jax.jit
    def run(u0, acts):
        st = jax.vmap(task.start)(u0)

        def body(st, a):
            running = jax.vmap(task.status)(st) == 0
            nxt = jax.vmap(task.step)(st, a)
            return nxt, (st.x, running)

        _, (xs, running) = jax.lax.scan(body, st, acts.T)
        return xs, running

    xs, running = (np.asarray(v) for v in run(u0, acts))
    return xs.reshape(-1, xs.shape[-1])[running.ravel()]


def walker_visited(samples, episodes: int = 1 << 18):
    """Experiment: the walker's table with each cell's K points drawn from the states that
    random-action episodes from the slice visit in it (cells never visited: uniform in the
    box as usual), instead of uniformly in the 4-D box."""
    from jaxbasin.transitions.table import compress, point_keys

    ts = table_setup("compass-walker")
    task, ref = ts.task, ts.reference.ravel()
    t0 = time.perf_counter()
    pts = _visited_points(task, episodes, ts.horizon)
    cells = cells_at(task, pts)
    t_visit = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    for k in samples:
        t0 = time.perf_counter()
        order = np.lexsort((rng.random(len(cells)), cells))
        c_sorted = cells[order]
        counts = np.bincount(cells, minlength=task.n_cells)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        seen = counts > 0
        j = np.arange(k)[None, :]
        idx = starts[seen, None] + j % counts[seen, None]
        bank = np.empty((task.n_cells, k, pts.shape[1]), np.float32)
        bank[seen] = pts[order][idx]
        assert (c_sorted[idx] == np.flatnonzero(seen)[:, None]).all()
        if (~seen).any():  # the usual uniform points in the box
            import jax
            import jax.numpy as jnp

            from jaxbasin.learn.rng import stream_uniform
            ids = np.flatnonzero(~seen)
            u = np.asarray(stream_uniform(jnp.uint32(0), jnp.asarray(ids)[:, None],
                                          jnp.arange(k * 4)[None])).reshape(len(ids), k, 4)
            box = jax.jit(jax.vmap(jax.vmap(lambda c, v: ts.cells.state(c, v).x,
                                            in_axes=(None, 0))))
            bank[~seen] = np.asarray(box(jnp.asarray(ids, jnp.int32), jnp.asarray(u)))
        raw = point_keys(task, ts.cells, bank.reshape(-1, pts.shape[1]), 1, chunk=1 << 16)
        raw = raw.reshape(task.n_cells, k, task.n_actions).transpose(0, 2, 1)
        n_goal = int(getattr(task, "n_goal", 1)) if hasattr(task, "goal_cell") else 1
        table = compress(raw, task.n_cells, n_goal, k)
        t_build = time.perf_counter() - t0
        keys = point_keys(task, ts.cells, ts.slice_states, 1)
        slice_cells = cells_at(task, ts.slice_states)
        pb = point_basins(table, keys, horizon=ts.horizon, point_cells=slice_cells)
        b = basins(table, horizon=ts.horizon)
        wit = witnessed_basin(ts, table, "pessimistic")
        emit(system="compass-walker", sampling="visited", episodes=episodes, samples=k,
             visited_states=int(len(pts)), visited_cells=int(seen.sum()),
             visit_s=t_visit, build_s=t_build,
             cell_optimistic=_scores(b.optimistic[slice_cells], ref),
             cell_pessimistic=_scores(b.pessimistic[slice_cells], ref),
             point_optimistic=_scores(pb.optimistic, ref),
             point_pessimistic=_scores(pb.pessimistic, ref),
             witnessed_pessimistic=_scores(wit, ref),
             pessimistic_points_witnessed=float(wit[pb.pessimistic].mean())
             if pb.pessimistic.any() else None)


def walker_q(counts=None):
    from jaxbasin.systems.compass_walker.problem import walker_setup

    setup = walker_setup(**({"counts": counts} if counts else {}))
    t0 = time.perf_counter()
    exp = run_experiment(setup)
    emit(system="compass-walker", grid="x".join(str(n) for n in setup.task.grid.shape),
         method="q-learning", episodes=setup.episodes, learn_s=exp.result.seconds,
         wall_s=time.perf_counter() - t0, q=exp.comparison.as_dict(),
         verified=exp.verified_comparison.as_dict(),
         bytes_q=qtable_nbytes(setup.task.n_cells, setup.task.n_actions))


def multi_surface(k: int):
    from jaxbasin.systems.multi_surface_ball.connect import (
        MultiSurfaceSetup,
        connect,
        learn_subtask,
    )

    ms = MultiSurfaceSetup()
    pairs = [(1, 2), (2, 0), (0, 1)]
    t0 = time.perf_counter()
    tables = subtask_tables(ms, pairs, k)
    fixed = {p: mtable_fixed_point(t)[0] for p, t in tables.items()}
    t_table = time.perf_counter() - t0
    t0 = time.perf_counter()
    results = {p: learn_subtask(ms, *p) for p in pairs}
    learned = {p: np.asarray(r.m) for p, r in results.items()}
    t_learn = time.perf_counter() - t0
    for p in pairs:
        e = ms.task(*p).entry_cells()
        agree = (fixed[p][e] == learned[p][e]).all(-1).mean()
        emit(system="multi-surface-ball", subtask=f"M{p[0]+1}->{p[1]+1}", samples=k,
             cells=tables[p].n_cells, entries_equal=float(agree),
             learned_only=int((learned[p][e] & ~fixed[p][e]).any(-1).sum()),
             table_only=int((fixed[p][e] & ~learned[p][e]).any(-1).sum()),
             entry_cells=int(e.sum()), build_s=tables[p].seconds,
             learn_s=results[p].seconds, compile_s=results[p].compile_seconds,
             bytes_csr=tables[p].nbytes, bytes_m=int(learned[p].nbytes))
    v_t = connect(ms, pairs, fixed, cyclic=True)
    v_l = connect(ms, pairs, learned, cyclic=True)
    emit(system="multi-surface-ball", samples=k, table_wall_s=t_table, learn_wall_s=t_learn,
         episodes=ms.episodes,
         verdict_table=v_t["verdict"], verdict_learned=v_l["verdict"],
         heights_table=[r["min_switch_height"] for r in v_t["subtasks"]],
         heights_learned=[r["min_switch_height"] for r in v_l["subtasks"]])


def gap_figure(rows, figures: Path):
    """The gap plot from measured rows: the cubic's cell read-out per grid, and the
    compass walker's point read-out with the witnessed basin (out-of-range = failure)."""
    from jaxbasin.plots.transitions import plot_gap, save_figure_to

    cubic_rows = [r for r in rows if r.get("system") == "cubic" and "samples" in r]
    walker_rows = [{"grid": r["grid"], "samples": r["samples"],
                    "optimistic_precision": r["point_optimistic"]["precision"],
                    "pessimistic_recall": r["point_pessimistic"]["recall"],
                    "witnessed_recall": next(
                        w["witnessed_pessimistic"]["recall"] for w in rows
                        if w.get("witnessed_pessimistic") and w["samples"] == r["samples"]
                        and w.get("grid") == r["grid"])}
                   for r in rows if r.get("system") == "compass-walker"
                   and r.get("out") == "fail" and "sampling" not in r]
    panels = [(name, sel) for name, sel in (
        ("cubic (hold 40, fixed point) vs the closed form", cubic_rows),
        ("compass walker (10 decisions, exact first decision)\nvs the actuated bound",
         walker_rows)) if sel]
    if not panels:
        return
    fig = plot_gap(panels)
    print(save_figure_to(fig, OUT / "gap.png"))
    print(save_figure_to(fig, figures / "transitions_gap.png"))


def main():
    global OUT
    ap = argparse.ArgumentParser()
    ap.add_argument("--parts", default="cubic,walker,ball")
    ap.add_argument("--out", default="runs/transitions_bench")
    ap.add_argument("--figures", default="docs/figures")
    ap.add_argument("--walker-samples", default="4,8,16,32")
    ap.add_argument("--walker-grid", default=None)
    ap.add_argument("--figure-samples", type=int, default=8,
                    help="the K of the walker's basin figure (default 8, the CLI's)")
    ap.add_argument("--ball-samples", type=int, default=64)
    ap.add_argument("--rows", default="", help="rows.jsonl files of earlier runs to add to "
                    "the gap plot (comma-separated)")
    args = ap.parse_args()
    OUT = Path(args.out)
    OUT.mkdir(parents=True, exist_ok=True)
    figures = Path(args.figures)
    parts = args.parts.split(",")
    counts = None if args.walker_grid in (None, "thesis") else tuple(
        int(v) for v in args.walker_grid.split(","))
    if "cubic" in parts:
        cubic()
    if "ball" in parts:
        multi_surface(args.ball_samples)
    if "walker" in parts:
        walker([int(v) for v in args.walker_samples.split(",")], counts, figures,
               args.figure_samples)
    if "walker-q" in parts:
        walker_q(counts)
    if "walker-visited" in parts:
        walker_visited([int(v) for v in args.walker_samples.split(",")])
    rows = list(ROWS)
    for path in filter(None, args.rows.split(",")):
        rows += [json.loads(line) for line in Path(path).read_text().splitlines() if line]
    if any(r.get("system") in ("cubic", "compass-walker") and "samples" in r for r in rows):
        gap_figure(rows, figures)


if __name__ == "__main__":
    main()
