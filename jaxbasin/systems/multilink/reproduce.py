"""The four-link walker's entry of ``jaxbasin reproduce`` (thesis §5.1, §2.4): the
push-recovery basin's max-Q and verified read-outs against a simulation search (full size
only). The seven-link walker has no entry.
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


def _push_recovery(quick: bool, out: Path) -> Outcome:
    """``benchmarks/push_recovery.py`` at its defaults (2048 episodes, batch 512, 8 random
    sequences per push): max-Q and verified read-outs against the simulation search."""
    from .plots import plot_push_basin
    from .push_recovery import learn_push_basin

    res = learn_push_basin(episodes=2048, batch=512, n_random=8)
    val = res["validation"]
    figures = [save_png(plot_push_basin(val), out, "push_recovery_basin.png")]
    checks = [Check("max Q > eps: precision vs pushes recovered in simulation",
                    val["precision"], 1.0, "", 1.0 - val["precision"]),
              at_least("max Q > eps: recall vs pushes recovered in simulation",
                       val["recall"], 0.95),
              at_least("verified read-out: precision vs pushes recovered in simulation",
                       val["verified_precision"], 0.85),
              Check("verified read-out: recall", val["verified_recall"], 1.0, "",
                    1.0 - val["verified_recall"])]
    numbers = {k: val[k] for k in ("precision", "recall", "iou", "verified_precision",
                                   "verified_recall", "verified_iou", "unsolved",
                                   "rollouts", "seconds")}
    numbers |= {"learned_cells": int(val["learned"].sum()),
                "reference_cells": int(val["reference"].sum()),
                "verified_cells": int(val["verified"].sum()),
                "verified_outside_reference": int((val["verified"] & ~val["reference"]).sum()),
                "episodes": res["episodes"], "learn_seconds": res["seconds"],
                "compile_seconds": res["compile_seconds"]}
    return Outcome(
        f"max Q > eps: precision {val['precision']:.3f}, recall {val['recall']:.3f}; verified: "
        f"precision {val['verified_precision']:.3f}, recall {val['verified_recall']:.3f} "
        f"({int(val['reference'].sum())} of {val['reference'].size} pushes recovered in "
        "simulation)", numbers, checks, None, figures,
        {"episodes": res["episodes"], "batch": res["batch"], "counts": list(res["counts"]),
         "eps": res["eps"], "n_random": 8, "seed": 0, **res["settings"]},
        "The reference is a search (greedy, constant and random torque sequences per push), "
        "a lower bound of the true basin: verified pushes outside it have witness "
        "trajectories and are the search's misses, which is why the verified precision is "
        "below 1 (8 such cells in benchmarks/RESULTS.md). max Q > eps over-states the basin: "
        "lean and hip velocity do not determine the 14-D state, so cells are credited by "
        "episodes that merely cross them (docs/multilink.md).")


PUSH_RECOVERY = Reproduction(
    "push-recovery", "§5.1 (push recovery)", "four-link walker: push-recovery basin",
    "§5.1, §2.4",
    "Thesis §5.1's basin read-out (max_a Q > eps, Conjecture 5.1) on a multibody walker: "
    "which pushes (torso lean, hip velocity) the four-link walker on Moreau time-stepping "
    "recovers from, against a direct simulation search.",
    "jaxbasin reproduce --only push-recovery (benchmarks/push_recovery.py: the same run "
    "with its markdown section)", _push_recovery, systems=("four-link",),
    full_only="about 3 min of learning and validation rollouts on 2 cores")

#: The entries of ``jaxbasin reproduce`` (``Problem.reproductions``).
REPRODUCTIONS = (PUSH_RECOVERY,)
