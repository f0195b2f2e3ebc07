"""The evidence run of the balance subtasks (thesis §6.3; docs/balance.md): learn, answer the
named configuration sequences, check each answer by direct simulation, and print the
results as a markdown section (for the balance section of benchmarks/RESULTS.md).

    python benchmarks/balance.py compass-contact [--out DIR] [--states 48] [--depth 3]
        [--continuations hold,guided] [--search random --tries 8] [--episodes N]
        [--figure docs/figures/balance_evidence_states.png]
    python benchmarks/balance.py balance-toy --from runs/balance-balance-toy/balance.json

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
    first = out["sequences"][0]["evidence"]
    fam = first.get("search", {})
    if fam:
        lines += ["", f"Search family: {fam['kind']}, depth {fam['depth']} over "
                  f"{fam['actions']} actions ({fam['prefixes']} prefixes), continuations "
                  f"{', '.join(map(str, fam['continuations']))}: "
                  f"{fam['sequences_per_state']} sequences per state, each transition within "
                  f"{fam['horizon']} decisions."]
    lines += ["", "| sequence | possible | cells | realised / checked (possible) | "
              "realised / checked (impossible) | precision | recall | misses of 'possible' |",
              "|---|---|---|---|---|---|---|---|"]

    def fmt(v):
        return "-" if v is None else f"{v:.2f}"

    for s in out["sequences"]:
        e = s["evidence"]
        miss = "; ".join(f"{k} ×{v}" for k, v in e.get("misses_possible", {}).items()) or "-"
        lines.append(f"| {s['name']} `{s['sequence']}` | {s['possible']} | {len(s['cells'])} "
                     f"| {e['realised_possible']} / {e['checked_possible']} | "
                     f"{e['realised_impossible']} / {e['checked_impossible']} | "
                     f"{fmt(e.get('precision'))} | {fmt(e.get('recall'))} | {miss} |")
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
    p.add_argument("--search", default="exhaustive")
    p.add_argument("--depth", default="3")
    p.add_argument("--continuations", default="hold,guided")
    p.add_argument("--figure", default=None,
                   help="also draw the sampled 'possible' states over the cells (PNG path)")
    p.add_argument("--episodes", default=None)
    p.add_argument("--q-episodes", default=None)
    args = p.parse_args(argv)
    if args.source:
        with open(args.source) as fh:
            out = json.load(fh)
        command = f"jaxbasin balance {args.system} (from {args.source})"
    else:
        from jaxbasin.cli.main import main as cli_main

        cmd = ["balance", args.system, "--states", args.states, "--tries", args.tries,
               "--search", args.search, "--depth", args.depth, "--continuations",
               args.continuations, "--out", args.out or f"runs/balance-{args.system}"]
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
    if args.figure:
        evidence_states_figure(out, args.figure)
    return 0


def evidence_states_figure(out: dict, path: str) -> None:
    """Per sequence with sampled 'possible' states: the states on the (θ, third axis) plane of the
    base grid (cell edges drawn), marked by how the furthest searched sequences ended."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    seqs = [s for s in out["sequences"] if s["evidence"].get("features_possible")]
    fig, axes = plt.subplots(1, len(seqs), figsize=(4.2 * len(seqs), 3.8), squeeze=False)
    edges = out.get("grid_edges")
    for ax, s in zip(axes[0], seqs, strict=True):
        e = s["evidence"]
        f = np.asarray(e["features_possible"])
        ends = e["furthest_possible"]
        for lab in sorted(set(ends), key=lambda x: (x != "realised", x)):
            sel = np.asarray([x == lab for x in ends])
            ax.scatter(f[sel, 0], f[sel, 2], s=14, label=f"{lab} ({sel.sum()})",
                       marker="o" if lab == "realised" else "x")
        if edges:
            for x in edges[0]:
                ax.axvline(x, color="0.85", lw=0.6, zorder=0)
            for y in edges[2]:
                ax.axhline(y, color="0.85", lw=0.6, zorder=0)
        lo, hi = f.min(axis=0), f.max(axis=0)
        ax.set_xlim(lo[0] - 0.1, hi[0] + 0.1)
        ax.set_ylim(lo[2] - 0.3, hi[2] + 0.3)
        ax.set_xlabel("θ (rad)")
        ax.set_ylabel("ρ: θ' between lift-off (-1) and vault (0)")
        ax.set_title(f"{s['name']} {s['sequence']}: called possible", fontsize=8)
        ax.legend(fontsize=6, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    raise SystemExit(main())
