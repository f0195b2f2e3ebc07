"""``jaxbasin balance``: balance as contact modes (thesis §6.3; docs/balance.md).

    jaxbasin balance compass-contact [--sequence xxo,oxo,xxo] [--out DIR] [--json]
                     [--episodes N] [--horizon H] [--grid 8,6,6,6] [--q-episodes N]
                     [--states N] [--search exhaustive|random] [--depth D]
                     [--continuations hold,guided] [--tries R] [--seed S]
                     [--no-figures] [--no-demos]

Learns the M-tables of all subtasks (one per transition between non-fall contact
configurations: 16 for the three-contact compass walker) in one batched run, answers the
configuration sequence (default: the thesis's step, run, backward step and standing) with
Algorithm 6.1, and checks each answer by direct simulation from sampled states. Wire it
into the main parser with ``add_balance_parser(subparsers)``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from jaxbasin.core.jsonio import dumps, write_json
from jaxbasin.problems.checks import nonnegative_int, positive_int, seed_int


def _counts(text: str) -> tuple[int, ...]:
    try:
        vals = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"--grid must be comma-separated cell counts, got {text!r}") from None
    if any(v < 1 for v in vals):
        raise ValueError(f"--grid counts must be positive, got {text!r}")
    return vals


def _search(args):
    """The evidence's search family (``jaxbasin.balance.evidence.Search``) from the CLI."""
    from jaxbasin.balance.evidence import Search

    if getattr(args, "search", "exhaustive") == "random":
        return Search.randomized(args.tries)
    conts = tuple(int(c) if c.strip().isdigit() else c.strip()
                  for c in args.continuations.split(",") if c.strip())
    return Search.exhaustive(args.depth, conts)


def add_balance_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``balance`` sub-command on an ``add_subparsers()`` object."""
    from jaxbasin.problems.balance import PROBLEMS

    p = subparsers.add_parser(
        "balance", help="balance as contact modes (§6.3): learn the subtasks between "
                        "non-fall contact configurations and answer configuration sequences")
    p.add_argument("system", choices=sorted(PROBLEMS), help="the contact system")
    p.add_argument("--sequence", default=None,
                   help="configurations, e.g. xxo,oxo,xxo (x closed, o open; default: the "
                        "system's named sequences)")
    p.add_argument("--episodes", type=positive_int, default=None,
                   help="M-learning episodes over all subtasks together")
    p.add_argument("--q-episodes", type=nonnegative_int, default=None,
                   help="Q-learning episodes (0: no Q-tables; eq. 6.10 then skipped)")
    p.add_argument("--horizon", type=positive_int, default=None,
                   help="decisions per subtask episode (and per subtask in the evidence)")
    p.add_argument("--grid", default=None, help="cells per axis of the subtasks' grid")
    p.add_argument("--states", type=positive_int, default=64,
                   help="sampled states per verdict in the evidence (default 64)")
    p.add_argument("--search", choices=("exhaustive", "random"), default="exhaustive",
                   help="evidence search: every action sequence of the first --depth "
                        "decisions, each followed by each --continuations (default), or "
                        "--tries random / table-guided sequences")
    p.add_argument("--depth", type=nonnegative_int, default=3,
                   help="decisions searched exhaustively (default 3)")
    p.add_argument("--continuations", default="hold,guided",
                   help="what follows the exhaustive prefix: hold, guided, random or action "
                        "indices, comma-separated (default hold,guided)")
    p.add_argument("--tries", type=positive_int, default=16,
                   help="random search: action sequences per sampled state (default 16)")
    p.add_argument("--seed", type=seed_int, default=0)
    p.add_argument("--out", default=None, help="output folder (default runs/balance-SYSTEM)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--no-demos", action="store_true",
                   help="skip the §6.3.1 demonstrations (eq. 6.9, 6.10, trajectory, push)")
    p.set_defaults(func=cmd_balance)
    return p


def run_balance_cli(args, log=None) -> dict:
    """What ``jaxbasin balance`` does, as a dict (the JSON)."""
    import numpy as np

    from jaxbasin.balance import run as br
    from jaxbasin.problems.balance import get_problem

    prob = get_problem(args.system)
    counts = _counts(args.grid) if args.grid else None
    task = prob.make_task(counts)
    if counts is not None and len(counts) != task.base_grid.ndim:
        raise ValueError(f"--grid needs {task.base_grid.ndim} counts for {prob.name}, got "
                         f"{len(counts)}")
    if args.sequence:
        task.space.parse_sequence(args.sequence)  # ValueError before anything is learned
        sequences = {"requested": args.sequence}
    else:
        sequences = prob.sequences
    search = _search(args)
    episodes = args.episodes or prob.episodes
    horizon = args.horizon or prob.horizon
    q_episodes = prob.q_episodes if args.q_episodes is None else args.q_episodes
    say = log or (lambda s: None)
    say(f"learning {task.n_subtasks} subtasks of {prob.name} ({task.n_base} cells each, "
        f"{episodes} M episodes, {q_episodes} Q episodes, horizon {horizon}) ...")
    tables, data = br.run_balance(task, sequences, episodes, horizon, batch=prob.batch,
                                  q_episodes=q_episodes, n_states=args.states,
                                  tries=args.tries, seed=args.seed, search=search)
    out = {"system": prob.name, "labels": "x closed, o open; contacts in the order "
           + ", ".join(task.space.names[k] for k in task.space.order)
           if task.space.names else "x closed, o open",
           "fall_configurations": [task.space.label(b) for b in task.space.falls],
           "grid_edges": [np.asarray(e).round(6).tolist() for e in task.base_grid.edges],
           **data}
    first = data["sequences"][0]
    out.update({"sequence": first["sequence"], "possible": first["possible"],
                "cells": first["cells"], "cell_centres": first["cell_centres"],
                "evidence": first["evidence"]})
    if not args.no_demos:
        say("§6.3.1 demonstrations ...")
        out["uses"] = br.uses_demo(tables, task.space.parse(prob.demo_config),
                                   seed=args.seed)
        out["trajectory"] = br.trajectory_demo(
            tables, prob.demo_start(task), np.full(prob.demo_decisions, prob.demo_action),
            prob.push, prob.bound)
    out_dir = Path(args.out or f"runs/balance-{prob.name}")
    out_dir.mkdir(parents=True, exist_ok=True)
    out["figures"] = []
    if not args.no_figures:
        from jaxbasin.plots import balance as pb
        from jaxbasin.plots.figures import save_figure

        edges = task.base_grid.edges
        a, b = prob.axes
        extent = (float(edges[a][0]), float(edges[a][-1]), float(edges[b][0]),
                  float(edges[b][-1]))
        proj = br.basin_projections(tables, prob.axes)
        figs = [(pb.plot_configuration_graph(data["subtasks"], f"{prob.name}: subtasks, "
                                             "basin cells / start cells"), "graph.png"),
                (pb.plot_subtask_basins(proj, data["subtasks"], extent, prob.axis_labels),
                 "basins.png"),
                (pb.plot_evidence(data["sequences"]), "evidence.png")]
        if "uses" in out:
            figs.append((pb.plot_uses(out["uses"], out["trajectory"]), "uses.png"))
        out["figures"] = [save_figure(f, out_dir, name) for f, name in figs]
    write_json(out_dir / "balance.json", out)
    out["json"] = str(out_dir / "balance.json")
    return out


def cmd_balance(args) -> int:
    out = run_balance_cli(args, log=None if args.json else
                          (lambda s: print(s, file=sys.stderr)))
    if args.json:
        print(dumps(out))
        return 0
    print(f"{out['system']}: {len(out['subtasks'])} subtasks "
          f"(learned in {out['timings']['learn_s']:.1f} s)")
    for row in out["subtasks"]:
        print(f"  {row['label']}: basin {row['basin_cells']} cells, "
              f"{row['basin_start_cells']} of its {row['start_cells']} start cells")
    for s in out["sequences"]:
        e = s["evidence"]
        verdict = {True: "possible", False: "NOT possible", None: "undecided"}[s["possible"]]
        print(f"{s['name']} {s['sequence']}: {verdict} from {len(s['cells'])} cells; "
              f"realised {e['realised_possible']}/{e['checked_possible']} of 'possible', "
              f"{e['realised_impossible']}/{e['checked_impossible']} of 'impossible' "
              f"({e['tries']} sequences each)")
    if "uses" in out:
        u = out["uses"]
        print("fall rates: " + ", ".join(f"{k} {u[k]['fall_rate']:.2f}"
                                         for k in ("other", "eq6.9", "eq6.10") if k in u))
        t = out["trajectory"]
        print(f"designer trajectory balanced: {t['verify']['balanced']}; after the push "
              f"fell: tracking {t['tracking']['fell'][-1]}, switching "
              f"{t['recovery']['fell'][-1]}")
    print(f"json: {out['json']}")
    if out["figures"]:
        print("figures: " + ", ".join(out["figures"]))
    return 0


__all__ = ["add_balance_parser", "cmd_balance", "run_balance_cli"]
