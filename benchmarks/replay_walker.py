"""Replay actuated compass-walker episodes against scipy with events (issue 10's audit).

    .venv/bin/python benchmarks/replay_walker.py [--episodes 1500] [--seed 2]

Quantized PD swing-leg control (gain K in [10, 200], reference φ in [-0.7, -0.2], torque
K(φ_ref - φ) - 2√K φ' rounded to the nearest of the 19 levels on ±15, so it saturates
often) from random double-stance slice points, ten decisions of 0.3132 τ with four RK4 steps
each (the learning settings, float32), against ``tests/walker_oracle.py`` (solve_ivp DOP853,
rtol 1e-10, events with the enabling condition tested at the crossing). Prints the agreement
of the outcomes (GOAL / FAIL / RUNNING) and the disagreeing episodes. The test suite runs
the same replay (``tests/walker_replay.py``) on 200 episodes
(tests/test_events_under_torque.py).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import walker_replay  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1500)
    ap.add_argument("--seed", type=int, default=2)
    args = ap.parse_args()
    t0 = time.perf_counter()
    r = walker_replay.replay(args.episodes, args.seed)
    got, want, n = r["got"], r["want"], args.episodes
    names = ("running", "goal", "fail")
    print(f"{time.perf_counter() - t0:.0f} s for {n} episodes (both ways)")
    print("outcomes (scipy):", {names[k]: int((want == k).sum()) for k in range(3)})
    print("outcomes (jaxbasin):", {names[k]: int((got == k).sum()) for k in range(3)})
    print(f"agreement: {np.mean(got == want):.4f}")
    for i in np.flatnonzero(got != want):
        print(f"  #{i}: start ({r['theta'][i]:.4f}, {r['dtheta'][i]:.4f}), K {r['gain'][i]:.1f}, "
              f"φ_ref {r['ref'][i]:.3f}: scipy {names[want[i]]} at {r['t_want'][i]:.4f}, "
              f"jaxbasin {names[got[i]]} at {r['t_got'][i]:.4f}")


if __name__ == "__main__":
    main()
