"""The multi-surface ball's command plans (thesis §6.1-6.2, Algorithms 6.1/6.2, §7.2;
docs/multi_surface_ball.md, docs/mtables.md, docs/transitions.md):

- ``jaxbasin connect multi-surface-ball --sequence 2,3,1,2 --cyclic [--restitution
  0.8,1,1.25] [--levels 3,6] [--restitution-law velocity|height] [--horizon 1]
  [--grid 256] [--h-max 10] [--episodes 16384] [--seed 0] [--transition
  integrator|closed-form] [--out runs/connect] [--json] [--no-figures]``: can a sequence of
  subtasks be executed? The verdict is "possible", "impossible" or "undecided" (with the
  reason: the answer depends on apex heights above the window [0, --h-max]; see
  ``connect.connect``). The subtasks' M-tables are learned by simulation (batched episodes,
  hybrid integrator) and cached per parameter set under ``--out`` (``connect_run``), so
  checking another sequence with the same parameters needs no new simulation.
- ``jaxbasin transitions multi-surface-ball [--grid N] [--sequence 2,3,1,2] ...``: one
  transition table per subtask of ``--sequence`` in ``OUT/M<i>-<j>/`` (each a folder
  ``jaxbasin basin --from`` reads), their M-tables as fixed points in ``OUT/mtables.npz``
  (keys ``M<i>-<j>``, the M engine's layout) and the connect verdict drawn from them in
  ``OUT/settings.json``. ``--grid N``: height cells (default 256).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from jaxbasin.problems.checks import horizon_int, positive_int, seed_int
from jaxbasin.problems.problem import CommandPlan, Option

from .flight import LAWS
from .task import TRANSITIONS

DEFAULT_OUT = "runs/connect"
#: The apex-height window [0, h_max] of the M-tables: default and largest top.
H_MAX_DEFAULT = 10.0
H_MAX_LIMIT = 1e6
#: Fewer apex-height cells than this (cells over 0.25 high on [0, 10]) get a warning.
MIN_HEIGHT_CELLS = 40
#: Height cells of ``transitions`` without ``--grid``.
TABLE_HEIGHT_CELLS = 256
#: The subtasks ``transitions`` tables by default: the thesis's cycle.
DEFAULT_SEQUENCE = "2,3,1,2"

# ---- connect ------------------------------------------------------------------------------


def parse_floats(text: str, name: str, count: int) -> tuple[float, ...]:
    """``count`` finite comma-separated numbers of option ``--name``; ValueError naming
    it."""
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"--{name} must be {count} comma-separated numbers, got "
                         f"{text!r}") from None
    if len(vals) != count:
        raise ValueError(f"--{name} must be {count} comma-separated numbers, got {text!r}")
    if not all(math.isfinite(v) for v in vals):
        raise ValueError(f"--{name} must be finite numbers, got {text!r}")
    return vals


def parse_surfaces(text: str) -> list[int]:
    """``--sequence`` as surfaces (1-based); consecutive surfaces must differ."""
    try:
        seq = [int(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"--sequence must be surfaces like 2,3,1,2, got {text!r}") from None
    same = [str(a) for a, b in zip(seq[:-1], seq[1:], strict=True) if a == b]
    if same:
        raise ValueError(f"--sequence {text}: consecutive surfaces must differ (a subtask "
                         f"switches to another surface; {same[0]},{same[0]} stays on one)")
    return seq


CONNECT_OPTIONS = (
    Option(("--sequence",), {"required": True, "help": "surfaces 1..3, e.g. 2,3,1,2"}),
    Option(("--cyclic",), {"action": "store_true",
                           "help": "the sequence repeats (it must end where it starts)"}),
    Option(("--restitution",), {"default": "0.8,1,1.25", "help": "ε of surfaces 1,2,3"}),
    Option(("--levels",), {"default": "3,6",
                           "help": "L1,L2 (apex heights unlocking shifts)"}),
    Option(("--restitution-law",), {
        "choices": LAWS, "default": "velocity",
        "help": "velocity: x'+ = -ε x'- (apex x ε², the dynamics as written); height: apex "
                "x ε (reproduces the thesis's 4.8/6.0)"}),
    Option(("--horizon",), {"type": horizon_int, "default": 1,
                            "help": "apexes a subtask may wait before it must have "
                                    "switched"}),
    Option(("--grid",), {"type": positive_int, "default": 256,
                         "help": f"apex-height cells on [0, 10] (at least 2; a warning "
                                 f"below {MIN_HEIGHT_CELLS})"}),
    Option(("--episodes",), {"type": positive_int, "default": 16384,
                             "help": "episodes per subtask"}),
    Option(("--seed",), {"type": seed_int, "default": 0,
                         "help": "integer in [0, 2^63) fixing every episode (default 0)"}),
    Option(("--transition",), {
        "choices": TRANSITIONS, "default": "integrator",
        "help": "apex-to-apex flight: hybrid integrator (default) or the closed form, "
                "closed_form (the test oracle, for quick checks)"}),
    Option(("--h-max",), {
        "type": float, "default": H_MAX_DEFAULT,
        "help": f"top of the apex-height window [0, h_max] the M-tables cover (default "
                f"{H_MAX_DEFAULT:g}; in (L2, {H_MAX_LIMIT:g}]); a verdict that depends on "
                "heights above it is reported undecided"}),
    Option(("--out",), {"default": DEFAULT_OUT,
                        "help": f"cache folder (default {DEFAULT_OUT})"}),
    Option(("--json",), {"action": "store_true", "help": "print the result as JSON"}),
    Option(("--no-figures",), {"action": "store_true",
                               "help": "skip Fig. 6.12/6.13 (switch basins) and Fig. 6.5 "
                                       "(bouncing ball)"}),
)


def setup_from_args(args):
    """The ``MultiSurfaceSetup`` of parsed ``connect`` options (ValueError on bad
    values)."""
    from .connect import MultiSurfaceSetup

    levels = parse_floats(args.levels, "levels", 2)
    h_max = getattr(args, "h_max", H_MAX_DEFAULT)
    if not (math.isfinite(h_max) and levels[1] < h_max <= H_MAX_LIMIT):
        raise ValueError(f"--h-max {h_max:g}: the window top must lie in (L2, {H_MAX_LIMIT:g}]"
                         f" = ({levels[1]:g}, {H_MAX_LIMIT:g}], above the level L2 that "
                         "unlocks the double shift")
    return MultiSurfaceSetup(
        restitutions=parse_floats(args.restitution, "restitution", 3),
        levels=levels,
        law=args.restitution_law,
        n_cells=args.grid,
        h_max=float(h_max),
        horizon=args.horizon,
        episodes=args.episodes,
        seed=args.seed,
        transition=args.transition,
    )


def check_connect_args(args) -> None:
    """Refuse degenerate or oversized settings before anything is learned; warn about
    coarse ones (ValueError naming the option)."""
    from jaxbasin.learn import bitset
    from jaxbasin.problems.checks import INT32_MAX, check_bytes, warn

    from .connect import mtable_bytes

    for name in ("horizon", "grid", "episodes"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name} must be a positive integer, got {getattr(args, name)}")
    if args.grid < 2:
        raise ValueError(f"--grid {args.grid}: one apex-height cell cannot tell heights apart;"
                         f" give at least 2 (default 256)")
    if args.grid < MIN_HEIGHT_CELLS:
        h_max = float(getattr(args, "h_max", None) or 10.0)
        warn(f"--grid {args.grid}: cells {h_max / args.grid:.3g} high, so switch heights are "
             f"read no finer than that (default 256)")
    cells = args.horizon * 3 * args.grid
    entries = cells * 5 * bitset.n_words(args.grid)
    if entries > INT32_MAX:
        raise ValueError(f"--grid {args.grid} --horizon {args.horizon}: an M-table of "
                         f"{entries:,} words, more than the engine's int32 indices allow")
    need = 2 * mtable_bytes(args.grid, args.horizon)
    check_bytes("--grid", str(args.grid), need, "learning an M-table",
                "give a smaller --grid or --horizon")
    if args.episodes > INT32_MAX // 2:
        raise ValueError(f"--episodes {args.episodes}: give fewer than 2^30 episodes")


def connect_from_args(args, log=None) -> dict:
    """``connect``'s options checked and turned into a setup, then
    ``connect_run.run_connect`` (its dict, the ``--json`` output)."""
    from .connect_run import run_connect

    check_connect_args(args)
    sequence = parse_surfaces(args.sequence)
    return run_connect(setup_from_args(args), sequence, args.cyclic, args.out,
                       figures=not args.no_figures, log=log)


def connect_report(out: dict) -> list[str]:
    """The printed report of a connect result (``connect_from_args``), one string per
    line."""
    verdict = {"possible": "possible", "impossible": "NOT possible",
               "undecided": "undecided"}[out["verdict"]]
    kind = "cycle" if out["cyclic"] else "sequence"
    lines = [f"{kind} {'→'.join(map(str, out['sequence']))}: {verdict} "
             f"({out['passes']} pass{'es' if out['passes'] != 1 else ''}, "
             f"{out['settings']['law']} restitution law, horizon "
             f"{out['settings']['horizon']}, heights [0, {out['settings']['h_max']:g}])"]
    if out["reason"]:
        lines.append(f"  why: {out['reason']}")
    for row in out["subtasks"]:
        h = row["min_switch_height"]
        h0 = row["min_switch_height_disconnected"]
        lines.append(f"  M{row['from']}->{row['to']}: min switch height "
                     f"{'-' if h is None else f'{h:.3f}'} connected, "
                     f"{'-' if h0 is None else f'{h0:.3f}'} alone; basin "
                     f"{row['basin_cells']} cells, reduced {row['reduced_basin_cells']}")
    lines.append(f"M-table: {out['mtable_bytes']:,} bytes per subtask here; "
                 f"{out['mtable_bytes_256']:,} bytes with 256 height cells "
                 f"({out['mtable_bytes_xdx_256']:,} for the thesis's 256 x 256 (x, x') "
                 f"grid); cache {out['cache_dir']}")
    if out["figures"]:
        lines.append(f"figures ({out['figure_seconds']:.1f} s): " + ", ".join(out["figures"]))
    return lines


def run_connect_command(problem, args) -> int:
    """``jaxbasin connect multi-surface-ball`` (module docstring): progress on stderr, the
    report or (``--json``) the result on stdout."""
    out = connect_from_args(args, log=None if args.json else
                            (lambda s: print(s, file=sys.stderr)))
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print("\n".join(connect_report(out)))
    return 0


CONNECT_PLAN = CommandPlan(
    run=run_connect_command, options=CONNECT_OPTIONS,
    help="check a (cyclic) sequence of subtasks with learned M-tables (Algorithms 6.1/6.2)",
    summary="M-tables of the switch subtasks, connected by Algorithms 6.1/6.2")

# ---- transitions --------------------------------------------------------------------------


def height_cells(grid: str | None) -> int:
    """``transitions --grid``: height cells, at least 2 (None: ``TABLE_HEIGHT_CELLS``)."""
    try:
        n = TABLE_HEIGHT_CELLS if grid is None else int(grid)
    except ValueError:
        raise ValueError(f"--grid for multi-surface-ball is the number of height cells, "
                         f"got {grid!r}") from None
    if n < 2:
        raise ValueError(f"--grid (height cells) must be >= 2, got {n}")
    return n


def parse_table_sequence(text: str) -> tuple[list[int], bool]:
    """``transitions --sequence``: the surfaces, and whether it is a cycle (it ends where
    it starts, three surfaces or more)."""
    try:
        seq = [int(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"--sequence must be surfaces like 2,3,1,2, got {text!r}") from None
    return seq, len(seq) > 2 and seq[0] == seq[-1]


def subtask_name(pair) -> str:
    """``M<i>-<j>`` (1-based surfaces) of a 0-based subtask ``(i, j)``."""
    return f"M{pair[0] + 1}-{pair[1] + 1}"


def run_transitions(problem, args) -> int:
    """``jaxbasin transitions multi-surface-ball`` (module docstring)."""
    from jaxbasin.transitions.io import save_table
    from jaxbasin.transitions.table import bitset_nbytes

    from .connect import MultiSurfaceSetup, parse_sequence
    from .transitions import transitions_run

    n = height_cells(args.grid)
    seq, cyclic = parse_table_sequence(args.sequence)
    pairs = list(dict.fromkeys(parse_sequence(seq, cyclic)))
    ms = MultiSurfaceSetup(n_cells=n)
    run = transitions_run(ms, pairs, args.samples, args.seed, cyclic)
    fixed, verdict, seconds = run["mtables"], run["verdict"], run["seconds"]
    out = Path(args.out)
    subtasks = {}
    for pair, table in run["tables"].items():
        name = subtask_name(pair)
        sub = {"system": problem.name, "subtask": name, "height_cells": n,
               "samples": args.samples, "seed": args.seed, "hold": 1, "horizon": None,
               "cells": table.n_cells, "actions": table.n_actions,
               "seconds": table.seconds, "stored_successors": int(table.keys.size),
               "bytes_csr": table.nbytes, "bytes_bitset": bitset_nbytes(table),
               "bytes_mtable": int(fixed[pair].nbytes), "setup": ms.as_dict()}
        save_table(out / name, table, sub)
        subtasks[name] = sub
    np.savez(out / "mtables.npz", **{subtask_name(p): m for p, m in fixed.items()})
    settings = {"system": problem.name, "sequence": seq, "cyclic": cyclic,
                "samples": args.samples, "seed": args.seed, "height_cells": n,
                "seconds": seconds, "verdict": verdict["verdict"],
                "method": verdict["method"], "reason": verdict["reason"],
                "connect": verdict["subtasks"], "subtasks": subtasks}
    out.mkdir(parents=True, exist_ok=True)
    (out / "settings.json").write_text(json.dumps(settings, indent=2))
    if args.json:
        print(json.dumps({k: v for k, v in settings.items() if k != "subtasks"}))
    else:
        print(f"{problem.name}: {len(run['tables'])} subtask tables ({n} height cells, "
              f"{args.samples} samples) in {seconds:.1f} s; connect {verdict['verdict']} "
              f"({verdict['method']}) -> {out}")
    return 0


TRANSITIONS_PLAN = CommandPlan(
    run=run_transitions,
    options=(Option(("--grid",), {"default": None,
                                  "help": f"height cells (default {TABLE_HEIGHT_CELLS})"}),
             Option(("--sequence",), {
                 "default": DEFAULT_SEQUENCE,
                 "help": "the surfaces whose subtasks get tables (cyclic when it ends where "
                         f"it starts; default {DEFAULT_SEQUENCE})"})),
    help="one table per subtask of --sequence, their M-tables as fixed points and the "
         "connect verdict (§6.2, §7.2)",
    summary="subtask tables, M-tables as fixed points, connect verdict")
