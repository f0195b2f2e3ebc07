"""``jaxbasin balance``: balance as contact modes (thesis §6.3; docs/balance.md), for every
system whose ``Problem`` has a balance plan (``Problem.balance``).

    jaxbasin balance SYSTEM [--sequence xxo,oxo,xxo] [--out DIR] [--json]
                     [--episodes N] [--horizon H] [--grid 8,6,6,6] [--q-episodes N]
                     [--states N] [--search exhaustive|random] [--depth D]
                     [--continuations hold,guided] [--tries R] [--seed S]
                     [--no-figures] [--no-demos]

Learns the M-tables of all subtasks (one per transition between non-fall contact
configurations, e.g. 16 for the three-contact compass walker) in one batched run, answers
the configuration sequence (default: the plan's named sequences) with Algorithm 6.1, and
checks each answer by direct simulation from sampled states. The work is
``jaxbasin.problems.balance.run_balance``; this module only translates the options. Wire
it into the main parser with ``add_balance_parser(subparsers)``.
"""

from __future__ import annotations

import argparse
import sys

from jaxbasin.cli.plans import add_plan_command
from jaxbasin.core.jsonio import dumps
from jaxbasin.problems.checks import nonnegative_int, positive_int, seed_int
from jaxbasin.problems.problem import Option

#: The options of ``jaxbasin balance SYSTEM`` (every system's: the plan is data).
BALANCE_OPTIONS = (
    Option(("--sequence",), {"default": None, "help": "configurations, e.g. xxo,oxo,xxo (x "
                             "closed, o open; default: the system's named sequences)"}),
    Option(("--episodes",), {"type": positive_int, "default": None,
                             "help": "M-learning episodes over all subtasks together"}),
    Option(("--q-episodes",), {"type": nonnegative_int, "default": None,
                               "help": "Q-learning episodes (0: no Q-tables; eq. 6.10 then "
                                       "skipped)"}),
    Option(("--horizon",), {"type": positive_int, "default": None,
                            "help": "decisions per subtask episode (and per subtask in the "
                                    "evidence)"}),
    Option(("--grid",), {"default": None, "help": "cells per axis of the subtasks' grid"}),
    Option(("--states",), {"type": positive_int, "default": 64,
                           "help": "sampled states per verdict in the evidence (default 64)"}),
    Option(("--search",), {"choices": ("exhaustive", "random"), "default": "exhaustive",
                           "help": "evidence search: every action sequence of the first "
                                   "--depth decisions, each followed by each "
                                   "--continuations (default), or --tries random / "
                                   "table-guided sequences"}),
    Option(("--depth",), {"type": nonnegative_int, "default": 3,
                          "help": "decisions searched exhaustively (default 3)"}),
    Option(("--continuations",), {"default": "hold,guided",
                                  "help": "what follows the exhaustive prefix: hold, guided, "
                                          "random or action indices, comma-separated "
                                          "(default hold,guided)"}),
    Option(("--tries",), {"type": positive_int, "default": 16,
                          "help": "random search: action sequences per sampled state "
                                  "(default 16)"}),
    Option(("--seed",), {"type": seed_int, "default": 0}),
    Option(("--out",), {"default": None,
                        "help": "output folder (default runs/balance-SYSTEM)"}),
    Option(("--json",), {"action": "store_true", "help": "print the result as JSON"}),
    Option(("--no-figures",), {"action": "store_true", "help": "skip the figures"}),
    Option(("--no-demos",), {"action": "store_true",
                             "help": "skip the §6.3.1 demonstrations (eq. 6.9, 6.10, "
                                     "trajectory, push)"}),
)


def add_balance_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``jaxbasin balance SYSTEM`` on an ``add_subparsers()`` object: one
    sub-command per problem with a balance plan."""
    return add_plan_command(
        subparsers, "balance",
        "balance as contact modes (§6.3): learn the subtasks between non-fall contact "
        "configurations and answer configuration sequences",
        common=BALANCE_OPTIONS, run=cmd_balance)


def balance_keywords(args) -> dict:
    """``run_balance``'s keyword arguments from the parsed options."""
    from jaxbasin.problems.balance import parse_counts

    return {"sequence": args.sequence, "episodes": args.episodes,
            "q_episodes": args.q_episodes, "horizon": args.horizon,
            "grid": parse_counts(args.grid) if args.grid else None, "states": args.states,
            "search": args.search, "depth": args.depth, "continuations": args.continuations,
            "tries": args.tries, "seed": args.seed, "out": args.out,
            "figures": not args.no_figures, "demos": not args.no_demos}


def cmd_balance(problem, args) -> int:
    """Run ``problem``'s balance plan with the options in ``args``; print a summary (or the
    JSON with ``--json``)."""
    from jaxbasin.problems.balance import run_balance

    out = run_balance(problem, **balance_keywords(args),
                      log=None if args.json else (lambda s: print(s, file=sys.stderr)))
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


__all__ = ["BALANCE_OPTIONS", "add_balance_parser", "balance_keywords", "cmd_balance"]
