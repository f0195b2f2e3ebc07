"""``jaxbasin connect``: can a sequence of multi-surface-ball subtasks be executed?
(thesis §6.1–6.2, Algorithms 6.1/6.2; docs/multi_surface_ball.md, docs/mtables.md)

    jaxbasin connect --sequence 2,3,1,2 --cyclic [--restitution 0.8,1,1.25] [--levels 3,6]
                     [--restitution-law velocity|height] [--horizon 1] [--grid 256]
                     [--h-max 10] [--episodes 16384] [--seed 0] [--out runs/connect]
                     [--json]

The verdict is "possible", "impossible" or "undecided" (with the reason: the answer depends
on apex heights above the window [0, --h-max]); see ``multi_surface.connect``.

The M-tables of the subtasks are learned by simulation (batched episodes, hybrid
integrator) and cached per parameter set under ``--out``
(``jaxbasin.systems.multi_surface_ball.connect_run``), so that checking another sequence with the same
parameters needs no new simulation. Wire it into the main parser with
``add_connect_parser(subparsers)``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from jaxbasin.cli.bench import FLIGHTS
from jaxbasin.problems.checks import flight_name, horizon_int, positive_int, seed_int

DEFAULT_OUT = "runs/connect"
#: The apex-height window [0, h_max] of the M-tables: default and largest top.
H_MAX_DEFAULT = 10.0
H_MAX_LIMIT = 1e6
#: Fewer apex-height cells than this (cells over 0.25 high on [0, 10]) get a warning.
MIN_HEIGHT_CELLS = 40


def _floats(text: str, name: str, count: int) -> tuple[float, ...]:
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


def _sequence(text: str) -> list[int]:
    try:
        seq = [int(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"--sequence must be surfaces like 2,3,1,2, got {text!r}") from None
    same = [str(a) for a, b in zip(seq[:-1], seq[1:], strict=True) if a == b]
    if same:
        raise ValueError(f"--sequence {text}: consecutive surfaces must differ (a subtask "
                         f"switches to another surface; {same[0]},{same[0]} stays on one)")
    return seq


def add_connect_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``connect`` sub-command on an ``add_subparsers()`` object."""
    from jaxbasin.systems.multi_surface_ball.flight import LAWS

    p = subparsers.add_parser(
        "connect", help="check a (cyclic) sequence of multi-surface-ball subtasks with "
                        "learned M-tables (Algorithms 6.1/6.2)")
    p.add_argument("--sequence", required=True, help="surfaces 1..3, e.g. 2,3,1,2")
    p.add_argument("--cyclic", action="store_true",
                   help="the sequence repeats (it must end where it starts)")
    p.add_argument("--restitution", default="0.8,1,1.25", help="ε of surfaces 1,2,3")
    p.add_argument("--levels", default="3,6", help="L1,L2 (apex heights unlocking shifts)")
    p.add_argument("--restitution-law", choices=LAWS, default="velocity",
                   help="velocity: x'+ = -ε x'- (apex x ε², the dynamics as written); "
                        "height: apex x ε (reproduces the thesis's 4.8/6.0)")
    p.add_argument("--horizon", type=horizon_int, default=1,
                   help="apexes a subtask may wait before it must have switched")
    p.add_argument("--grid", type=positive_int, default=256,
                   help=f"apex-height cells on [0, 10] (at least 2; a warning below "
                        f"{MIN_HEIGHT_CELLS})")
    p.add_argument("--episodes", type=positive_int, default=16384,
                   help="episodes per subtask")
    p.add_argument("--seed", type=seed_int, default=0,
                   help="integer in [0, 2^63) fixing every episode (default 0)")
    p.add_argument("--transition", type=flight_name, choices=FLIGHTS,
                   default="integrator",
                   help="apex-to-apex flight: hybrid integrator (default) or the closed form, "
                        "closed-form (the test oracle, for quick checks; closed_form is "
                        "accepted too)")
    p.add_argument("--h-max", type=float, default=H_MAX_DEFAULT,
                   help=f"top of the apex-height window [0, h_max] the M-tables cover "
                        f"(default {H_MAX_DEFAULT:g}; in (L2, {H_MAX_LIMIT:g}]); a verdict "
                        "that depends on heights above it is reported undecided")
    p.add_argument("--out", default=DEFAULT_OUT, help=f"cache folder (default {DEFAULT_OUT})")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--no-figures", action="store_true",
                   help="skip Fig. 6.12/6.13 (switch basins) and Fig. 6.5 (bouncing ball)")
    p.set_defaults(func=cmd_connect)
    return p


def setup_from_args(args):
    """The ``MultiSurfaceSetup`` for parsed arguments (ValueError on bad values)."""
    from jaxbasin.systems.multi_surface_ball.connect import MultiSurfaceSetup

    levels = _floats(args.levels, "levels", 2)
    h_max = getattr(args, "h_max", H_MAX_DEFAULT)
    if not (math.isfinite(h_max) and levels[1] < h_max <= H_MAX_LIMIT):
        raise ValueError(f"--h-max {h_max:g}: the window top must lie in (L2, {H_MAX_LIMIT:g}]"
                         f" = ({levels[1]:g}, {H_MAX_LIMIT:g}], above the level L2 that "
                         "unlocks the double shift")
    return MultiSurfaceSetup(
        restitutions=_floats(args.restitution, "restitution", 3),
        levels=levels,
        law=args.restitution_law,
        n_cells=args.grid,
        h_max=float(h_max),
        horizon=args.horizon,
        episodes=args.episodes,
        seed=args.seed,
        transition=args.transition.replace("-", "_"),
    )


def check_connect_args(args) -> None:
    """Refuse degenerate or oversized settings before anything is learned; warn about
    coarse ones (ValueError naming the option)."""
    from jaxbasin.learn import bitset
    from jaxbasin.problems.checks import INT32_MAX, check_bytes, warn
    from jaxbasin.systems.multi_surface_ball.connect import mtable_bytes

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


def run_connect(args, log=None) -> dict:
    """``jaxbasin connect``'s options checked and turned into a setup, then
    ``jaxbasin.systems.multi_surface_ball.connect_run.run_connect``."""
    from jaxbasin.systems.multi_surface_ball.connect_run import run_connect as run

    for name in ("horizon", "grid", "episodes"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name} must be a positive integer, got {getattr(args, name)}")
    check_connect_args(args)
    sequence = _sequence(args.sequence)
    return run(setup_from_args(args), sequence, args.cyclic, args.out,
               figures=not args.no_figures, log=log)


def cmd_connect(args) -> int:
    out = run_connect(args, log=None if args.json else
                      (lambda s: print(s, file=sys.stderr)))
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    verdict = {"possible": "possible", "impossible": "NOT possible",
               "undecided": "undecided"}[out["verdict"]]
    kind = "cycle" if out["cyclic"] else "sequence"
    print(f"{kind} {'→'.join(map(str, out['sequence']))}: {verdict} "
          f"({out['passes']} pass{'es' if out['passes'] != 1 else ''}, "
          f"{out['settings']['law']} restitution law, horizon {out['settings']['horizon']}, "
          f"heights [0, {out['settings']['h_max']:g}])")
    if out["reason"]:
        print(f"  why: {out['reason']}")
    for row in out["subtasks"]:
        h = row["min_switch_height"]
        h0 = row["min_switch_height_disconnected"]
        print(f"  M{row['from']}->{row['to']}: min switch height "
              f"{'-' if h is None else f'{h:.3f}'} connected, "
              f"{'-' if h0 is None else f'{h0:.3f}'} alone; basin {row['basin_cells']} "
              f"cells, reduced {row['reduced_basin_cells']}")
    print(f"M-table: {out['mtable_bytes']:,} bytes per subtask here; "
          f"{out['mtable_bytes_256']:,} bytes with 256 height cells "
          f"({out['mtable_bytes_xdx_256']:,} for the thesis's 256 x 256 (x, x') grid); "
          f"cache {out['cache_dir']}")
    if out["figures"]:
        print("figures: " + ", ".join(out["figures"]))
    return 0


__all__ = ["add_connect_parser", "cmd_connect", "run_connect"]
