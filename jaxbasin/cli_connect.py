"""``jaxbasin connect``: can a sequence of multi-surface-ball subtasks be executed?
(thesis §6.1–6.2, Algorithms 6.1/6.2; SPEC §2.5, §4)

    jaxbasin connect --sequence 2,3,1,2 --cyclic [--restitution 0.8,1,1.25] [--levels 3,6]
                     [--restitution-law velocity|height] [--horizon 1] [--grid 256]
                     [--episodes 16384] [--seed 0] [--out runs/connect] [--json]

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
import sys
from pathlib import Path

import numpy as np

DEFAULT_OUT = "runs/connect"


def _floats(text: str, name: str, count: int) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"--{name} must be {count} comma-separated numbers, got "
                         f"{text!r}") from None
    if len(vals) != count:
        raise ValueError(f"--{name} must be {count} comma-separated numbers, got {text!r}")
    return vals


def _sequence(text: str) -> list[int]:
    try:
        return [int(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"--sequence must be surfaces like 2,3,1,2, got {text!r}") from None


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
    p.add_argument("--horizon", type=int, default=1,
                   help="apexes a subtask may wait before it must have switched")
    p.add_argument("--grid", type=int, default=256, help="apex-height cells on [0, 10]")
    p.add_argument("--episodes", type=int, default=16384, help="episodes per subtask")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--transition", choices=("integrator", "closed-form"),
                   default="integrator",
                   help="apex-to-apex flight: hybrid integrator (default) or the closed form "
                        "(the test oracle, for quick checks)")
    p.add_argument("--out", default=DEFAULT_OUT, help=f"cache folder (default {DEFAULT_OUT})")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--no-figures", action="store_true",
                   help="skip Fig. 6.12/6.13 (switch basins) and Fig. 6.5 (bouncing ball)")
    p.set_defaults(func=cmd_connect)
    return p


def setup_from_args(args):
    """The ``MultiSurfaceSetup`` for parsed arguments (ValueError on bad values)."""
    from jaxbasin.experiments.multi_surface import MultiSurfaceSetup

    return MultiSurfaceSetup(
        restitutions=_floats(args.restitution, "restitution", 3),
        levels=_floats(args.levels, "levels", 2),
        law=args.restitution_law,
        n_cells=args.grid,
        horizon=args.horizon,
        episodes=args.episodes,
        seed=args.seed,
        transition=args.transition.replace("-", "_"),
    )


def cache_dir(out, setup) -> Path:
    params = json.dumps(setup.as_dict(), sort_keys=True)
    return Path(out) / hashlib.sha1(params.encode()).hexdigest()[:12]


def load_or_learn(setup, pairs, out, log=None) -> tuple[dict, dict]:
    """Tables for ``pairs`` (0-based) from the cache, learning (and storing) missing ones.
    Returns (tables, info per pair: source and timings)."""
    from jaxbasin.experiments.multi_surface import learn_subtask

    folder = cache_dir(out, setup)
    folder.mkdir(parents=True, exist_ok=True)
    params = setup.as_dict()
    meta = folder / "params.json"
    if meta.exists() and json.loads(meta.read_text()) != json.loads(json.dumps(params)):
        raise ValueError(f"cache {folder} holds other parameters; remove it or use another "
                         "--out")
    meta.write_text(json.dumps(params, indent=2, sort_keys=True))
    tables, info = {}, {}
    for i, j in dict.fromkeys(pairs):
        path = folder / f"M{i + 1}-{j + 1}.npz"
        if path.exists():
            tables[(i, j)] = np.load(path)["m"]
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
    pairs = parse_sequence(_sequence(args.sequence), args.cyclic)
    setup = setup_from_args(args)
    tables, info = load_or_learn(setup, pairs, args.out, log)
    res = connect(setup, pairs, tables, args.cyclic)
    m_bytes = int(next(iter(tables.values())).nbytes)
    figures = [] if args.no_figures else save_connect_figures(setup, res, args.out)
    return {
        "figures": figures,
        "possible": bool(res["possible"]) if res["possible"] is not None else None,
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
    verdict = {True: "possible", False: "NOT possible", None: "undecided"}[out["possible"]]
    kind = "cycle" if out["cyclic"] else "sequence"
    print(f"{kind} {'→'.join(map(str, out['sequence']))}: {verdict} "
          f"({out['passes']} pass{'es' if out['passes'] != 1 else ''}, "
          f"{out['settings']['law']} restitution law, horizon {out['settings']['horizon']})")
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
