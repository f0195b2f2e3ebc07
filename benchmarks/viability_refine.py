"""The viability kernel as the grids refine: vibly's demo grids, then 10x and 100x its
pair count (each axis refined by sqrt(10) and 10), which vibly's one-solve_ivp-per-pair map
cannot afford (issue 24, item 4; benchmarks/RESULTS.md, "Viability kernels against vibly").

    python benchmarks/viability_refine.py [--systems slip,hovership] [--factors 1,10,100]
                                          [--out runs/viability-refine]

For each system and factor F: the kernel of ``jaxbasin viability SYSTEM`` on round(N
sqrt(F)) states x round(M sqrt(F)) actions (N x M: vibly's demo grid), with the system's
conventions. Reported per run: the pairs, the map's time (compilation excluded) and rate,
the kernel's extent (the lowest and highest kernel state, and the share of the state
axis's points in the kernel) and the viable set's share of the state x action box. Writes
``OUT/refine.json`` and ``OUT/refine.png`` (the kernel's share and the viable set's share
against the pair count).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def refine(system: str, factors) -> list[dict]:
    from jaxbasin.problems import registry
    from jaxbasin.problems.viability import run_viability

    plan = registry.get_with_plan(system, "viability").plan("viability")
    (s0,), (a0,) = plan.grids(None, None)
    rows = []
    for f in factors:
        n_s, n_a = round(s0.size * math.sqrt(f)), round(a0.size * math.sqrt(f))
        run = run_viability(system, n_s, n_a)
        k, q_v = run.arrays["kernel"], run.arrays["Q_V"]
        s = run.arrays["s_grid_0"]
        row = {"system": system, "factor": f, "states": n_s, "actions": n_a,
               "pairs": run.summary["pairs"], "map_s": run.summary["map_s"],
               "compile_s": run.summary["compile_s"],
               "transitions_per_s": run.summary["transitions_per_s"],
               "kernel_share": float(k.mean()), "viable_share": float(q_v.mean()),
               "kernel_low": float(s[k].min()) if k.any() else None,
               "kernel_high": float(s[k].max()) if k.any() else None,
               "load": list(os.getloadavg())}
        print(json.dumps(row), flush=True)
        rows.append(row)
    return rows


def plot(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 3.4), constrained_layout=True)
    axes = fig.subplots(1, 2)
    for system in sorted({r["system"] for r in rows}):
        rs = [r for r in rows if r["system"] == system]
        pairs = [r["pairs"] for r in rs]
        axes[0].semilogx(pairs, [r["kernel_share"] for r in rs], "o-", label=system)
        axes[1].semilogx(pairs, [r["viable_share"] for r in rs], "o-", label=system)
    axes[0].set_title("kernel: share of the state grid", fontsize=10)
    axes[1].set_title("viable set: share of state x action", fontsize=10)
    for ax in axes:
        ax.set_xlabel("grid pairs (vibly's demo grid, 10x, 100x)")
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=130)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--systems", default="slip,hovership")
    ap.add_argument("--factors", default="1,10,100")
    ap.add_argument("--out", default="runs/viability-refine")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    factors = [float(v) for v in args.factors.split(",")]
    rows = []
    for system in args.systems.split(","):
        rows += refine(system, factors)
    (out / "refine.json").write_text(json.dumps({"command": "python benchmarks/"
                                                 "viability_refine.py " + " ".join(
                                                     sys.argv[1:] if argv is None else argv),
                                                 "runs": rows}, indent=2) + "\n")
    plot(rows, out / "refine.png")
    print(f"-> {out / 'refine.json'}, {out / 'refine.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
