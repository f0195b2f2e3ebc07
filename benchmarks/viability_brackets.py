"""Where vibly's grid-point kernel lies between the optimistic and the pessimistic kernel of
a cell table on the same grid (issue 24, item 4; benchmarks/RESULTS.md, "Viability kernels
against vibly"; docs/viability.md).

    python benchmarks/viability_brackets.py [--systems slip,hovership] [--samples 16]
                                            [--out runs/viability-brackets]

For each system: vibly's kernel on its demo grid (``jaxbasin viability SYSTEM``), and the
cell table of the cells between consecutive grid points (``samples`` uniform points per
cell, every action grid point: ``jaxbasin.transitions.viability.cell_table``) read with
``viable_cells``: pessimistic (some action keeps every sampled successor in the set;
beyond the grid fails) and optimistic (some action keeps one; beyond the grid clips).
Reported: each kernel's extent on the state axis (its lowest and highest state: grid
points for vibly's, cell edges for the tables') and size. Writes ``OUT/brackets.json`` and
``OUT/brackets.png``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def brackets(system: str, samples: int) -> dict:
    from jaxbasin.problems import registry
    from jaxbasin.problems.viability import run_viability
    from jaxbasin.transitions.viability import cell_table, viable_cells

    plan = registry.get_with_plan(system, "viability").plan("viability")
    run = run_viability(system)
    (s,), actions = plan.grids(None, None)
    table = cell_table(plan.transition, (s,), actions, samples, float64=plan.float64)
    pes, _ = viable_cells(table, "pessimistic")
    opt, _ = viable_cells(table, "optimistic")
    k = run.arrays["kernel"]

    def extent(mask, lo, hi):
        return [float(lo[mask].min()), float(hi[mask].max())] if mask.any() else None

    row = {"system": system, "samples": samples, "grid_points": int(s.size),
           "cells": int(s.size - 1), "table_seconds": table.seconds,
           "vibly_kernel": {"points": int(k.sum()), "extent": extent(k, s, s)},
           "pessimistic": {"cells": int(pes.sum()), "extent": extent(pes, s[:-1], s[1:])},
           "optimistic": {"cells": int(opt.sum()), "extent": extent(opt, s[:-1], s[1:])},
           "pessimistic_inside_optimistic": bool(np.all(~pes | opt)),
           "load": list(os.getloadavg())}
    print(json.dumps(row), flush=True)
    return row | {"_arrays": (s, k, pes, opt)}


def plot(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.2 * len(rows), 3.2), constrained_layout=True)
    axes = np.atleast_1d(fig.subplots(1, len(rows)))
    for ax, row in zip(axes, rows, strict=True):
        s, k, pes, opt = row["_arrays"]
        for y, mask, lo, hi, name in ((2, opt, s[:-1], s[1:], "optimistic (cells)"),
                                      (1, k, s, s, "vibly (grid points)"),
                                      (0, pes, s[:-1], s[1:], "pessimistic (cells)")):
            for a, b in zip(lo[mask], hi[mask], strict=True):
                ax.plot([a, b if b > a else a + 0.5 * (s[1] - s[0])], [y, y], lw=8,
                        solid_capstyle="butt", color=f"C{y}")
            ax.text(s[0], y + 0.3, f"{name}: {int(mask.sum())}", fontsize=8)
        ax.set_yticks([])
        ax.set_ylim(-0.6, 2.8)
        ax.set_xlabel("state")
        ax.set_title(f"{row['system']}: kernels, K = {row['samples']} samples per cell",
                     fontsize=9)
    fig.savefig(path, dpi=130)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--systems", default="slip,hovership")
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--out", default="runs/viability-brackets")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = [brackets(system, args.samples) for system in args.systems.split(",")]
    plot(rows, out / "brackets.png")
    (out / "brackets.json").write_text(json.dumps(
        {"command": "python benchmarks/viability_brackets.py " + " ".join(
            sys.argv[1:] if argv is None else argv),
         "runs": [{k: v for k, v in r.items() if k != "_arrays"} for r in rows]},
        indent=2) + "\n")
    print(f"-> {out / 'brackets.json'}, {out / 'brackets.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
