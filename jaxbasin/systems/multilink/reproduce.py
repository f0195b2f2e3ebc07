"""The four-link walker's entry of ``jaxbasin reproduce`` (thesis §5.1, §2.4): the
push-recovery basin's max-Q and verified read-outs against a table-free reference (full
size only). The seven-link walker has no entry.
"""

from __future__ import annotations

from pathlib import Path

from jaxbasin.problems.reproduce import (
    Check,
    Outcome,
    Reproduction,
    at_least,
    save_png,
)

#: The reference's budget in ``jaxbasin reproduce`` and ``benchmarks/push_recovery.py``:
#: every choice of the first 2 decisions, then a cross-entropy search of 3 × 16 sequences
#: on the pushes those miss (docs/multilink.md, "Push-recovery basin").
REFERENCE_BUDGET = {"first": 2, "ce_iterations": 3, "ce_population": 16, "ce_length": 15}


def _push_recovery(quick: bool, out: Path) -> Outcome:
    """``benchmarks/push_recovery.py`` at its defaults (2048 episodes, batch 512, the
    reference at ``REFERENCE_BUDGET``): max-Q and verified read-outs against the table-free
    reference (recovery: back in the standing set within 3 s, then held 3 s)."""
    from .plots import plot_push_basin
    from .push_recovery import learn_push_basin

    res = learn_push_basin(episodes=2048, batch=512, **REFERENCE_BUDGET)
    val = res["validation"]
    figures = [save_png(plot_push_basin(val), out, "push_recovery_basin.png")]
    checks = [Check("max Q > eps: precision vs the table-free reference",
                    val["precision"], 1.0, "", 1.0 - val["precision"]),
              Check("max Q > eps: recall vs the table-free reference",
                    val["recall"], 1.0, "", 1.0 - val["recall"]),
              at_least("verified read-out (3 s hold): precision vs the table-free reference "
                       "(below 1 only where the reference misses a witnessed recovery)",
                       val["verified_precision"], 0.95),
              Check("verified read-out (3 s hold): recall", val["verified_recall"], 1.0, "",
                    1.0 - val["verified_recall"])]
    numbers = {k: val[k] for k in ("precision", "recall", "iou", "verified_precision",
                                   "verified_recall", "verified_iou", "goal_precision",
                                   "goal_recall", "goal_not_held", "rollouts", "seconds")}
    ref = val["reference_info"]
    numbers |= {"learned_cells": int(val["learned"].sum()),
                "reference_cells": int(val["reference"].sum()),
                "reference_ce_cells": int(val["ce_found"].sum()),
                "reference_sequences": ref["sequences"],
                "reference_seconds": ref["seconds"],
                "verified_cells": int(val["verified"].sum()),
                "verified_outside_reference": val["verified_outside_reference"],
                "episodes": res["episodes"], "learn_seconds": res["seconds"],
                "compile_seconds": res["compile_seconds"]}
    return Outcome(
        f"max Q > eps: precision {val['precision']:.3f}, recall {val['recall']:.3f}; verified "
        f"(3 s hold): precision {val['verified_precision']:.3f}, recall "
        f"{val['verified_recall']:.3f} ({int(val['reference'].sum())} of "
        f"{val['reference'].size} pushes recovered by the table-free reference)",
        numbers, checks, None, figures,
        {"episodes": res["episodes"], "batch": res["batch"], "counts": list(res["counts"]),
         "eps": res["eps"], "seed": 0, "reference": REFERENCE_BUDGET, **res["settings"]},
        "The reference knows no table: every choice of the first decisions, then the standing "
        "controller, plus a cross-entropy search; each recovered push has a witness, so it "
        "lies inside the true basin, and verified pushes outside it (their witnesses are "
        "re-checked with the 3 s hold) are its misses. max Q > eps over-states the basin: "
        "lean and hip velocity do not determine the 14-D state, so cells are credited by "
        "episodes that merely cross them (docs/multilink.md).")


PUSH_RECOVERY = Reproduction(
    "push-recovery", "§5.1 (push recovery)", "four-link walker: push-recovery basin",
    "§5.1, §2.4",
    "Thesis §5.1's basin read-out (max_a Q > eps, Conjecture 5.1) on a multibody walker: "
    "which pushes (torso lean, hip velocity) the four-link walker on Moreau time-stepping "
    "recovers from (back in the standing set within 3 s, then held 3 s), against a "
    "table-free simulation search.",
    "jaxbasin reproduce --only push-recovery (benchmarks/push_recovery.py: the same run "
    "with its markdown section)", _push_recovery, systems=("four-link",),
    full_only="the table-free reference (13,776 sequences of up to 6 s), learning and the "
              "read-outs: roughly 12 CPU-minutes (estimated with ps under load), more wall "
              "time on a loaded machine "
              "(benchmarks/RESULTS.md)")

#: The entries of ``jaxbasin reproduce`` (``Problem.reproductions``).
REPRODUCTIONS = (PUSH_RECOVERY,)
