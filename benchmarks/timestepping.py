"""Throughput of the Moreau time-stepper on the two carts: vmapped jitted JAX against a
hand-vectorized NumPy twin of the same algorithm, in the same run.

    python benchmarks/timestepping.py [--batch 4096 16384] [--steps 1000] [--repeats 5]
                                      [--iterations 50 1] [--json]

Both sides take ``--steps`` Moreau midpoint steps (dt = 1 ms) of ``--batch`` two-cart
instances (thesis parameters, random initial states with x1 >= 0, most of which hit the
wall), with the same prox solver: ``iterations`` Gauss-Seidel sweeps over the normal and
the (frictionless, null) tangential impulse, warm-started from the previous step, the prox
residual and the UNSOLVED/freeze logic every step. The figure is instance-steps per second
(batch × steps / wall seconds), the median of ``--repeats`` runs after a warm-up; the NumPy
run is made right after each JAX run and ``paired_ratios`` are JAX/NumPy per pair, so a
change of machine load hits both sides of a pair alike. The JAX side is
``jax.jit(fori_loop(vmap(moreau_step)))``, keeping only the final state (no trajectory).

The NumPy twin lives here, beside the other benchmark baselines (``benchmarks/baselines.py``),
not in the package: it is a measuring stick, not library code, and it is written for the two
carts only (its mass matrix is diagonal and its contact directions constant, which it uses,
as any hand-vectorized code would). ``tests/test_timestepping.py`` checks it computes the JAX
stepper's states.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

if __package__ in (None, ""):  # run as a script from a checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

ITERATIONS = 50  # the time-stepper's default sweeps
DT = 1e-3


def initial_batch(n: int, seed: int = 0, dtype=np.float32):
    """``(q0 (n, 2), v0 (n, 2))``: x1 in [0, 0.3], x2 in [-0.3, 0.3] m, v in [-0.3, 0.3]."""
    rng = np.random.default_rng(seed)
    q = np.stack([rng.uniform(0.0, 0.3, n), rng.uniform(-0.3, 0.3, n)], axis=1)
    v = rng.uniform(-0.3, 0.3, (n, 2))
    return q.astype(dtype), v.astype(dtype)


class NumpyTwoCarts:
    """Moreau midpoint steps of a batch of two-cart systems, NumPy over the batch (the
    algorithm of ``jaxbasin.simulate.timestepping`` for this system)."""

    def __init__(self, carts, dt: float, iterations: int, tolerance: float = 1e-5,
                 relaxation: float = 1.0):
        self.m1, self.m2 = float(carts.m1), float(carts.m2)
        self.k1, self.k2, self.e = float(carts.k1), float(carts.k2), float(carts.e_n)
        self.dt, self.iterations = dt, iterations
        self.tolerance, self.relaxation = tolerance, relaxation

    def run(self, q, v, n_steps: int):
        """``n_steps`` steps from ``q``, ``v`` (n, 2); returns final ``(q, v, impulse_n)``."""
        dt, it = self.dt, self.iterations
        x1, x2 = q[:, 0].copy(), q[:, 1].copy()
        v1, v2 = v[:, 0].copy(), v[:, 1].copy()
        lam_n = np.zeros_like(x1)
        lam_t = np.zeros_like(x1)
        running = np.ones(x1.shape, bool)
        g_nn = 1.0 / self.m1  # Delassus W_Nᵀ M⁻¹ W_N; W_T = 0 so G_TT = G_NT = 0
        r_n = self.relaxation / g_nn
        half = 0.5 * dt
        for _ in range(n_steps):
            x1m = x1 + half * v1
            x2m = x2 + half * v2
            stretch = x2m - x1m
            f1 = -self.k1 * x1m + self.k2 * stretch
            f2 = -self.k2 * stretch
            v1f = v1 + dt * f1 / self.m1
            v2f = v2 + dt * f2 / self.m2
            c_n = v1f + self.e * v1
            closed = x1m <= 0
            ln = np.where(closed, lam_n, 0.0)
            lt = np.where(closed, lam_t, 0.0)
            for _ in range(it):
                xi_n = g_nn * ln + c_n
                ln = np.where(closed, np.maximum(ln - r_n * xi_n, 0.0), 0.0)
                # the null tangential direction: ξ_T = 0, so the prox keeps Λ_T in [-0, 0]
                lt = np.where(closed, np.clip(lt, -0.0 * ln, 0.0 * ln), 0.0)
            xi_n = g_nn * ln + c_n
            res = np.where(closed, np.abs(ln - np.maximum(ln - r_n * xi_n, 0.0)) / r_n, 0.0)
            v1e = v1f + ln / self.m1
            ok = running
            x1 = np.where(ok, x1m + half * v1e, x1)
            x2 = np.where(ok, x2m + half * v2f, x2)
            v1 = np.where(ok, v1e, v1)
            v2 = np.where(ok, v2f, v2)
            lam_n = np.where(ok, ln, lam_n)
            lam_t = np.where(ok, lt, lam_t)
            running = running & ~(res > self.tolerance)
        return np.stack([x1, x2], 1), np.stack([v1, v2], 1), lam_n


def jax_runner(carts, batch: int, n_steps: int, iterations: int):
    """A compiled ``f(q0, v0) -> final TimeStepState`` for the batch (compile excluded)."""
    import jax
    import jax.numpy as jnp

    from jaxbasin.simulate import timestepping as ts

    settings = ts.TimeStepSettings(dt=DT, iterations=iterations)
    step = jax.vmap(ts.make_step(carts, settings), in_axes=(0, None))

    @jax.jit
    def run(q0, v0):
        s = jax.vmap(lambda q, v: ts.initial_state(carts, q, v))(q0, v0)
        return jax.lax.fori_loop(0, n_steps, lambda _, s: step(s, None), s)

    q0, v0 = initial_batch(batch)
    t0 = time.perf_counter()
    jax.block_until_ready(run(jnp.asarray(q0), jnp.asarray(v0)))
    return run, time.perf_counter() - t0


def bench(batch: int, n_steps: int, iterations: int, repeats: int) -> dict:
    import jax
    import jax.numpy as jnp

    from jaxbasin.systems.two_carts import TwoCarts

    carts = TwoCarts()
    run, compile_s = jax_runner(carts, batch, n_steps, iterations)
    twin = NumpyTwoCarts(carts, DT, iterations)
    q0, v0 = initial_batch(batch)
    jq, jv = jnp.asarray(q0), jnp.asarray(v0)
    twin.run(q0, v0, min(n_steps, 50))  # warm-up
    jax_s, np_s = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(run(jq, jv))
        jax_s.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        twin.run(q0, v0, n_steps)
        np_s.append(time.perf_counter() - t0)
    work = batch * n_steps
    return {
        "batch": batch, "steps": n_steps, "iterations": iterations,
        "jax_compile_s": round(compile_s, 2),
        "jax_instance_steps_per_s": work / statistics.median(jax_s),
        "numpy_instance_steps_per_s": work / statistics.median(np_s),
        "paired_ratios": [round(n / j, 2) for j, n in zip(jax_s, np_s, strict=True)],
        "median_ratio": round(statistics.median(n / j for j, n in zip(jax_s, np_s,
                                                                       strict=True)), 2),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, nargs="+", default=[4096, 16384])
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--iterations", type=int, nargs="+", default=[ITERATIONS, 1])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    for name in ("steps", "repeats"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name} must be >= 1, got {getattr(args, name)}")
    if min(args.batch) < 1 or min(args.iterations) < 1:
        raise ValueError("--batch and --iterations must be >= 1")
    import jax

    rows = [bench(b, args.steps, it, args.repeats) for it in args.iterations
            for b in args.batch]
    info = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
            "jax": jax.__version__, "numpy": np.__version__, "rows": rows}
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        print(f"# {info['machine']}, {info['cpus']} CPUs, jax {info['jax']}, "
              f"numpy {info['numpy']}")
        for r in rows:
            print(f"iterations {r['iterations']:3d} batch {r['batch']:6d}: JAX "
                  f"{r['jax_instance_steps_per_s']:.3g}/s, NumPy "
                  f"{r['numpy_instance_steps_per_s']:.3g}/s, ratio {r['median_ratio']} "
                  f"(pairs {r['paired_ratios']}; compile {r['jax_compile_s']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
