"""float32 sine/cosine throughput on this backend: ``jnp.sin``/``jnp.cos`` vs
``jaxbasin.core.fastmath``, in one run.

    .venv/bin/python benchmarks/probes/trig.py

Each variant evaluates a (sin, cos) pair of a (65536,) array 200 times inside one compiled
``fori_loop`` (the result feeds the next iteration, so nothing is hoisted), like the vector
field inside the learner's substep loop. Prints values/s and the ratio; min of 15 runs.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core import fastmath

N_VALUES, N_ITER, RUNS = 65536, 200, 15


def seconds(pair) -> float:
    def run(x):
        def body(_, v):
            s, c = pair(v)
            return v + 1e-3 * (s + c)
        return jax.lax.fori_loop(0, N_ITER, body, x)

    f = jax.jit(run)
    x = jnp.asarray(np.random.default_rng(0).uniform(-1.6, 1.6, N_VALUES), jnp.float32)
    f(x).block_until_ready()
    best = float("inf")
    for _ in range(RUNS):
        t0 = time.perf_counter()
        f(x).block_until_ready()
        best = min(best, time.perf_counter() - t0)
    return best


def main():
    variants = {"jnp.sin, jnp.cos": lambda v: (jnp.sin(v), jnp.cos(v)),
                "fastmath.sincos": fastmath.sincos}
    rates = {name: N_VALUES * N_ITER / seconds(f) for name, f in variants.items()}
    for name, rate in rates.items():
        print(f"{name:18s} {rate / 1e6:8.0f} M pairs/s")
    print(f"ratio {rates['fastmath.sincos'] / rates['jnp.sin, jnp.cos']:.1f}x")


if __name__ == "__main__":
    main()
