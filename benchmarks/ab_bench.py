"""Interleaved A/B of ``jaxbasin bench SYSTEM`` from two source trees, in fresh processes.

    git worktree add /tmp/jaxbasin-before <commit>
    .venv/bin/python benchmarks/ab_bench.py /tmp/jaxbasin-before . --systems \\
        multi-surface-ball,compass-contact --rounds 3

Each round runs, for each system and each tree in turn, a fresh Python process that imports
``jaxbasin`` from that tree (checked: an editable install must not shadow it) and prints the
headline of ``jaxbasin bench SYSTEM --json``: episodes/s or decisions/s, the ratios to the
twins and the twins' own rates. Rounds alternate the trees, so a change of machine load
hits both alike (``benchmarks/ab.py`` does the same for the Q engine's ``learn``).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

CHILD = """
import contextlib, io, json, sys
sys.path.insert(0, {tree!r})
import jaxbasin
assert jaxbasin.__file__.startswith({tree!r}), jaxbasin.__file__
try:
    from jaxbasin.cli.main import main
except ImportError:  # trees from before the cli/ package
    from jaxbasin.cli import main
buf = io.StringIO()
with contextlib.redirect_stdout(buf):
    main(["bench", {system!r}, "--json"])
out = buf.getvalue()
rec = json.loads(out[min(i for i in (out.find("["), out.find(chr(123))) if i >= 0):])
rec = rec[0] if isinstance(rec, list) else rec
keys = ("episodes_per_s", "decisions_per_s", "instance_steps_per_s", "ratios", "baselines")
print(json.dumps({{k: rec[k] for k in keys if rec.get(k) is not None}}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trees", nargs="+", help="source trees (folders holding jaxbasin/)")
    ap.add_argument("--systems", default="multi-surface-ball,compass-contact")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    trees = [str(Path(t).resolve()) for t in args.trees]
    for system in args.systems.split(","):
        for r in range(args.rounds):
            for tree in trees:
                res = subprocess.run([sys.executable, "-c", CHILD.format(tree=tree,
                                                                        system=system)],
                                     capture_output=True, text=True, timeout=1800)
                line = (res.stdout.strip().splitlines() or [res.stderr[-400:]])[-1]
                print(f"{system} round {r + 1} {tree}: {line}", flush=True)


if __name__ == "__main__":
    main()
