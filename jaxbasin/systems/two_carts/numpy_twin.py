"""The hand-vectorized NumPy twin of the Moreau time-stepper on the two carts, and the
throughput measurement of ``jaxbasin bench two-carts`` (JAX against it, in the same run).

Both sides take ``steps`` Moreau midpoint steps (dt = 1 ms) of ``batch`` two-cart instances
(thesis parameters, random initial states with x1 >= 0, most of which hit the wall), with
the same prox solver: ``iterations`` Gauss-Seidel sweeps over the normal impulse (the carts
are frictionless, ``W_T = 0``: the time-stepper leaves the tangential rows out at trace
time, and so does the twin), warm-started from the previous step, the prox residual and the
UNSOLVED/freeze logic every step, in float32 on both sides. The figure is instance-steps per
second (batch × steps / wall seconds), the median of ``repeats`` runs after a warm-up; the
NumPy run is made right after each JAX run and ``paired_ratios`` are JAX/NumPy per pair, so
a change of machine load hits both sides of a pair alike. The JAX side is
``jax.jit(fori_loop(vmap(moreau_step)))`` with the system a ``jit`` argument, keeping only
the final state (no trajectory).

The twin is written for the two carts only (its mass matrix is diagonal and its contact
directions constant, which it uses, as any hand-vectorized code would).
``tests/test_timestepping.py`` checks it computes the JAX stepper's states.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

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
    algorithm of ``jaxbasin.simulate.timestepping`` for this system: the time-stepper
    leaves out the tangential rows of a frictionless system, ``Λ_T = 0``, and so does this
    twin). It computes in the dtype of the ``q``, ``v`` it is given."""

    def __init__(self, carts, dt: float, iterations: int, tolerance: float = 1e-5,
                 relaxation: float = 1.0, gap_tolerance: float = 1e-6):
        self.m1, self.m2 = float(carts.m1), float(carts.m2)
        self.k1, self.k2, self.e = float(carts.k1), float(carts.k2), float(carts.e_n)
        self.dt, self.iterations = dt, iterations
        self.tolerance, self.relaxation = tolerance, relaxation
        self.gap_tolerance = gap_tolerance

    def run(self, q, v, n_steps: int):
        """``n_steps`` steps from ``q``, ``v`` (n, 2); returns final ``(q, v, impulse_n)``."""
        dt, it = self.dt, self.iterations
        x1, x2 = q[:, 0].copy(), q[:, 1].copy()
        v1, v2 = v[:, 0].copy(), v[:, 1].copy()
        lam_n = np.zeros_like(x1)
        running = np.ones(x1.shape, bool)
        g_nn = 1.0 / self.m1  # Delassus W_Nᵀ M⁻¹ W_N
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
            closed = x1m <= self.gap_tolerance
            ln = np.where(closed, lam_n, 0.0)
            for _ in range(it):
                xi_n = g_nn * ln + c_n
                ln = np.where(closed, np.maximum(ln - r_n * xi_n, 0.0), 0.0)
            xi_n = g_nn * ln + c_n
            res = np.where(closed, np.abs(ln - np.maximum(ln - xi_n / g_nn, 0.0)) * g_nn, 0.0)
            v1e = v1f + ln / self.m1
            ok = running
            x1 = np.where(ok, x1m + half * v1e, x1)
            x2 = np.where(ok, x2m + half * v2f, x2)
            v1 = np.where(ok, v1e, v1)
            v2 = np.where(ok, v2f, v2)
            lam_n = np.where(ok, ln, lam_n)
            running = running & (res <= self.tolerance)  # False for NaN, as in JAX
        return np.stack([x1, x2], 1), np.stack([v1, v2], 1), lam_n


def jax_runner(carts, batch: int, n_steps: int, iterations: int):
    """A compiled ``f(carts, q0, v0) -> final TimeStepState`` for the batch and its compile
    time. The system is a ``jit`` argument (its parameters traced, as in a parameter sweep),
    not constants folded into the program."""
    import jax
    import jax.numpy as jnp

    from jaxbasin.simulate import timestepping as ts

    settings = ts.TimeStepSettings(dt=DT, iterations=iterations)

    @jax.jit
    def run(carts, q0, v0):
        step = jax.vmap(ts.make_step(carts, settings), in_axes=(0, None))
        s = jax.vmap(lambda q, v: ts.initial_state(carts, q, v))(q0, v0)
        return jax.lax.fori_loop(0, n_steps, lambda _, s: step(s, None), s)

    q0, v0 = initial_batch(batch)
    t0 = time.perf_counter()
    jax.block_until_ready(run(carts, jnp.asarray(q0), jnp.asarray(v0)))
    return run, time.perf_counter() - t0


def measure(batch: int, n_steps: int, iterations: int, repeats: int) -> dict:
    """JAX and NumPy instance-steps/s on ``batch`` instances (module docstring)."""
    import jax
    import jax.numpy as jnp

    from .dynamics import TwoCarts

    carts = TwoCarts()
    run, compile_s = jax_runner(carts, batch, n_steps, iterations)
    twin = NumpyTwoCarts(carts, DT, iterations)
    q0, v0 = initial_batch(batch)
    jq, jv = jnp.asarray(q0), jnp.asarray(v0)
    twin.run(q0, v0, min(n_steps, 50))  # warm-up
    jax_s, np_s = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(run(carts, jq, jv))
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
