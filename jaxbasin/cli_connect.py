"""``jaxbasin connect``: can a sequence of multi-surface-ball subtasks be executed?
(thesis §6.1–6.2, Algorithms 6.1/6.2; SPEC §2.5, §4)

    jaxbasin connect --sequence 2,3,1,2 --cyclic [--restitution 0.8,1,1.25] [--levels 3,6]
                     [--restitution-law velocity|height] [--horizon 1] [--grid 256]
                     [--h-max 10] [--episodes 16384] [--seed 0] [--out runs/connect]
                     [--json]

The verdict is "possible", "impossible" or "undecided" (with the reason: the answer depends
on apex heights above the window [0, --h-max]); see ``multi_surface.connect``.

The M-tables of the subtasks are learned by simulation (batched episodes, hybrid
integrator) and cached per parameter set under ``--out`` (one folder per set, named by a hash
of the parameters, with ``params.json`` and one ``M{i}-{j}.npz`` per subtask), so that
checking another sequence with the same parameters needs no new simulation. Wire it into the
main parser with ``add_connect_parser(subparsers)``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from pathlib import Path

import numpy as np

from jaxbasin.cli_bench import FLIGHTS
from jaxbasin.cli_checks import flight_name, horizon_int, positive_int, seed_int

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
    from jaxbasin.experiments.multi_surface import LAWS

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
    from jaxbasin.experiments.multi_surface import MultiSurfaceSetup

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


def cache_params(setup) -> dict:
    """What names a cache folder: the setup's parameters and the jaxbasin version (tables
    learned by other code are not reused)."""
    from jaxbasin import __version__

    return {**setup.as_dict(), "jaxbasin": __version__}


def cache_dir(out, setup) -> Path:
    params = json.dumps(cache_params(setup), sort_keys=True)
    return Path(out) / hashlib.sha1(params.encode()).hexdigest()[:12]


def check_connect_args(args) -> None:
    """Refuse degenerate or oversized settings before anything is learned; warn about
    coarse ones (ValueError naming the option)."""
    from jaxbasin.cli_checks import INT32_MAX, check_bytes, warn
    from jaxbasin.experiments.multi_surface import mtable_bytes
    from jaxbasin.learn import bitset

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


def load_or_learn(setup, pairs, out, log=None) -> tuple[dict, dict]:
    """Tables for ``pairs`` (0-based) from the cache, learning (and storing) missing ones.
    Returns (tables, info per pair: source and timings)."""
    from jaxbasin.cli_checks import dumps, prepare_out, read_json
    from jaxbasin.experiments.multi_surface import learn_subtask
    from jaxbasin.learn import bitset

    prepare_out(out)
    folder = cache_dir(out, setup)
    folder.mkdir(parents=True, exist_ok=True)
    params = cache_params(setup)
    meta = folder / "params.json"
    if meta.exists() and read_json(meta, "connect cache file") != json.loads(dumps(params)):
        raise ValueError(f"cache {folder} holds other parameters ({meta}); remove it or use "
                         "another --out")
    if not meta.exists():
        meta.write_text(dumps(params))
    tables, info = {}, {}
    for i, j in dict.fromkeys(pairs):
        path = folder / f"M{i + 1}-{j + 1}.npz"
        if path.exists():
            task = setup.task(i, j)
            expected = (task.n_cells, task.n_actions, bitset.n_words(task.n_goal))
            tables[(i, j)] = _read_table(path, expected)
            info[(i, j)] = {"source": "cache"}
            continue
        if log:
            log(f"learning M{i + 1}->{j + 1}: {setup.episodes:,} episodes ...")
        res = learn_subtask(setup, i, j)
        tmp = folder / f"M{i + 1}-{j + 1}.tmp.npz"
        np.savez_compressed(tmp, m=res.m, episodes=res.episodes)
        tmp.replace(path)
        tables[(i, j)] = res.m
        info[(i, j)] = {"source": "learned", "seconds": res.seconds,
                        "compile_seconds": res.compile_seconds, "goal_hits": res.goal_hits}
    return tables, info


def _read_table(path: Path, expected: tuple) -> np.ndarray:
    """A cached M-table (ValueError naming the file if it cannot be read or has the wrong
    shape; the file is left as it is)."""
    hint = "it is left as it is: delete it to learn the table again"
    try:
        with np.load(path, allow_pickle=False) as z:
            m = z["m"]
    except Exception as err:  # truncated, empty or corrupted: zipfile, zlib, EOF, KeyError
        raise ValueError(f"cannot read the connect cache file {path} "
                         f"({type(err).__name__}: {err}); {hint}") from None
    if m.shape != tuple(expected) or m.dtype != np.uint32:
        raise ValueError(f"the connect cache file {path} holds a {m.dtype} table of shape "
                         f"{m.shape}, the subtask needs uint32 {tuple(expected)}; {hint}")
    return m


def save_connect_figures(setup, connected: dict, out_dir) -> list[str]:
    """Fig. 6.12/6.13 (learned switch basins, disconnected and connected, with the analytic
    boundaries) and Fig. 6.5 (bouncing ball B and G for ε < 1, = 1, > 1) as PNG files."""
    import matplotlib.pyplot as plt

    from jaxbasin.experiments.multi_surface import bouncing_ball_basins, switch_basins_xdx
    from jaxbasin.plots.multi_surface import plot_bouncing_ball, plot_switch_basins

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in (("switch_basins.png", plot_switch_basins(switch_basins_xdx(setup,
                                                                                connected))),
                      ("bouncing_ball.png", plot_bouncing_ball(bouncing_ball_basins()))):
        fig.savefig(out / name, dpi=100)
        plt.close(fig)
        paths.append(str(out / name))
    return paths


def run_connect(args, log=None) -> dict:
    """Everything ``cmd_connect`` prints, as a dict (see ``--json``)."""
    from jaxbasin.experiments.multi_surface import connect, mtable_bytes, parse_sequence
    from jaxbasin.learn import bitset

    for name in ("horizon", "grid", "episodes"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name} must be a positive integer, got {getattr(args, name)}")
    check_connect_args(args)
    pairs = parse_sequence(_sequence(args.sequence), args.cyclic)
    setup = setup_from_args(args)
    tables, info = load_or_learn(setup, pairs, args.out, log)
    res = connect(setup, pairs, tables, args.cyclic)
    m_bytes = int(next(iter(tables.values())).nbytes)
    figures = [] if args.no_figures else save_connect_figures(setup, res, args.out)
    return {
        "figures": figures,
        "possible": bool(res["possible"]) if res["possible"] is not None else None,
        "verdict": res["verdict"],
        "reason": res["reason"],
        "method": res["method"],
        "passes": int(res["passes"]),
        "subtasks": res["subtasks"],
        "simple_connectivity": res["simple"],
        "sequence": _sequence(args.sequence),
        "cyclic": bool(args.cyclic),
        "settings": setup.as_dict(),
        "cache_dir": str(cache_dir(args.out, setup)),
        "learned": {f"M{i + 1}->{j + 1}": v for (i, j), v in info.items()},
        "mtable_bytes": m_bytes,
        "mtable_bytes_256": mtable_bytes(256, setup.horizon),
        # The thesis's layout, M(x, x', u) on a 256 x 256 grid with 256 goal cells:
        "mtable_bytes_xdx_256": bitset.nbytes(256 * 256, 5, 256),
    }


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
