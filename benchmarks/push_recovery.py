# ruff: noqa: E501  (the printed markdown section keeps its lines)
"""Push-recovery basin of the four-link walker: learn, validate by direct simulation, draw.

    python benchmarks/push_recovery.py [--episodes N] [--batch B] [--random K] [--out DIR]

Learns with ``jaxbasin.learn.qlearning`` on ``push_recovery_task`` (issue 15, item 4b; see
docs/multilink.md), validates the basin on every cell centre against the greedy policy, the
five constant torque patterns and K random pattern sequences, prints a markdown section
(the section of benchmarks/RESULTS.md) and writes ``push_recovery.json``, the basin
figure and a stick-figure strip of one recovered push to DIR (default runs/push_recovery).
Machine and timings: printed with the section; compile time is reported apart.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=2048)
    ap.add_argument("--batch", type=int, default=512)
    ap.add_argument("--random", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="runs/push_recovery")
    ap.add_argument("--tolerance", type=float, default=None,
                    help="contact residual accepted (m/s); default PUSH_TOLERANCE (1e-5)")
    args = ap.parse_args()

    from jaxbasin.systems.multilink.dynamics import FourLinkWalker
    from jaxbasin.systems.multilink.plots import (
        plot_push_basin,
        plot_push_learning_curve,
        plot_stick_strip,
    )
    from jaxbasin.systems.multilink.push_recovery import (
        PUSH_TOLERANCE,
        learn_push_basin,
        pushed_state,
    )
    from jaxbasin.systems.multilink.simulate import simulate_multilink

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    res = learn_push_basin(episodes=args.episodes, batch=args.batch, seed=args.seed,
                              n_random=args.random,
                              tolerance=args.tolerance or PUSH_TOLERANCE)
    wall = time.perf_counter() - t0
    val = res["validation"]
    table_bytes = int(np.asarray(res["q"]).nbytes)
    record = {
        "episodes": res["episodes"], "batch": args.batch, "learn_seconds": res["seconds"],
        "compile_seconds": res["compile_seconds"], "episodes_per_s": res["episodes_per_s"],
        "validation_seconds": val["seconds"], "rollouts": val["rollouts"],
        "wall_seconds": wall, "precision": val["precision"], "recall": val["recall"],
        "iou": val["iou"], "learned_cells": int(val["learned"].sum()),
        "reference_cells": int(val["reference"].sum()),
        "greedy_cells": int(val["greedy"].sum()), "cells": int(val["learned"].size),
        "verified_cells": int(val["verified"].sum()),
        "verified_precision": val["verified_precision"],
        "verified_recall": val["verified_recall"], "verified_iou": val["verified_iou"],
        "verified_outside_reference": int((val["verified"] & ~val["reference"]).sum()),
        "unsolved_rollouts": val["unsolved"], "table_bytes": table_bytes,
        "settings": res["settings"], "counts": list(res["counts"]),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores",
    }
    (out / "push_recovery.json").write_text(json.dumps(record, indent=2, default=float))
    plot_push_basin(val).savefig(out / "push_recovery_basin.png", dpi=120)
    plot_push_learning_curve(res["curve"]).savefig(out / "push_recovery_curve.png", dpi=110)
    # one recovered push, drawn: the largest-velocity cell the greedy policy recovers
    w = FourLinkWalker()
    ll, vv = np.meshgrid(val["lean"], val["velocity"], indexing="ij")
    if val["greedy"].any():
        k = np.argmax(np.where(val["greedy"], np.abs(vv), -1.0))
        lean, vel = float(ll.ravel()[k]), float(vv.ravel()[k])
    else:
        lean, vel = 0.0, 0.2
    q, v = pushed_state(w, lean, vel)
    run = simulate_multilink(w, q, v, t_final=1.5)
    plot_stick_strip(run, w.contact_names).savefig(out / "four_link_push.png", dpi=110)

    s = res["settings"]
    print(f"""## Push-recovery basin of the four-link walker (issue 15, item 4b)

`python benchmarks/push_recovery.py --episodes {args.episodes} --batch {args.batch} --random {args.random} --tolerance {s['tolerance']:g}`
on {record['machine']} (shared with other jobs), JAX CPU float32.

Settings: cells {res['counts'][0]} × {res['counts'][1]} over torso lean {s['lean_range']} rad ×
hip velocity {s['velocity_range']} m/s; {s['actions']} actions (both hips at (-2, -1, 0, 1, 2) × 60 N m
over the holding PD); decision {s['steps_per_decision']} Moreau steps of {s['dt']} s, goal = no
fall contact for {s['horizon_decisions']} decisions ({s['horizon_decisions'] * s['steps_per_decision'] * s['dt']:.1f} s);
{s['sweeps']} Gauss–Seidel sweeps, residual tolerance {s['tolerance']:g} m/s; α {s['alpha']}, γ {s['gamma']}, ε {s['explore']}.
Table: {res['counts'][0] * res['counts'][1]} cells × {s['actions']} actions = {table_bytes} bytes (float32).

| quantity | value |
|---|---:|
| episodes learned | {record['episodes']} |
| learning time (s, excl. compile) | {record['learn_seconds']:.1f} |
| compile time (s) | {record['compile_seconds']:.1f} |
| episodes / s | {record['episodes_per_s']:.1f} |
| validation rollouts (greedy + 5 constant + {args.random} random per cell; + 5 verified) | {record['rollouts']} |
| validation time (s, incl. compile) | {record['validation_seconds']:.1f} |
| learned basin cells (max Q > eps) | {record['learned_cells']} / {record['cells']} |
| cells recovered in simulation (any sequence) | {record['reference_cells']} |
| cells the greedy policy recovers | {record['greedy_cells']} |
| max-Q precision (learned ∩ simulated / learned) | {record['precision']:.3f} |
| max-Q recall (learned ∩ simulated / simulated) | {record['recall']:.3f} |
| max-Q IoU | {record['iou']:.3f} |
| verified basin cells (some first action, then greedy, recovers) | {record['verified_cells']} / {record['cells']} |
| verified precision | {record['verified_precision']:.3f} |
| verified recall | {record['verified_recall']:.3f} |
| verified IoU | {record['verified_iou']:.3f} |
| verified cells outside the simulated reference (reference misses) | {record['verified_outside_reference']} |
| rollouts ended UNSOLVED | {record['unsolved_rollouts']} |
""")


if __name__ == "__main__":
    main()
