"""The hovership's entry of ``jaxbasin reproduce``: vibly's kernel on its demo grids,
against vibly's own output (frozen in ``docs/results/vibly_hovership.npz`` by
``benchmarks/vibly.py``) and against the exact kernel x >= x* (docs/viability.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxbasin.problems.reproduce import Check, Outcome, Reproduction, save_png


def _vibly_hovership(quick: bool, out: Path) -> Outcome:
    """The kernel of ``jaxbasin viability hovership`` against vibly's frozen output and the
    closed-form edge."""
    from jaxbasin.plots.viability import plot_viability
    from jaxbasin.problems.viability import frozen_comparison, run_viability

    from .dynamics import Hovership

    run = run_viability("hovership")
    edge = Hovership().kernel_edge()
    grid = run.arrays["s_grid_0"]
    exact = grid >= edge
    wrong = int(np.sum(run.arrays["kernel"] != exact))
    checks = [Check("kernel = grid heights >= 2 - atanh(0.7)/0.75", wrong, 0,
                    "0 heights differ", float(wrong), wrong == 0)]
    numbers = {"kernel_states": run.summary["kernel_states"], "edge": edge,
               "transitions_per_s": run.summary["transitions_per_s"],
               "compile_s": run.summary["compile_s"]}
    vibly_checks, cmp, _, no_reference = frozen_comparison(run, "vibly_hovership")
    checks += vibly_checks
    if cmp is not None:
        numbers["vs_vibly"] = cmp
    fig = save_png(plot_viability(run.arrays, ("height x", "thrust a"),
                                  title="hovership (vibly's demo grids): viable set, "
                                        "kernel and measure"), out, "viability.png")
    return Outcome(
        f"kernel {run.summary['kernel_states']} of {grid.size} heights (x >= "
        f"{edge:.4f}: {int(exact.sum())}), {run.summary['transitions_per_s']:,.0f} "
        "transitions/s", numbers, checks, no_reference, [fig],
        {k: run.summary[k] for k in ("states", "actions", "conventions", "settings")})


VIBLY_HOVERSHIP = Reproduction(
    "vibly-hovership", "vibly: hovership demo",
    "vibly's hovership: viability kernel and viable set against vibly's own output",
    "§5.1",
    "vibly (Heim & Spröwitz 2019): the kernel is the heights from which full thrust holds, "
    "x >= 2 - atanh(0.7)/0.75",
    "jaxbasin viability hovership", _vibly_hovership, systems=("hovership",),
    quick_seconds=20)

#: The entries of ``jaxbasin reproduce`` (``Problem.reproductions``).
REPRODUCTIONS = (VIBLY_HOVERSHIP,)
