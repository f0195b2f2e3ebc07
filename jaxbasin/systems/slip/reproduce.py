"""The SLIP runner's entry of ``jaxbasin reproduce``: vibly's kernel on its demo grids,
against vibly's own output (frozen in ``docs/results/vibly_slip.npz`` by
``benchmarks/vibly.py``; docs/viability.md).
"""

from __future__ import annotations

from pathlib import Path

from jaxbasin.problems.reproduce import Outcome, Reproduction, save_png


def _vibly_slip(quick: bool, out: Path) -> Outcome:
    """The kernel of ``jaxbasin viability slip`` against vibly's frozen output."""
    from jaxbasin.plots.viability import plot_viability
    from jaxbasin.problems.viability import frozen_comparison, run_viability

    run = run_viability("slip")
    numbers = {"kernel_states": run.summary["kernel_states"],
               "viable_pairs": run.summary["viable_pairs"],
               "transitions_per_s": run.summary["transitions_per_s"],
               "compile_s": run.summary["compile_s"]}
    checks, cmp, record, no_reference = frozen_comparison(run, "vibly_slip")
    if cmp is not None:
        numbers["vs_vibly"] = cmp
        numbers["vibly_transitions_per_s"] = record.get("pairs", 0) / \
            record.get("compute_Q_map_s", float("inf"))
    fig = save_png(plot_viability(run.arrays, ("normalized apex height s",
                                               "angle of attack a (rad)"),
                                  title="SLIP (vibly's demo grids): viable set, kernel and "
                                        "measure"), out, "viability.png")
    return Outcome(
        f"kernel {run.summary['kernel_states']} of {run.summary['states_total']} apex "
        f"heights, {run.summary['viable_pairs']:,} viable pairs, "
        f"{run.summary['transitions_per_s']:,.0f} transitions/s", numbers, checks,
        no_reference, [fig],
        {k: run.summary[k] for k in ("states", "actions", "conventions", "settings")})


VIBLY_SLIP = Reproduction(
    "vibly-slip", "vibly: SLIP demo",
    "vibly's SLIP runner: viability kernel and viable set against vibly's own output",
    "§5.1",
    "vibly (Heim & Spröwitz 2019): the viable set of apex height x angle of attack on one "
    "energy level, computed by brute force with scipy",
    "jaxbasin viability slip", _vibly_slip, systems=("slip",), quick_seconds=40)

#: The entries of ``jaxbasin reproduce`` (``Problem.reproductions``).
REPRODUCTIONS = (VIBLY_SLIP,)
