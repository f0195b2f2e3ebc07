"""Replay actuated compass-walker episodes against scipy with events (issue 10's audit).

    .venv/bin/python benchmarks/replay_walker.py [--episodes 1500] [--seed 2]

Quantized PD swing-leg control (gain K in [10, 200], reference φ in [-0.7, -0.2], torque
K(φ_ref - φ) - 2√K φ' rounded to the nearest of the 19 levels on ±15, so it saturates
often) from random double-stance slice points, ten decisions of 0.3132 τ with four RK4 steps
each (the learning settings, float32), against ``tests/walker_oracle.py`` (solve_ivp DOP853,
rtol 1e-10, events with the enabling condition tested at the crossing). Prints the agreement
of the outcomes (GOAL / FAIL / RUNNING) and the disagreeing episodes. The test suite runs
the same replay on 200 episodes (tests/test_events_under_torque.py).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import walker_oracle as oracle  # noqa: E402

from jaxbasin.simulate import decision_step, initial_state  # noqa: E402
from jaxbasin.systems import RUNNING, CompassWalker  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1500)
    ap.add_argument("--seed", type=int, default=2)
    args = ap.parse_args()
    walker, horizon, n = CompassWalker(), 10, args.episodes
    levels = np.asarray(walker.torques)

    def pd(x, k, r, xp):
        torque = k * (r - x[..., 1]) - 2.0 * xp.sqrt(k) * x[..., 3]
        return xp.clip(xp.round((torque - levels[0]) / (levels[1] - levels[0])), 0,
                       len(levels) - 1).astype(xp.int32)

    rng = np.random.default_rng(args.seed)
    theta, dtheta = rng.uniform(0.05, 0.8, n), rng.uniform(-1.2, 0.0, n)
    gain, ref = rng.uniform(10.0, 200.0, n), rng.uniform(-0.7, -0.2, n)
    x0 = np.asarray(walker.slice_to_state(jnp.asarray(theta, jnp.float32),
                                          jnp.asarray(dtheta, jnp.float32)))

    @jax.jit
    def run(x0, gain, ref):
        def one(x, k, r):
            def body(st, _):
                return decision_step(walker, st, pd(st.x, k, r, jnp)), None
            st = jax.lax.scan(body, initial_state(x), None, length=horizon)[0]
            return st.status, st.t
        return jax.vmap(one)(x0, gain, ref)

    got, t_got = map(np.asarray, run(jnp.asarray(x0), jnp.asarray(gain, jnp.float32),
                                     jnp.asarray(ref, jnp.float32)))
    t0 = time.perf_counter()
    want, t_want = np.zeros(n, int), np.zeros(n)
    for i in range(n):
        y, t = x0[i].astype(float), 0.0
        for _ in range(horizon):
            status, y, dt = oracle.decision(y, levels[pd(y, gain[i], ref[i], np)],
                                            float(walker.interval))
            t += dt
            if status != RUNNING:
                break
        want[i], t_want[i] = status, t
    names = ("running", "goal", "fail")
    print(f"scipy: {time.perf_counter() - t0:.0f} s for {n} episodes")
    print("outcomes (scipy):", {names[k]: int((want == k).sum()) for k in range(3)})
    print("outcomes (jaxbasin):", {names[k]: int((got == k).sum()) for k in range(3)})
    print(f"agreement: {np.mean(got == want):.4f}")
    for i in np.flatnonzero(got != want):
        print(f"  #{i}: start ({theta[i]:.4f}, {dtheta[i]:.4f}), K {gain[i]:.1f}, "
              f"φ_ref {ref[i]:.3f}: scipy {names[want[i]]} at {t_want[i]:.4f}, jaxbasin "
              f"{names[got[i]]} at {t_got[i]:.4f}")


if __name__ == "__main__":
    main()
