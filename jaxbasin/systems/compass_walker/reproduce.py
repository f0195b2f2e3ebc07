"""The compass walker's entries of ``jaxbasin reproduce``: the passive basin (thesis §5.2.1,
Fig. 5.5), the actuated basin with its learning curve and the PD comparison (Fig.
5.6–5.8), and its sweep over cell sizes (§7.2).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxbasin.problems.reproduce import (
    Check,
    Outcome,
    Reproduction,
    basin_checks,
    basin_scores,
    learn_numbers,
    learn_run,
    learn_settings,
    sweep_run,
)


def _walker_passive(quick: bool, out: Path) -> Outcome:
    """``jaxbasin learn compass-walker --passive``: scores against the simulated passive
    one-step basin (Fig. 5.5)."""
    exp, summary = learn_run("compass-walker", out, passive=True)
    return Outcome(
        basin_scores(summary), learn_numbers(summary),
        basin_checks("passive", summary, exp.setup.reference_name), None,
        summary["figures"], learn_settings(summary),
        "The passive basin is a thin band, narrower than the thesis grid's cells: the max-Q "
        "read-out credits every cell a basin trajectory passes through, so it over-states "
        "the band (low precision) and, with 10^4 episodes, misses part of it; the verified "
        "read-out (greedy rollouts, each point with a witness trajectory) lies inside it. "
        "docs/learning.md shows the figures.")


def _walker_actuated(quick: bool, out: Path) -> Outcome:
    """``jaxbasin learn compass-walker`` (``--quick``: 1.25·10^6 episodes): scores against
    the actuated bound, the PD basins' recall (Fig. 5.8) and how flat the learning curve
    ends (Fig. 5.7b)."""
    options = {"episodes": 1_250_000} if quick else {}
    exp, summary = learn_run("compass-walker", out, **options)
    checks = basin_checks("actuated", summary, "actuated bound", recall=0.95)
    # Fig. 5.8: "the reinforcement learning controller fills in a larger part of the
    # maximally obtainable region of attraction, especially for small gains"
    pd = summary.get("pd_basins", {})
    for gain, cmp in sorted(pd.items(), key=lambda kv: float(kv[0])):
        checks.append(Check(f"Fig. 5.8: recall of the PD basin, K = {float(gain):g}, against "
                            "the bound (simulated)", cmp["recall"], "actuated bound",
                            f"< the learned basin's recall {summary['recall']:.3f}", None,
                            bool(cmp["recall"] < summary["recall"])))
    curve = np.asarray(exp.result.curve, float)
    tail = max(1, len(curve) // 5)
    last, before = float(curve[-tail:].mean()), float(curve[-2 * tail:-tail].mean())
    change = abs(last - before) / max(abs(before), 1e-12)
    numbers = {**learn_numbers(summary),
               "pd_recall": {k: v["recall"] for k, v in pd.items()},
               "learning_curve": {"batches": len(curve), "last_fifth_mean": last,
                                  "relative_change_last_fifths": change}}
    return Outcome(
        f"{basin_scores(summary)}; PD recall "
        + ", ".join(f"K={float(k):g}: {v['recall']:.2f}" for k, v in sorted(
            pd.items(), key=lambda kv: float(kv[0])))
        + f"; learning curve flat to {100 * change:.1f} % over its last fifths",
        numbers, checks,
        "Fig. 5.7b (learning curve): no ground truth; the thesis itself only estimates the "
        "limit of the average reward (\"probably ... about 150\", §5.2.1), so we report how "
        "flat the curve ends (relative change between the last two fifths of the batches).",
        summary["figures"], learn_settings(summary),
        "Precision below 1 is the thesis's own observation (\"the boundaries ... are "
        "crossed\"): cells that straddle the bound's edge are credited, and credit diffuses "
        "through cells that are not Markov states of the 4-D dynamics; the verified "
        "read-out has witnesses and stays inside the bound. The sweep shows the over-"
        "statement shrinking as cells do.")


PASSIVE_BASIN = Reproduction(
    "walker-passive", "Fig. 5.5", "passive compass walker basin", "§5.2.1",
    "About 10^4 ten-step episodes without control reconstruct the passive walker's basin of "
    "attraction on the double-stance slice (Fig. 5.5b against Fig. 5.5a from Schwab and "
    "Wisse).", "jaxbasin learn compass-walker --passive", _walker_passive,
    systems=("compass-walker",))
ACTUATED_BASIN = Reproduction(
    "walker-actuated", "Fig. 5.6–5.8", "actuated compass walker: basin, learning curve, PD",
    "§5.2.1",
    "With 19 hip torques and 5·10^6 ten-step episodes \"most non-blue regions lie in the "
    "theoretical maximal basin of attraction. However, the boundaries of these region are "
    "crossed\" (diffusion through cells that straddle it); the learning curve \"seems to "
    "approach some limit\" (Fig. 5.7b); \"the reinforcement learning controller fills in a "
    "larger part of the maximally obtainable region of attraction, especially for small "
    "gains\" than PD control (Fig. 5.8).", "jaxbasin learn compass-walker", _walker_actuated,
    "1.25·10^6 episodes instead of 5·10^6 (19 rounds of 65536; the 24-cell grid gives the "
    "same IoU with 1.26·10^6, benchmarks/RESULTS.md)", ("compass-walker",),
    quick_seconds=49.0)
WALKER_SWEEP = Reproduction(
    "sweep-walker", "§7.2 (sweep)", "compass walker: basin against cell size", "§7.2",
    "Open question (as for the cubic sweep): does the reconstructed basin converge to the "
    "true one as cells shrink?", "jaxbasin sweep compass-walker",
    sweep_run("compass-walker", (12, 24), 1000), "grids 12, 24 instead of 12, 24, 36, 48",
    ("compass-walker",), quick_seconds=35.0)

#: The entries of ``jaxbasin reproduce`` (``Problem.reproductions``).
REPRODUCTIONS = (PASSIVE_BASIN, ACTUATED_BASIN, WALKER_SWEEP)
