"""Command line: a thin layer over the public API (everything here is callable from Python).

    jaxbasin systems            the systems with their parameters and defaults
    jaxbasin learn SYSTEM       learn a basin (gridworld, cubic, compass-walker) and compare it
                                with the reference; Ctrl-C and --resume continue a run
    jaxbasin sweep SYSTEM       the same on several grids: agreement against cell size
    jaxbasin bench [SYSTEM ...] learning episodes/s vs NumPy and scipy baselines
    jaxbasin connect --sequence 2,3,1,2 --cyclic
                                check a sequence of multi-surface-ball subtasks with M-tables
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np

from jaxbasin.cli_bench import add_bench_parser
from jaxbasin.cli_connect import add_connect_parser
from jaxbasin.systems import DESCRIPTIONS, SYSTEMS, make_system, system_parameters

LEARNABLE = ("gridworld", "cubic", "compass-walker")


def systems_table() -> list[dict]:
    """One row per system: name, description, default parameters, state layout, actions."""
    rows = []
    for name, cls in SYSTEMS.items():
        system = cls()
        rows.append({
            "system": name,
            "description": DESCRIPTIONS[name],
            "state": list(system.state_names),
            "actions": int(system.actions.shape[0]),
            "parameters": system_parameters(system),
        })
    return rows


def _format_value(v) -> str:
    if isinstance(v, list):
        if len(v) > 4:
            return f"{len(v)} values in [{min(v):g}, {max(v):g}]"
        return "(" + ", ".join(f"{x:g}" if isinstance(x, float) else str(x) for x in v) + ")"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def cmd_systems(args) -> int:
    rows = systems_table()
    if args.json:
        print(json.dumps(rows, indent=2, default=str))
        return 0
    for row in rows:
        print(f"{row['system']}: {row['description']}")
        print(f"  state ({', '.join(row['state'])}), {row['actions']} action(s)")
        for k, v in row["parameters"].items():
            print(f"    {k:<18} {_format_value(v)}")
        print()
    return 0


def _parse_grid(text: str | None, system: str):
    if text is None or text == "thesis":
        if text == "thesis" and system != "compass-walker":
            raise ValueError("--grid thesis is the compass walker's grid; give counts N1,N2,...")
        return None
    try:
        counts = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise ValueError(
            f"--grid must be 'thesis' or cell counts like 24,24,17,17, got {text!r}") from None
    need = {"gridworld": 2, "cubic": 2, "compass-walker": 4}[system]
    if len(counts) != need or min(counts) < 1:
        raise ValueError(f"--grid for {system} needs {need} positive counts, got {text!r}")
    return counts


def make_setup(system: str, *, grid=None, passive=False, batch=None, horizon=None,
               episodes=None):
    """The experiment ``jaxbasin learn`` runs for these options (see experiments.basins)."""
    from jaxbasin.experiments import basins as ex

    if system not in LEARNABLE:
        known = ", ".join(LEARNABLE)
        if system in SYSTEMS:
            raise ValueError(f"{system!r} is learned with M-tables (jaxbasin connect); "
                             f"jaxbasin learn knows: {known}")
        raise ValueError(f"unknown system {system!r}; known systems: {known}")
    kw = {}
    if batch is not None:
        kw["batch"] = batch
    if horizon is not None:
        kw["horizon"] = horizon
    if episodes is not None:
        kw["episodes"] = episodes
    if system == "gridworld":
        if grid is not None:
            kw["rows"], kw["cols"] = grid
        return ex.gridworld_setup(**kw)
    if system == "cubic":
        if grid is not None:
            kw["counts"] = grid
        return ex.cubic_setup(passive=passive, **kw)
    if grid is not None:
        kw["counts"] = grid
    if passive and batch is None:
        kw["batch"] = 256  # 10^4 episodes need enough rounds for values to travel back
    return ex.walker_setup(passive=passive, **kw)


class StopAtChunk:
    """While active, Ctrl-C (SIGINT) asks the run to stop at the end of the current chunk,
    once its checkpoint is written, so an interrupted run always ends on a checkpoint; a
    second Ctrl-C interrupts at once. A process that was started with SIGINT ignored (a
    background job of a script, CI runners) keeps ignoring it, as Python itself does."""

    def __enter__(self):
        self.requested = False
        self._previous = signal.getsignal(signal.SIGINT)
        if self._previous is not signal.SIG_IGN:
            signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __exit__(self, *exc):
        if self._previous is not signal.SIG_IGN:
            signal.signal(signal.SIGINT, self._previous)
        return False


class Progress:
    """A one-line progress bar on stderr: episodes, episodes/s, running basin size; also
    writes the checkpoint after every chunk, then stops the run (``KeyboardInterrupt``, which
    ``learn`` turns into an interrupted result) if ``stop`` says Ctrl-C was pressed."""

    def __init__(self, total, eps, checkpoint=None, stream=sys.stderr, quiet=False,
                 stop: StopAtChunk | None = None):
        self.total, self.eps, self.checkpoint = total, eps, checkpoint
        self.stream, self.quiet, self.stop = stream, quiet, stop

    def __call__(self, q, done, seconds, state):
        from jaxbasin.learn.qlearning import basin_size

        if self.checkpoint is not None:
            self.checkpoint(state, done)
        if self.stop is not None and self.stop.requested and done < self.total:
            raise KeyboardInterrupt
        if self.quiet:
            return
        frac = done / self.total
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        rate = done / seconds if seconds > 0 else 0.0
        self.stream.write(f"\r[{bar}] {done:,}/{self.total:,} episodes  "
                          f"{rate:,.0f} ep/s  basin {basin_size(q, self.eps):,} cells")
        self.stream.flush()
        if done >= self.total:
            self.stream.write("\n")


def _save_checkpoint(out: Path, settings: dict, seed: int, state: dict, done: int) -> None:
    from jaxbasin.learn.qlearning import state_to_arrays

    tmp = out / "checkpoint.tmp.npz"
    np.savez(tmp, **state_to_arrays(state))
    tmp.replace(out / "checkpoint.npz")
    (out / "checkpoint.json").write_text(json.dumps({"settings": settings, "seed": seed,
                                                     "episodes_done": done}, default=str))


def _load_checkpoint(out: Path, settings: dict, seed: int):
    path = out / "checkpoint.npz"
    if not path.exists():
        raise ValueError(f"--resume: no checkpoint in {out}")
    meta = json.loads((out / "checkpoint.json").read_text())
    if json.loads(json.dumps(settings, default=str)) != meta["settings"] or meta["seed"] != seed:
        raise ValueError(f"--resume: the checkpoint in {out} was made with other settings or "
                         "seed; use the same options (or another --out)")
    from jaxbasin.learn.qlearning import state_from_arrays

    return state_from_arrays(np.load(path))


def cmd_learn(args) -> int:
    from jaxbasin.basins.basin import compare_masks
    from jaxbasin.experiments.basins import Experiment, pd_basins, read_slice
    from jaxbasin.learn.qlearning import learn
    from jaxbasin.plots import plot_pd_basins, save_experiment_figures

    if args.episodes is not None and args.episodes < 1:
        raise ValueError(f"--episodes must be a positive integer, got {args.episodes}")
    lead = True
    if args.num_processes > 1 or args.coordinator:
        from jaxbasin.learn.distributed import init_distributed

        if not args.coordinator:
            raise ValueError("--num-processes needs --coordinator HOST:PORT")
        init_distributed(args.coordinator, args.num_processes, args.process_id)
        import jax

        lead = jax.process_index() == 0
        if args.devices is None:
            args.devices = len(jax.devices())
    if args.devices is None:
        args.devices = 1
    if args.batch is not None and args.batch < 1:
        raise ValueError(f"--batch must be a positive integer, got {args.batch}")
    setup = make_setup(args.system, grid=_parse_grid(args.grid, args.system),
                       passive=args.passive, batch=args.batch, horizon=args.horizon,
                       episodes=args.episodes)
    episodes = setup.episodes
    if setup.cfg.batch > episodes:
        setup = dataclasses.replace(setup, cfg=dataclasses.replace(setup.cfg, batch=episodes))
    out = Path(args.out or f"runs/{args.system}{'-passive' if args.passive else ''}")
    out.mkdir(parents=True, exist_ok=True)
    settings = {**setup.settings(), "episodes": episodes}
    state = _load_checkpoint(out, settings, args.seed) if args.resume else None
    # In a multi-process run every process learns; process 0 alone reports and writes.
    with StopAtChunk() as stop:
        progress = Progress(episodes, setup.cfg.eps, quiet=args.json or not lead, stop=stop,
                            checkpoint=(lambda st, d: _save_checkpoint(
                                out, settings, args.seed, st, d)) if lead else None)
        result = learn(setup.task, setup.cfg, episodes, seed=args.seed, state=state,
                       on_chunk=progress, devices=args.devices)
    if not lead:
        return 0
    if result.interrupted:
        print(f"\ninterrupted after {result.episodes:,} episodes; the checkpoint in {out} "
              "keeps them: rerun with --resume to continue", file=sys.stderr)
        return 130
    mask, value = read_slice(setup, result.q)
    exp = Experiment(setup, result, mask, value, compare_masks(mask, setup.reference))
    summary = exp.summary()
    np.savez_compressed(out / "q.npz", q=result.q, curve=result.curve)
    names = list(setup.axes)
    np.savez_compressed(out / "basin.npz", **{names[0]: setup.axes[names[0]],
                                              names[1]: setup.axes[names[1]]},
                        mask=mask, value=value, reference=setup.reference)
    figures = save_experiment_figures(exp, out)
    if args.system == "compass-walker" and not args.passive and not args.no_pd:
        t0 = time.perf_counter()
        pd = pd_basins(setup.task.system)
        fig = plot_pd_basins(pd, learned=mask)
        fig.savefig(out / "pd_basins.png", dpi=110)
        figures.append(str(out / "pd_basins.png"))
        summary["pd_basins"] = {
            str(k): {**compare_masks(v, setup.reference).as_dict()}
            for k, v in pd["basins"].items()}
        summary["pd_seconds"] = time.perf_counter() - t0
    summary["figures"] = figures
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default))
    if args.json:
        print(json.dumps(summary, indent=2, default=_json_default))
    else:
        print(f"{summary['episodes']:,} episodes in {summary['seconds']:.1f} s "
              f"({summary['episodes_per_s']:,.0f} episodes/s, compile "
              f"{summary['compile_seconds']:.1f} s); basin {summary['basin_cells']:,} cells; "
              f"vs {setup.reference_name}: IoU {summary['iou']:.3f}, precision "
              f"{summary['precision']:.3f}, recall {summary['recall']:.3f}\nwrote {out}/")
    return 0


def cmd_sweep(args) -> int:
    from jaxbasin.experiments.sweep import plot_sweep, sweep

    if args.grids is None:
        args.grids = "12,24,48,96" if args.system == "cubic" else "12,24,36,48"
    try:
        grids = [int(v) for v in args.grids.split(",")]
    except ValueError:
        raise ValueError(f"--grids must be cell counts like 12,24,48, got {args.grids!r}") \
            from None
    out = Path(args.out or f"runs/sweep-{args.system}")
    out.mkdir(parents=True, exist_ok=True)

    def show(row):
        if not args.json:
            print(f"grid {','.join(map(str, row.grid)):>14}  cells {row.cells:>10,}  "
                  f"episodes {row.episodes:>10,}  {row.seconds:7.1f} s  IoU {row.iou:.3f}  "
                  f"precision {row.precision:.3f}  recall {row.recall:.3f}", flush=True)

    per_cell = args.episodes_per_cell or (200 if args.system == "cubic" else 1000)
    rows = sweep(args.system, grids, per_cell, seed=args.seed, on_row=show)
    table = {"system": args.system, "episodes_per_cell": per_cell,
             "seed": args.seed, "rows": [r.as_dict() for r in rows]}
    (out / "sweep.json").write_text(json.dumps(table, indent=2))
    fig = plot_sweep(rows, args.system)
    fig.savefig(out / "sweep.png", dpi=110)
    if args.json:
        print(json.dumps(table, indent=2))
    else:
        print(f"wrote {out}/sweep.json and sweep.png")
    return 0


def _json_default(v):
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return str(v)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jaxbasin",
        description="Basins of attraction and balance of hybrid systems by batched tabular RL.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("systems", help="list the systems with their parameters and defaults")
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    p.set_defaults(func=cmd_systems)

    p = sub.add_parser("learn", help="learn a basin by batched Q-learning and check it")
    p.add_argument("system", help=f"one of {', '.join(LEARNABLE)}")
    p.add_argument("--episodes", type=int, help="episodes (default: the thesis's numbers)")
    p.add_argument("--batch", type=int, help="episodes per vmapped batch")
    p.add_argument("--grid", help="'thesis' or cells per axis, e.g. 48,48,34,34")
    p.add_argument("--passive", action="store_true", help="no control (one action: 0)")
    p.add_argument("--horizon", type=int, help="decisions per episode (default 10 / 20)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", help="output folder (default runs/SYSTEM)")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint in --out")
    p.add_argument("--no-pd", action="store_true", help="skip the PD comparison (Fig. 5.8)")
    p.add_argument("--devices", type=int, default=None,
                   help="split the slots across D devices (CPU: one per core; default 1, or "
                        "every device of every process with --num-processes)")
    p.add_argument("--coordinator", help="HOST:PORT of process 0 (multi-process run)")
    p.add_argument("--num-processes", type=int, default=1, help="processes in the run")
    p.add_argument("--process-id", type=int, default=0, help="this process, 0..P-1")
    p.add_argument("--json", action="store_true", help="print summary.json to stdout")
    p.set_defaults(func=cmd_learn)

    p = sub.add_parser("sweep", help="learn on several grids: does the basin converge?")
    p.add_argument("system", help="cubic or compass-walker")
    p.add_argument("--grids", default=None,
                   help="cells on the first axis per run (default 12,24,48,96; the compass "
                        "walker's default stops at 48: 96 needs a 3.3 GB table, 13 GB of "
                        "memory and about 12 minutes on 2 cores)")
    p.add_argument("--episodes-per-cell", type=int, default=None,
                   help="episodes per cell of the start region (default 200 cubic, 1000 walker)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", help="output folder (default runs/sweep-SYSTEM)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_sweep)

    add_bench_parser(sub)
    add_connect_parser(sub)
    return parser


def use_host_devices(n: int) -> None:
    """Ask XLA for ``n`` CPU devices (one per core). Must run before JAX's first computation;
    nothing in jaxbasin computes at import, so ``main`` can call it after parsing."""
    flag = f"--xla_force_host_platform_device_count={n}"
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} {flag}".strip()


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if (getattr(args, "devices", 1) or 1) > 1 and getattr(args, "num_processes", 1) == 1:
        use_host_devices(args.devices)
    try:
        return int(args.func(args) or 0)
    except ValueError as err:  # bad input: one clear line, no traceback
        print(f"jaxbasin: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["main", "make_system", "systems_table"]
