"""The decision alone: the vmapped JAX ``decision_step`` against the numba twin's ``decide``
on the same states, alternating, in one process.

    .venv/bin/python benchmarks/probes/numba_decision.py [--batch 65536] [--rounds 5]

States: the thesis walker's learning window (θ ∈ [0, 1] on the double-stance slice,
θ' ∈ [−1.5, 0]), random torque levels. JAX: one jitted vmapped ``decision_step`` (both
cores); numba: ``decide`` on tiles of 256 states, one after another from Python (one core;
the calls' overhead, a few µs each, included). Printed per round: ms per batch of each,
and the load.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.simulate.decision import decision_step
from jaxbasin.simulate.hybrid import initial_state
from jaxbasin.systems.compass_walker.dynamics import CompassWalker
from jaxbasin.systems.compass_walker.numba_twin import numba_decision


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=65536)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    w = CompassWalker()
    rng = np.random.default_rng(1)
    n = args.batch
    th = rng.uniform(0, 1, n).astype(np.float32)
    dth = rng.uniform(-1.5, 0, n).astype(np.float32)
    x0 = np.asarray(w.slice_to_state(jnp.asarray(th), jnp.asarray(dth))).T.copy()  # (4, n)
    a = rng.integers(0, len(w.torques), n).astype(np.int32)
    u = np.asarray(w.actions)[a].astype(np.float32)
    step = jax.jit(lambda w, x, a: jax.vmap(
        lambda x_, a_: decision_step(w, initial_state(x_), a_).x)(x, a))
    xj, aj = jnp.asarray(x0.T), jnp.asarray(a)
    step(w, xj, aj).block_until_ready()
    numba_decision(w, x0[:, :256], u[:256])
    for r in range(args.rounds):
        load = open("/proc/loadavg").read().split()[0]
        t0 = time.perf_counter()
        step(w, xj, aj).block_until_ready()
        t_jax = time.perf_counter() - t0
        t0 = time.perf_counter()
        for k in range(0, n, 256):
            numba_decision(w, x0[:, k:k + 256], u[k:k + 256])
        t_nb = time.perf_counter() - t0
        print(f"round {r + 1}: JAX {1e3 * t_jax:.1f} ms, numba (one core, tiles of 256) "
              f"{1e3 * t_nb:.1f} ms per {n} decisions, JAX/numba time {t_jax / t_nb:.2f} "
              f"(load {load})", flush=True)


if __name__ == "__main__":
    main()
