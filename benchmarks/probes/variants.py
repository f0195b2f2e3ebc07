"""Compass-walker rollout throughput (no learning) for a few formulations, in one run.

    .venv/bin/python benchmarks/probes/variants.py [--quick]

Every variant runs ``horizon`` = 10 decisions of the thesis walker (γ = 0.009, interval
0.3132 τ, 4 RK4 substeps each, random torques from the 19 thesis levels) for B episodes
started on the double-stance slice, inside one ``jit`` (``lax.scan`` over decisions), and
reports episodes/s = B / (seconds per rollout). Variants:

- ``lib (B,4)``: the library's ``decision_step`` vmapped over states (B, 4) — what
  ``jaxbasin.learn`` runs;
- ``lib (4,B)``: the same with states stored (4, B), ``vmap(in_axes=1)``;
- ``lib f64``: the library in float64;
- ``rk4 vmap``: ``rk4_step`` of the vector field vmapped over (B, 4), no events, no
  terminal tests (an upper bound for any event handling);
- ``rk4 (4,B) fori / scan / unrolled``: the same written on component arrays (4, B) with the
  substep loop as ``fori_loop``, ``scan`` or a Python loop;
- ``rk4+linear events``: component arrays plus terminal tests and the NumPy baseline's
  linear-interpolation heel-strike detection (frozen with ``where``), i.e. the NumPy
  baseline's arithmetic in JAX.

It also counts floating-point operations per RK4 substep (by hand and by XLA's
``cost_analysis``) and compares the achieved rate with a float32 matmul's FLOP/s in NumPy
(a rough peak of these cores). Prints a markdown table.
"""

from __future__ import annotations

import argparse
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.simulate.decision import decision_step
from jaxbasin.simulate.hybrid import SimState, initial_state, rk4_step
from jaxbasin.systems.compass_walker.dynamics import CompassWalker

HORIZON = 10


def timeit(fn, *args, min_seconds=0.6, max_calls=50):
    """Median seconds per call of a compiled ``fn`` (after one warm call)."""
    jax.block_until_ready(fn(*args))
    times = []
    t_start = time.perf_counter()
    while len(times) < 3 or (time.perf_counter() - t_start < min_seconds
                             and len(times) < max_calls):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def starts(walker, b, dtype):
    rng = np.random.default_rng(0)
    th = rng.uniform(0.0, 1.0, b).astype(dtype)
    dth = rng.uniform(-1.5, 0.0, b).astype(dtype)
    x = np.asarray(walker.slice_to_state(jnp.asarray(th), jnp.asarray(dth)))
    a = rng.integers(0, len(walker.torques), (HORIZON, b)).astype(np.int32)
    return x.astype(dtype), a


# -- variants -----------------------------------------------------------------------------
def lib_rollout(walker, layout="B4"):
    axes = 0 if layout == "B4" else SimState(1, 0, 0, 0, 0)

    def run(x, actions):
        if layout == "B4":
            st = jax.vmap(initial_state)(x)
        else:
            st = jax.vmap(initial_state, in_axes=1, out_axes=axes)(x)
        step = jax.vmap(lambda s, a: decision_step(walker, s, a), in_axes=(axes, 0),
                        out_axes=axes)

        def body(st, a):
            return step(st, a), None

        st, _ = jax.lax.scan(body, st, actions)
        return st.x, st.status

    return jax.jit(run)


def field_components(walker, x, u):
    th, ph, dth, dph = x[0], x[1], x[2], x[3]
    s = jnp.sin(th - walker.slope)
    c = jnp.cos(th - walker.slope)
    return jnp.stack([dth, dph, s, s + jnp.sin(ph) * (dth * dth - c) + u])


def rk4_vmap_rollout(walker):
    h = walker.interval / walker.substeps

    def run(x, actions):
        def one(x, a):
            u = walker.actions[a].astype(x.dtype)
            f = lambda y: walker.vector_field(y, u, 0)  # noqa: E731
            return jax.lax.fori_loop(0, walker.substeps,
                                     lambda _, y: rk4_step(f, y, jnp.asarray(h, y.dtype)), x)

        def body(x, a):
            return jax.vmap(one)(x, a), None

        x, _ = jax.lax.scan(body, x, actions)
        return x

    return jax.jit(run)


def rk4_components_rollout(walker, loop="fori", events=False):
    """States (4, B); ``loop`` 'fori', 'scan' or 'unrolled'; ``events``: terminal tests and
    linear heel-strike detection with freezing (the NumPy baseline's arithmetic)."""
    h = walker.interval / walker.substeps

    def substep(carry, u):
        x, f0, status = carry
        hh = jnp.asarray(h, x.dtype)
        f = lambda y: field_components(walker, y, u)  # noqa: E731
        x1 = rk4_step(f, x, hh, k1=f0)
        if not events:
            return x1, f(x1), status
        g0 = 2 * x[0] - x[1]
        g1 = 2 * x1[0] - x1[1]
        ev = (x[0] < 0) & (x[1] < 0) & (x1[0] < 0) & (x1[1] < 0) & (g0 > 0) & (g1 <= 0)
        fail = ((jnp.abs(x1[0]) > 0.5 * jnp.pi) | (jnp.abs(x1[1]) > jnp.pi)
                | (jnp.cos(x1[0] - walker.slope) - x1[2] * x1[2] < 0))
        alive = status == 0
        new_status = jnp.where(ev, 1, jnp.where(fail, 2, 0))
        status = jnp.where(alive, new_status, status)
        keep = alive & ~ev  # events are located once, at the end (as the library defers)
        x_new = jnp.where(keep, x1, x)
        return x_new, jnp.where(keep, f(x1), f0), status

    def decision(carry, a):
        x, status = carry
        u = walker.actions[a].astype(x.dtype)
        c = (x, field_components(walker, x, u), status)
        if loop == "fori":
            c = jax.lax.fori_loop(0, walker.substeps, lambda _, c: substep(c, u), c)
        elif loop == "scan":
            c, _ = jax.lax.scan(lambda c, _: (substep(c, u), None), c, None,
                                length=walker.substeps)
        else:
            for _ in range(walker.substeps):
                c = substep(c, u)
        return (c[0], c[2]), None

    def run(x, actions):
        (x, status), _ = jax.lax.scan(decision, (x, jnp.zeros(x.shape[1], jnp.int32)),
                                      actions)
        return x, status

    return jax.jit(run)


# -- FLOPs ---------------------------------------------------------------------------------
#: Hand count per RK4 substep of the walker (k1 carried over: 4 vector-field evaluations).
#: Vector field: θ-γ, θ'², ()-cos, sin φ·(), s+(), +T = 6 flops and 3 transcendentals (sin,
#: cos, sin). Stages x + (h/2)k, x + (h/2)k, x + h k: 3 × 4 × 2 = 24. Combination
#: x + (h/6)(k1 + 2(k2 + k3) + k4): 4 × 6 = 24. Total 4·6 + 48 = 72 flops, 12 transcendentals.
HAND_FLOPS, HAND_TRANSCENDENTALS = 72, 12


def xla_cost_per_substep(walker, b=4096):
    """XLA's cost_analysis of one RK4 substep on (4, b) float32 states, per episode."""
    h = jnp.float32(walker.interval / walker.substeps)

    def one(x, u):
        f = lambda y: field_components(walker, y, u)  # noqa: E731
        return rk4_step(f, x, h)

    x = jnp.zeros((4, b), jnp.float32)
    u = jnp.zeros((b,), jnp.float32)
    cost = jax.jit(one).lower(x, u).compile().cost_analysis()
    if isinstance(cost, list | tuple):
        cost = cost[0]
    return {k: float(cost.get(k, float("nan"))) / b for k in ("flops", "transcendentals")}


def matmul_peak(n=2048, repeats=5):
    """float32 matmul FLOP/s in NumPy (BLAS, all cores): a rough peak of these cores."""
    rng = np.random.default_rng(0)
    a = rng.random((n, n), dtype=np.float32)
    b = rng.random((n, n), dtype=np.float32)
    a @ b
    best = min(_t(lambda: a @ b) for _ in range(repeats))
    return 2.0 * n**3 / best


def _t(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description="compass-walker rollout variants")
    ap.add_argument("--quick", action="store_true", help="fewer batch sizes")
    args = ap.parse_args()
    walker = CompassWalker()
    batches = [1 << k for k in ((12, 16) if args.quick else range(12, 18))]
    ref_b = 1 << 16
    rows = []  # (formulation, predicted effect, batch, episodes/s)
    t_all = time.perf_counter()

    def measure(name, predicted, fn, b, dtype=np.float32, layout="B4"):
        x, a = starts(walker, b, dtype)
        if layout == "4B":
            x = np.ascontiguousarray(x.T)
        sec = timeit(fn, jnp.asarray(x), jnp.asarray(a))
        rows.append((name, predicted, b, b / sec))

    lib = lib_rollout(walker, "B4")
    for b in batches:
        measure("lib decision_step, vmap (B,4), f32", "baseline (what learn runs)", lib, b)
    measure("lib decision_step, vmap(in_axes=1) (4,B)", "same or better: unit-stride lanes",
            lib_rollout(walker, "4B"), ref_b, layout="4B")
    with jax.enable_x64(True):
        walker64 = CompassWalker()
        measure("lib decision_step, (B,4), f64", "~2x slower: half the SIMD lanes",
                lib_rollout(walker64, "B4"), ref_b, dtype=np.float64)
    measure("pure RK4 vmap (B,4), no events/terminals", "upper bound, several x faster",
            rk4_vmap_rollout(walker), ref_b)
    pure = rk4_components_rollout(walker, "fori")
    for b in batches:
        measure("pure RK4 (4,B) fori_loop, no events", "upper bound", pure, b, layout="4B")
    measure("pure RK4 (4,B) lax.scan", "same as fori_loop",
            rk4_components_rollout(walker, "scan"), ref_b, layout="4B")
    measure("pure RK4 (4,B) unrolled substeps", "same or a little faster (fusion)",
            rk4_components_rollout(walker, "unrolled"), ref_b, layout="4B")
    measure("RK4 (4,B) + terminals + linear heel strike", "between lib and pure RK4",
            rk4_components_rollout(walker, "fori", events=True), ref_b, layout="4B")

    cost = xla_cost_per_substep(walker)
    peak = matmul_peak()
    print(f"\n(run took {time.perf_counter() - t_all:.0f} s; {jax.device_count()} JAX device, "
          f"jax {jax.__version__})\n")
    print("| formulation | predicted effect | batch | episodes/s | RK4 substeps/s |")
    print("|---|---|---:|---:|---:|")
    for name, pred, b, eps in rows:
        print(f"| {name} | {pred} | {b} | {eps:,.0f} | {eps * HORIZON * 4:.3g} |")
    best_pure = max(e for n, _, b, e in rows if n.startswith("pure RK4 (4,B) fori"))
    best_lib = max(e for n, _, b, e in rows if n.startswith("lib decision_step, vmap (B,4)"))
    print("\nFLOPs per RK4 substep per episode: by hand "
          f"{HAND_FLOPS} flops + {HAND_TRANSCENDENTALS} transcendentals; XLA cost_analysis "
          f"{cost['flops']:.0f} flops + {cost['transcendentals']:.0f} transcendentals")
    for name, eps in (("pure RK4", best_pure), ("library", best_lib)):
        sub = eps * HORIZON * 4
        print(f"{name}: {sub:.3g} substeps/s = {sub * HAND_FLOPS / 1e9:.2f} GFLOP/s "
              f"(+ {sub * HAND_TRANSCENDENTALS / 1e9:.2f} G transcendentals/s)")
    print(f"float32 matmul peak (NumPy BLAS, {peak / 1e9:.1f} GFLOP/s): pure RK4 reaches "
          f"{100 * best_pure * HORIZON * 4 * HAND_FLOPS / peak:.1f}% of it (arithmetic only)")


if __name__ == "__main__":
    main()
