"""The evidence run of the balance subtasks (thesis §6.3; docs/balance.md): learn, answer the
named configuration sequences, check each answer by direct simulation, and print the
results as a markdown section (for benchmarks/RESULTS_balance.md).

    python benchmarks/balance.py compass-contact [--out DIR] [--states 48] [--tries 8]
    python benchmarks/balance.py toy --from runs/balance-toy/balance.json   # format only

``--from`` formats a ``jaxbasin balance ... --json`` result instead of running.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import sys


def markdown(out: dict, command: str) -> str:
    sz, tm = out["sizes"], out["timings"]
    lines = [f"### balance subtasks: {out['system']}", "",
             f"Command: `{command}`; machine: {platform.machine()}, "
             f"{os.cpu_count()} cores (shared with other jobs).", "",
             f"{sz['subtasks']} subtasks, {sz['base_cells']} cells each, {sz['actions']} "
             f"actions; {sz['m_episodes']} M episodes, {sz['q_episodes']} Q episodes, horizon "
             f"{sz['horizon']}; M-table {sz['m_table_bytes']:,} bytes. Learning "
             f"{tm['learn_s']:.1f} s wall (compiled M loop {tm['m_loop_s']:.1f} s, Q loop "
             f"{tm['q_loop_s']:.1f} s; the rest is compilation), answers + evidence "
             f"{tm['answers_s']:.1f} s.", "",
             "| subtask | basin cells | start cells | basin ∩ start |", "|---|---|---|---|"]
    lines += [f"| {r['label']} | {r['basin_cells']} | {r['start_cells']} | "
              f"{r.get('basin_start_cells', '-')} |" for r in out["subtasks"]]
    lines += ["", "| sequence | possible | cells | realised / checked (possible) | "
              "realised / checked (impossible) | tries per state |", "|---|---|---|---|---|---|"]
    for s in out["sequences"]:
        e = s["evidence"]
        lines.append(f"| {s['name']} `{s['sequence']}` | {s['possible']} | {len(s['cells'])} "
                     f"| {e['realised_possible']} / {e['checked_possible']} | "
                     f"{e['realised_impossible']} / {e['checked_impossible']} | {e['tries']} |")
    if "uses" in out:
        u = out["uses"]
        lines += ["", f"§6.3.1 from {u['starts']} starts in `{u['config']}`, "
                  f"{u['decisions']} decisions, ε = {u['explore']}: fall rate "
                  + ", ".join(f"{k} {u[k]['fall_rate']:.3f}" for k in ("other", "eq6.9",
                                                                        "eq6.10") if k in u)
                  + ". Designer trajectory balanced: "
                  f"{out['trajectory']['verify']['balanced']}; after the push fell: tracking "
                  f"{out['trajectory']['tracking']['fell'][-1]}, switching "
                  f"{out['trajectory']['recovery']['fell'][-1]}."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("system")
    p.add_argument("--from", dest="source", default=None)
    p.add_argument("--out", default=None)
    p.add_argument("--states", default="48")
    p.add_argument("--tries", default="8")
    p.add_argument("--episodes", default=None)
    p.add_argument("--q-episodes", default=None)
    args = p.parse_args(argv)
    if args.source:
        with open(args.source) as fh:
            out = json.load(fh)
        command = f"jaxbasin balance {args.system} (from {args.source})"
    else:
        from jaxbasin.cli import main as cli_main

        cmd = ["balance", args.system, "--states", args.states, "--tries", args.tries,
               "--out", args.out or f"runs/balance-{args.system}"]
        for opt, val in (("--episodes", args.episodes), ("--q-episodes", args.q_episodes)):
            if val is not None:
                cmd += [opt, val]
        command = "jaxbasin " + " ".join(cmd)
        with contextlib.redirect_stdout(sys.stderr):  # the CLI's summary; markdown on stdout
            rc = cli_main(cmd)
        if rc:
            return rc
        with open(os.path.join(args.out or f"runs/balance-{args.system}",
                               "balance.json")) as fh:
            out = json.load(fh)
    sys.stdout.write(markdown(out, command))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
