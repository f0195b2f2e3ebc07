"""The multi-surface ball's entry of ``jaxbasin reproduce``: the M-tables of the cycle
2→3→1→2, connected (Algorithm 6.2), for both restitution laws, against the exact switch
intervals and the thesis's printed heights (§6.2.2, Fig. 6.9, 6.12, 6.13).
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

from jaxbasin.problems.reproduce import (
    Check,
    Outcome,
    Reproduction,
    within,
)


def _connect(quick: bool, out: Path) -> Outcome:
    """The cycle 2→3→1→2 connected, velocity and height laws (``--quick``: closed-form
    flights): switch heights and verdict against the exact ones (Fig. 6.9, 6.12, 6.13)."""
    from .connect import MultiSurfaceSetup, parse_sequence
    from .connect_run import cache_dir, run_connect
    from .exact import analytic_switch_intervals

    sequence = (2, 3, 1, 2)
    pairs = parse_sequence(sequence, True)
    checks, numbers, figures, settings = [], {}, [], {}
    thesis = (4.8, 6.0, 4.8)  # Fig. 6.9's printed minimum switch heights
    for law in ("velocity", "height"):
        # --quick: flights in closed form (the M engine compiles in a third of the time)
        setup = MultiSurfaceSetup(law=law,
                                  transition="closed_form" if quick else "integrator")
        folder = out / law
        shutil.rmtree(cache_dir(folder, setup), ignore_errors=True)  # learn, time it
        res = run_connect(setup, sequence, True, folder, figures=(law == "velocity"))
        oracle = analytic_switch_intervals(setup.restitutions, setup.levels, pairs, True, law,
                                           setup.h_max)
        cell = setup.h_max / setup.n_cells
        for k, row in enumerate(res["subtasks"]):
            name = f"{law} law, M{row['from']}->{row['to']}"
            reduced = oracle["reduced"][k]
            checks.append(within(f"{name}: min switch height, connected (Fig. 6.9) vs exact",
                                 row["min_switch_height"],
                                 reduced[0] if reduced else math.nan, cell,
                                 f"one cell = {cell:.3g}"))
            checks.append(within(f"{name}: min switch height, alone vs exact (L1 or L2)",
                                 row["min_switch_height_disconnected"], oracle["goal"][k][0],
                                 cell, f"one cell = {cell:.3g}"))
            if law == "height":
                checks.append(within(f"{name}: vs the thesis's printed {thesis[k]:g}",
                                     row["min_switch_height"], thesis[k], cell,
                                     f"one cell = {cell:.3g}"))
        checks.append(Check(f"{law} law: verdict of the cycle 2-3-1-2 (Algorithm 6.2)",
                            res["verdict"], "possible" if oracle["possible"] else "impossible",
                            "equal", None,
                            res["verdict"] == ("possible" if oracle["possible"] else
                                               "impossible")))
        numbers[law] = {"verdict": res["verdict"], "passes": res["passes"],
                        "min_switch_heights": [r["min_switch_height"] for r in res["subtasks"]],
                        "exact": [r[0] if r else None for r in oracle["reduced"]],
                        "learned": res["learned"], "mtable_bytes": res["mtable_bytes"]}
        # connect also draws Fig. 6.5, which the bouncing-ball entry shows: not twice
        figures += [f for f in res["figures"] if Path(f).name != "bouncing_ball.png"]
        settings[law] = res["settings"]
    heights = {law: "/".join(f"{h:.2f}" for h in numbers[law]["min_switch_heights"])
               for law in numbers}
    return Outcome(
        f"cycle 2→3→1→2 {numbers['velocity']['verdict']}; min switch heights "
        f"{heights['velocity']} (velocity law; exact 3.84/6.00/3.84), {heights['height']} "
        "(height law; thesis 4.8/6.0/4.8)",
        numbers, checks,
        None,
        figures, settings)


CYCLE_CONNECTIVITY = Reproduction(
    "multi-surface", "Fig. 6.9, 6.12, 6.13", "multi-surface ball: M-tables and connectivity",
    "§6.2.2",
    "The cycle 2→3→1→2 can be repeated forever (the restitutions' product is 1); connected, "
    "its minimum switch heights are 4.8 / 6.0 / 4.8 instead of L1 = 3 for the single shifts "
    "(Fig. 6.9), which shrinks the basins (Fig. 6.12 theory, 6.13 simulation).",
    "jaxbasin connect multi-surface-ball --sequence 2,3,1,2 --cyclic && jaxbasin connect "
    "multi-surface-ball --sequence 2,3,1,2 --cyclic --restitution-law height", _connect,
    "M-tables learned with closed-form apex-to-apex flights (--transition closed_form) "
    "instead of the integrator's (the switch-basin figure still simulates)",
    ("multi-surface-ball",), quick_seconds=45.0)

#: The entries of ``jaxbasin reproduce`` (``Problem.reproductions``).
REPRODUCTIONS = (CYCLE_CONNECTIVITY,)
