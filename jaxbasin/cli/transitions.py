"""``jaxbasin transitions`` and ``jaxbasin basin``: learn the causal dynamics once, answer
any goal from the stored table (thesis §7.2; docs/transitions.md).

    jaxbasin transitions SYSTEM [--samples K] [--seed S] --out DIR [--json] [the plan's
                                options: e.g. --grid N1,N2,..., --hold H]
    jaxbasin basin --from DIR [--goal goal|fail|box:LO:HI,LO:HI,...] [--horizon H|none]
                   [--out OUT] [--json]

``transitions`` offers every problem with a transitions plan (``Problem.transitions``): a
grid table (``jaxbasin.problems.transitions.TablePlan``) or a system's own kind (e.g. the
multi-surface ball's subtask tables). ``basin`` reads any saved table, with what it needs
from the table's ``settings.json`` (``horizon``, ``labels``, ``system``), and writes
``OUT/basin.npz`` (the slice axes, e.g. ``theta`` and ``dtheta`` for the compass walker's
double-stance slice; ``mask`` = the optimistic basin, ``lower`` = the pessimistic one, both
read with each slice point's exact first decision (``reach.point_basins``); ``mask_cells``,
``lower_cells``: the same read from the points' cells; ``reference``) and
``OUT/basin.png`` with both boundaries. Wire both into the main parser with
``add_transitions_parser(subparsers)``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from jaxbasin.cli.plans import add_plan_command
from jaxbasin.problems.checks import positive_int, seed_int
from jaxbasin.problems.problem import Option

#: The options every transitions plan gets before its own.
COMMON_OPTIONS = (
    Option(("--samples",), {"type": positive_int, "default": 8,
                            "help": "points per cell, K (default 8)"}),
    Option(("--seed",), {"type": seed_int, "default": 0, "help": "seed of the sample points"}),
    Option(("--out",), {"required": True, "help": "folder for the table"}),
    Option(("--json",), {"action": "store_true", "help": "print the settings as JSON"}),
)


def basin_horizon(text: str):
    """`--horizon`: a non-negative integer, or "none" (the fixed point)."""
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
    """Register ``transitions`` (one sub-command per problem with a transitions plan) and
    ``basin`` on an ``add_subparsers()`` object."""
    add_plan_command(subparsers, "transitions", "sample the transition table of a system "
                     "(every cell and action, K points per cell)", common=COMMON_OPTIONS)

    q = subparsers.add_parser("basin", help="optimistic and pessimistic basins of a goal "
                              "from a stored transition table (no simulation)")
    q.add_argument("--from", dest="source", required=True, help="a table folder")
    q.add_argument("--goal", default="goal",
                   help="goal (status GOAL, default), fail (status FAIL) or box:LO:HI,... "
                        "(cells whose centres lie in the box)")
    q.add_argument("--horizon", type=basin_horizon, default=None,
                   help="decisions allowed, or 'none' for the fixed point (default: the "
                        "table's settings, its horizon)")
    q.add_argument("--out", default=None, help="folder for basin.npz and basin.png "
                   "(default: the table folder)")
    q.add_argument("--json", action="store_true", help="print the summary as JSON")
    q.set_defaults(func=cmd_basin)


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
        from jaxbasin.plots.transitions import plot_bracket, save_figure_to

        labels = settings.get("labels") or {}
        fig = plot_bracket(arrays, list(axes), arrays.get("reference"),
                           [labels.get(k, k) for k in axes],
                           title=f"{settings.get('system', '')}: {goal.name}, horizon "
                                 f"{horizon if horizon is not None else 'fixed point'}",
                           grid_cells={"mask": summary["optimistic_cells"],
                                       "lower": summary["pessimistic_cells"],
                                       "total": int(table.n_cells)})
        summary["figure"] = str(save_figure_to(fig, out / "basin.png"))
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
