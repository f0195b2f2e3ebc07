"""``jaxbasin sweep SYSTEM``: learn on several grids (the problem's ``SweepPlan``) and report
the agreement with the reference against cell size (thesis §7.2, first open question)."""

from __future__ import annotations

from jaxbasin.cli.plans import add_options
from jaxbasin.core.jsonio import dumps, write_json
from jaxbasin.problems import registry
from jaxbasin.problems.checks import (
    INT32_MAX,
    MIN_ROUNDS,
    check_learn_size,
    learn_footprint,
    positive_int,
    prepare_out,
    seed_int,
    warn,
)
from jaxbasin.problems.distribute import backend_of, close_backend, cluster_options


def parse_seeds(text: str) -> tuple[int, ...]:
    """``--seeds``: distinct integers in [0, 2^63) separated by commas."""
    try:
        seeds = tuple(seed_int(v) for v in text.split(","))
    except Exception:
        raise ValueError(f"--seeds must be integers in [0, 2^63) like 0,1, got {text!r}") \
            from None
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds must be distinct, got {text!r}")
    return seeds


def cmd_sweep(args) -> int:
    from jaxbasin.plots import plot_sweep
    from jaxbasin.problems.sweep import sweep, sweep_curves, sweep_plan, sweep_problem, sweep_setup

    problem = sweep_problem(args.system)
    if args.grids is None:
        grids = list(problem.sweep.grids)
    else:
        try:
            grids = [int(v) for v in args.grids.split(",")]
        except ValueError:
            raise ValueError(f"--grids must be cell counts like 12,24,48, got {args.grids!r}") \
                from None
    if min(grids) < 2:
        raise ValueError(f"--grids must be cell counts >= 2, got {args.grids!r}")
    per_cell = args.episodes_per_cell or problem.sweep.episodes_per_cell
    shown = args.grids or ",".join(map(str, grids))
    for n in sorted(set(grids), reverse=True):
        counts, episodes, _ = sweep_plan(args.system, n, per_cell)
        if problem.footprint is not None:
            footprint = learn_footprint(problem, counts, passive=False)
            check_learn_size("--grids", f"{shown} (grid {','.join(map(str, counts))})",
                             counts, footprint, 65536, what="grid")
        if episodes >= INT32_MAX - 65536:
            raise ValueError(f"--episodes-per-cell {per_cell}: grid {n} would run "
                             f"{episodes:,} episodes, more than the engine's int32 episode "
                             "ids allow (2^31)")
        batch = sweep_setup(args.system, counts).cfg.batch
        if episodes / batch < MIN_ROUNDS:
            warn(f"grid {n}: {episodes:,} episodes ({per_cell} per start cell) are "
                 f"{episodes / batch:.3g} rounds of the batch {batch:,}, fewer than "
                 f"{MIN_ROUNDS}; every slot of a round reads the tables as they were when it "
                 "started, so the basin comes out too small (raise --episodes-per-cell)")
    out = prepare_out(args.out or f"runs/sweep-{args.system}")

    def show(row):
        if not args.json:
            print(f"grid {','.join(map(str, row.grid)):>14}  seed {row.seed}  "
                  f"cells {row.cells:>10,}  "
                  f"episodes {row.episodes:>10,}  {row.seconds:7.1f} s  IoU {row.iou:.3f}  "
                  f"precision {row.precision:.3f}  recall {row.recall:.3f}", flush=True)

    seeds = parse_seeds(args.seeds) if args.seeds else (args.seed,)
    backend = backend_of(args)
    try:
        rows = sweep(args.system, grids, per_cell, on_row=show, seeds=seeds, backend=backend,
                     out=out, resume=args.resume)
        where = backend.describe()
    finally:
        close_backend(backend)
    table = {"system": args.system, "episodes_per_cell": per_cell,
             "seed": seeds[0], "seeds": list(seeds), **where,
             "rows": [r.as_dict() for r in rows]}
    write_json(out / "sweep.json", table)
    fig = plot_sweep(sweep_curves(rows), args.system)
    fig.savefig(out / "sweep.png", dpi=110)
    if args.json:
        print(dumps(table))
    else:
        print(f"wrote {out}/sweep.json and sweep.png")
    return 0


def add_sweep_parser(sub) -> None:
    """Register ``jaxbasin sweep`` on the main parser's ``add_subparsers()`` object."""
    p = sub.add_parser("sweep", help="learn on several grids: does the basin converge?")
    swept = registry.with_plan("sweep")
    p.add_argument("system", help="a problem with a sweep plan: "
                                  f"{', '.join(q.name for q in swept)}")
    p.add_argument("--grids", default=None,
                   help="cells on the first axis per run (default: the problem's: " + "; ".join(
                       f"{q.name} {','.join(map(str, q.sweep.grids))}" for q in swept) +
                        "; larger grids need more memory, checked before the first run)")
    p.add_argument("--episodes-per-cell", type=positive_int, default=None,
                   help="episodes per cell of the start region (default: the problem's: " +
                        ", ".join(f"{q.name} {q.sweep.episodes_per_cell}" for q in swept) +
                        ")")
    p.add_argument("--seed", type=seed_int, default=0,
                   help="integer in [0, 2^63), the same for every grid (default 0)")
    p.add_argument("--seeds", default=None, metavar="S1,S2",
                   help="several seeds: one row per grid and seed (instead of --seed)")
    p.add_argument("--out", help="output folder (default runs/sweep-SYSTEM): sweep.json, "
                                 "sweep.png and one task folder per row")
    add_options(p, cluster_options(1, "rows learned at once in local worker processes "
                                      "(default 1: this process, one row after another)"))
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_sweep)
