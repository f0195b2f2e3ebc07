"""Interleaved A/B of the learner from two source trees (e.g. two commits), in fresh processes.

    git worktree add /tmp/jaxbasin-before <commit>
    .venv/bin/python benchmarks/ab.py /tmp/jaxbasin-before . [--rounds 3] [--episodes N]

Each round runs, for each tree in turn, a fresh Python process that imports ``jaxbasin`` from
that tree and times ``learn`` on a bench setup (``jaxbasin.problems.bench.bench_setup``, or
``jaxbasin.bench.bench_setup`` in a tree from before that module moved: the thesis compass
walker, or ``--system cubic``; ``--batch`` to change B) four times, printing the
best episodes/s of the four (compile excluded). On this shared 2-core machine interference
only ever slows a run, so the best of several runs and rounds that alternate A and B are what
to compare; a single pair of runs is not. The learned basin size is printed too: two
formulations of the same engine should agree on it.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

CHILD = """
import json, sys
sys.path.insert(0, {tree!r})
import jaxbasin
assert jaxbasin.__file__.startswith({tree!r}), jaxbasin.__file__
import importlib, os
# jaxbasin.problems.bench from issue 23 on, jaxbasin.bench before; chosen by the tree's files
# (not by try/except: an editable install would find the module in the installed tree)
new = os.path.exists(os.path.join({tree!r}, "jaxbasin", "problems", "bench.py"))
bench = importlib.import_module("jaxbasin.problems.bench" if new else "jaxbasin.bench")
assert bench.__file__.startswith({tree!r}), bench.__file__
bench_setup = bench.bench_setup
from jaxbasin.learn.qlearning import learn
setup = bench_setup({system!r}, {batch})
runs = [learn(setup.task, setup.cfg, {episodes}, seed=0) for _ in range(4)]
best = max(runs, key=lambda r: r.episodes_per_s)
print(json.dumps({{"episodes_per_s": best.episodes_per_s, "steps": best.steps,
                  "basin_cells": int((best.q[0].max(-1) > setup.cfg.eps).sum())}}))
"""


def run_tree(tree: str, episodes: int, batch: int, system: str) -> dict:
    code = CHILD.format(tree=str(Path(tree).resolve()), episodes=episodes, batch=batch,
                        system=system)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trees", nargs="+", help="source trees (folders holding jaxbasin/)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--episodes", type=int, default=1 << 21)
    ap.add_argument("--batch", type=int, default=65536)
    ap.add_argument("--system", default="compass-walker", choices=("compass-walker", "cubic"),
                    help="the bench setup to learn (cubic: the controlled cubic system)")
    args = ap.parse_args()
    best = {t: 0.0 for t in args.trees}
    for r in range(args.rounds):
        for tree in args.trees:
            rec = run_tree(tree, args.episodes, args.batch, args.system)
            best[tree] = max(best[tree], rec["episodes_per_s"])
            print(f"round {r + 1} {tree}: {rec['episodes_per_s']:,.0f} episodes/s "
                  f"({rec['steps']} steps, basin {rec['basin_cells']} cells)", flush=True)
    base = best[args.trees[0]]
    for tree, eps in best.items():
        print(f"best {tree}: {eps:,.0f} episodes/s ({eps / base:.2f}x the first)")


if __name__ == "__main__":
    main()
