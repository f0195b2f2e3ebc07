"""``jaxbasin transitions`` and ``jaxbasin basin``: learn the causal dynamics once, answer
any goal from the stored table (thesis §7.2; docs/transitions.md).

    jaxbasin transitions SYSTEM [--grid N1,N2,...] [--samples K] [--seed S] [--hold H]
                                [--outer-speed V] [--sequence 2,3,1,2] --out DIR [--json]
    jaxbasin basin --from DIR [--goal goal|fail|box:LO:HI,LO:HI,...] [--horizon H|none]
                   [--out OUT] [--json]

``basin`` writes ``OUT/basin.npz`` (the slice axes, e.g. ``theta`` and ``dtheta`` for the
compass walker's double-stance slice; ``mask`` = the optimistic basin, ``lower`` = the
pessimistic one, both read with each slice point's exact first decision
(``reach.point_basins``); ``mask_cells``, ``lower_cells``: the same read from the points'
cells; ``reference``) and ``OUT/basin.png`` with both boundaries. Wire both into
the main parser with ``add_transitions_parser(subparsers)``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from jaxbasin.problems.checks import positive_int, seed_int


def _horizon(text: str):
    if text.lower() == "none":
        return "none"
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer or 'none', got "
                                         f"{text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer or 'none', got {v}")
    return v


def add_transitions_parser(subparsers) -> None:
    """Register ``transitions`` and ``basin`` on an ``add_subparsers()`` object."""
    p = subparsers.add_parser("transitions", help="sample the transition table of a system "
                              "(every cell and action, K points per cell)")
    p.add_argument("system", help="a registered Q problem (cubic, compass-walker, ...)")
    p.add_argument("--grid", default=None, help="cell counts N1,N2,... or a named grid")
    p.add_argument("--samples", type=positive_int, default=8,
                   help="points per cell, K (default 8)")
    p.add_argument("--seed", type=seed_int, default=0, help="seed of the sample points")
    p.add_argument("--hold", type=positive_int, default=None,
                   help="decisions a transition may hold its action while it stays in its "
                        "cell (default: the system's; cubic 40, others 1)")
    p.add_argument("--outer-speed", type=float, default=None,
                   help="compass walker: the boundary speed cells stand for |speed| up to "
                        "this (default 4; 0: the grid's edges)")
    p.add_argument("--sequence", default="2,3,1,2",
                   help="multi-surface ball: the surfaces whose subtasks get tables (cyclic "
                        "when it ends where it starts; default 2,3,1,2)")
    p.add_argument("--out", required=True, help="folder for the table")
    p.add_argument("--json", action="store_true", help="print the settings as JSON")
    p.set_defaults(func=cmd_transitions)

    q = subparsers.add_parser("basin", help="optimistic and pessimistic basins of a goal "
                              "from a stored transition table (no simulation)")
    q.add_argument("--from", dest="source", required=True, help="a table folder")
    q.add_argument("--goal", default="goal",
                   help="goal (status GOAL, default), fail (status FAIL) or box:LO:HI,... "
                        "(cells whose centres lie in the box)")
    q.add_argument("--horizon", type=_horizon, default=None,
                   help="decisions allowed, or 'none' for the fixed point (default: the "
                        "table's; compass walker 10)")
    q.add_argument("--out", default=None, help="folder for basin.npz and basin.png "
                   "(default: the table folder)")
    q.add_argument("--json", action="store_true", help="print the summary as JSON")
    q.set_defaults(func=cmd_basin)


def cmd_transitions(args) -> int:
    from jaxbasin.problems import registry
    from jaxbasin.problems.transitions import build_problem_table, table_setup
    from jaxbasin.transitions.io import save_table
    from jaxbasin.transitions.table import bitset_nbytes, qtable_nbytes

    problem = registry.get(args.system, "q")
    if problem.name == "multi-surface-ball":
        return _transitions_ball(args)
    counts = problem.parse_grid(args.grid)
    ts = table_setup(problem.name, counts, args.outer_speed)
    table, readout = build_problem_table(ts, args.samples, args.seed, args.hold)
    hold = ts.hold if args.hold is None else args.hold
    settings = {
        "system": problem.name, "grid": ts.task.grid.describe()["shape"],
        "edges": [np.asarray(e).tolist() for e in ts.task.grid.edges],
        "samples": args.samples, "seed": args.seed, "hold": hold,
        "outer": ts.extras.get("outer"), "horizon": ts.horizon,
        "cells": table.n_cells, "actions": table.n_actions,
        "decisions": table.n_rows * table.samples, "seconds": table.seconds,
        "stored_successors": int(table.keys.size),
        "bytes_csr": table.nbytes, "bytes_bitset": bitset_nbytes(table),
        "bytes_qtable": qtable_nbytes(table.n_cells, table.n_actions),
        "reference": ts.reference_name, "labels": ts.labels,
    }
    save_table(args.out, table, settings, readout)
    if args.json:
        print(json.dumps(settings | {"edges": None}))
    else:
        print(f"{problem.name}: {table.n_cells} cells x {table.n_actions} actions x "
              f"{table.samples} samples in {table.seconds:.1f} s; "
              f"{table.keys.size} successors, {table.nbytes / 1e6:.1f} MB (Q-table "
              f"{settings['bytes_qtable'] / 1e6:.1f} MB) -> {args.out}")
    return 0


def _transitions_ball(args) -> int:
    """``transitions multi-surface-ball``: one table per subtask of ``--sequence`` in
    ``OUT/M<i>-<j>/`` (each a folder ``basin --from`` reads), their M-tables as fixed
    points in ``OUT/mtables.npz`` (keys ``M<i>-<j>``, the M engine's layout) and the
    connect verdict drawn from them in ``OUT/settings.json``. ``--grid N``: height cells
    (default 256)."""
    from jaxbasin.problems.transitions import multi_surface_tables
    from jaxbasin.systems.multi_surface_ball.connect import (
        MultiSurfaceSetup,
        connect,
        parse_sequence,
    )
    from jaxbasin.transitions.io import save_table
    from jaxbasin.transitions.reach import mtable_fixed_point
    from jaxbasin.transitions.table import bitset_nbytes

    try:
        n = 256 if args.grid is None else int(args.grid)
    except ValueError:
        raise ValueError(f"--grid for multi-surface-ball is the number of height cells, "
                         f"got {args.grid!r}") from None
    if n < 2:
        raise ValueError(f"--grid (height cells) must be >= 2, got {n}")
    try:
        seq = [int(v) for v in args.sequence.split(",")]
    except ValueError:
        raise ValueError(f"--sequence must be surfaces like 2,3,1,2, got "
                         f"{args.sequence!r}") from None
    cyclic = len(seq) > 2 and seq[0] == seq[-1]
    pairs = list(dict.fromkeys(parse_sequence(seq, cyclic)))
    ms = MultiSurfaceSetup(n_cells=n)
    t0 = time.perf_counter()
    tables = multi_surface_tables(ms, pairs, args.samples, args.seed)
    fixed = {p: mtable_fixed_point(t)[0] for p, t in tables.items()}
    seconds = time.perf_counter() - t0
    out = Path(args.out)
    subtasks = {}
    for (i, j), table in tables.items():
        name = f"M{i + 1}-{j + 1}"
        sub = {"system": "multi-surface-ball", "subtask": name, "height_cells": n,
               "samples": args.samples, "seed": args.seed, "hold": 1, "horizon": None,
               "cells": table.n_cells, "actions": table.n_actions,
               "seconds": table.seconds, "stored_successors": int(table.keys.size),
               "bytes_csr": table.nbytes, "bytes_bitset": bitset_nbytes(table),
               "bytes_mtable": int(fixed[(i, j)].nbytes), "setup": ms.as_dict()}
        save_table(out / name, table, sub)
        subtasks[name] = sub
    np.savez(out / "mtables.npz", **{f"M{i + 1}-{j + 1}": m for (i, j), m in fixed.items()})
    verdict = connect(ms, pairs, fixed, cyclic=cyclic)
    settings = {"system": "multi-surface-ball", "sequence": seq, "cyclic": cyclic,
                "samples": args.samples, "seed": args.seed, "height_cells": n,
                "seconds": seconds, "verdict": verdict["verdict"],
                "method": verdict["method"], "reason": verdict["reason"],
                "connect": verdict["subtasks"], "subtasks": subtasks}
    out.mkdir(parents=True, exist_ok=True)
    (out / "settings.json").write_text(json.dumps(settings, indent=2))
    if args.json:
        print(json.dumps({k: v for k, v in settings.items() if k != "subtasks"}))
    else:
        print(f"multi-surface-ball: {len(tables)} subtask tables ({n} height cells, "
              f"{args.samples} samples) in {seconds:.1f} s; connect {verdict['verdict']} "
              f"({verdict['method']}) -> {out}")
    return 0


def parse_goal(text: str, n_cells: int, centres):
    """A ``Goal`` from ``--goal`` text (see ``add_transitions_parser``)."""
    from jaxbasin.core.system import FAIL, GOAL
    from jaxbasin.transitions.reach import Goal

    if text == "goal":
        return Goal((None), (GOAL,), name="goal")
    if text == "fail":
        return Goal(None, (FAIL,), name="fail")
    if text.startswith("box:"):
        if centres is None:
            raise ValueError("--goal box: needs the table's cell centres (readout.npz)")
        parts = text[4:].split(",")
        try:
            lims = [tuple(float(v) for v in p.split(":")) for p in parts]
        except ValueError:
            lims = []
        if len(lims) != centres.shape[1] or any(len(lh) != 2 or lh[0] > lh[1] for lh in lims):
            raise ValueError(f"--goal box: needs {centres.shape[1]} ranges LO:HI with LO <= HI "
                             f"separated by commas, got {text!r}")
        inside = np.ones(n_cells, bool)
        for i, (lo, hi) in enumerate(lims):
            inside &= (centres[:, i] >= lo) & (centres[:, i] <= hi)
        if not inside.any():
            raise ValueError(f"--goal {text}: no cell centre lies in the box")
        return Goal(inside, (), name=text)
    raise ValueError(f"--goal must be goal, fail or box:LO:HI,..., got {text!r}")


def cmd_basin(args) -> int:
    from jaxbasin.basins.basin import compare_masks
    from jaxbasin.transitions.io import load_table
    from jaxbasin.transitions.reach import basins, point_basins

    t0 = time.perf_counter()
    table, settings, readout, graph = load_table(args.source)
    loaded = time.perf_counter() - t0
    goal = parse_goal(args.goal, table.n_cells,
                      None if readout is None else readout.get("cell_centres"))
    horizon = {None: settings.get("horizon"), "none": None}.get(args.horizon, args.horizon)
    res = basins(table, goal, horizon, graph=graph)
    points = None
    if readout is not None and "point_keys" in readout and horizon != 0:
        points = point_basins(table, readout["point_keys"], goal, horizon,
                              readout.get("slice_cells"), graph=graph)
    summary = {"from": str(args.source), "goal": goal.name, "horizon": horizon,
               "load_seconds": loaded, "query_seconds": res.seconds,
               "optimistic_cells": int(res.optimistic.sum()),
               "pessimistic_cells": int(res.pessimistic.sum()), "gap_cells": res.gap,
               "steps": list(res.steps)}
    out = Path(args.out or args.source)
    if readout is not None and "slice_cells" in readout:
        axes = readout["axes"]
        shape = tuple(len(v) for v in axes.values())
        cell_mask = res.optimistic[readout["slice_cells"]].reshape(shape)
        cell_lower = res.pessimistic[readout["slice_cells"]].reshape(shape)
        mask, lower = cell_mask, cell_lower
        if points is not None:  # the exact first decision from each slice point
            mask, lower = (points.optimistic.reshape(shape), points.pessimistic.reshape(shape))
            summary["query_seconds"] += points.seconds
        summary["readout"] = "points" if points is not None else "cells"
        out.mkdir(parents=True, exist_ok=True)
        arrays = {**{k: np.asarray(v) for k, v in axes.items()}, "mask": mask, "lower": lower,
                  "mask_cells": cell_mask, "lower_cells": cell_lower}
        if "reference" in readout and goal.name == "goal":
            ref = np.asarray(readout["reference"], bool).reshape(shape)
            arrays["reference"] = ref
            summary["optimistic"] = compare_masks(mask, ref).as_dict()
            summary["pessimistic"] = compare_masks(lower, ref).as_dict()
            summary["cells_optimistic"] = compare_masks(cell_mask, ref).as_dict()
            summary["cells_pessimistic"] = compare_masks(cell_lower, ref).as_dict()
        np.savez(out / "basin.npz", **arrays)
        from jaxbasin.plots.transitions import plot_bracket, save

        labels = settings.get("labels") or {}
        fig = plot_bracket(arrays, list(axes), arrays.get("reference"),
                           [labels.get(k, k) for k in axes],
                           title=f"{settings.get('system', '')}: {goal.name}, horizon "
                                 f"{horizon if horizon is not None else 'fixed point'}")
        summary["figure"] = str(save(fig, out / "basin.png"))
        summary["npz"] = str(out / "basin.npz")
    if args.json:
        print(json.dumps(summary))
    else:
        line = (f"{goal.name}: optimistic {summary['optimistic_cells']} cells, pessimistic "
                f"{summary['pessimistic_cells']} (gap {res.gap}) in {res.seconds:.3f} s")
        if "optimistic" in summary:
            line += (f"; vs reference: optimistic recall {summary['optimistic']['recall']:.3f}"
                     f", pessimistic precision {summary['pessimistic']['precision']:.3f} "
                     f"covering {summary['pessimistic']['recall']:.3f}")
        print(line, file=sys.stdout)
    return 0
