"""Where a learning step's time goes: the thesis compass-walker step and its parts, timed alone.

    .venv/bin/python benchmarks/probes/step_ablation.py

B = 65536 slots on the thesis task (``walker_setup``), states taken after 20 learning steps
(a realistic mix). Each part runs 16 times inside one compiled ``fori_loop`` (inputs varied
per iteration so nothing is hoisted); printed: milliseconds per step, best of 25 calls.
Parts: the whole ``learn_step``; the vmapped ``decision_step`` (all events and tests); the
same 16 vector-field evaluations as plain RK4 without events or terminal tests, its substeps
in a ``fori_loop`` with k1 carried over as the integrator's (a floor for the integrator);
cell indices; the table-row gathers with max/argmax; the scatter update; and restart-state
sampling.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp

from jaxbasin.learn import qlearning as ql
from jaxbasin.learn import updates
from jaxbasin.learn.slots import start_states
from jaxbasin.simulate.decision import decision_step
from jaxbasin.simulate.hybrid import rk4_step
from jaxbasin.systems.compass_walker.problem import walker_setup

N = 16


def best_ms(f, *args, calls: int = 25) -> float:
    jax.block_until_ready(f(*args))
    best = float("inf")
    for _ in range(calls):
        t0 = time.perf_counter()
        jax.block_until_ready(f(*args))
        best = min(best, time.perf_counter() - t0)
    return best / N * 1e3


def looped(part):
    """jit of ``part(i, *args) -> array``, summed over N iterations."""
    def run(*args):
        return jax.lax.fori_loop(0, N, lambda i, acc: acc + jnp.sum(part(i, *args)), 0.0)
    return jax.jit(run)


def main():
    setup = walker_setup()
    task, cfg = setup.task, setup.cfg
    walker, batch = task.system, cfg.batch
    key_init, seed = ql.run_keys(0)
    q = ql.init_tables(key_init, cfg, task.grid.n_cells, task.n_actions)
    slots = ql.init_slots(task, cfg, seed, 0, 10**9)
    q, slots, *_ = ql._q_chunk_jit(task, cfg, q, slots, seed, 10**9, steps=20)
    st = slots.state
    s = task.grid.cell_index(st.x)
    a = jnp.full((batch,), 3, jnp.int32)

    def plain_rk4(x, act):
        # The substeps in a fori_loop with k1 carried over, as the integrator runs them: a
        # Python loop let XLA fuse the substeps into each other and recompute every stage
        # (15.5 ms, more than the whole decision: issue 26).
        u, h = walker.actions[act], walker.interval / walker.substeps

        def f(y):
            return walker.vector_field(y, u, 0)

        def substep(_, c):
            y, k1 = c
            y = rk4_step(f, y, h, k1=k1)
            return y, f(y)

        return jax.lax.fori_loop(0, walker.substeps, substep, (x, f(x)))[0]

    @jax.jit
    def update_loop(q, s):
        def body(i, c):
            q, tally = c
            flat = s * task.n_actions + 3 + i % 2
            return updates.apply_updates_scatter(q, flat, jnp.full((1, batch), 1e-3),
                                                 jnp.ones(batch, bool), 0.5, tally)
        return jax.lax.fori_loop(0, N, body, (q, updates.empty_tally(q, s)))[0]

    # The task is a jit argument, as in ``learn``: closed over, its parameters would be
    # compile-time constants and ``jaxbasin.core.fusion.apart`` would be inlined (fused as before).
    whole = jax.jit(lambda task, q, sl: ql._q_chunk(task, cfg, q, sl, seed, 10**9, N)[:2])
    parts = {
        "learn_step (whole)": (lambda: best_ms(whole, task, q, slots)),
        "decision_step (vmapped)": (lambda: best_ms(
            looped(lambda i, w, st: jax.vmap(
                lambda s_, a_: decision_step(w, s_, a_, task.settings))(st, a + i % 2).x),
            walker, st)),
        "plain RK4, same evaluations": (lambda: best_ms(
            looped(lambda i, x: jax.vmap(plain_rk4)(x, a + i % 2)), st.x)),
        "cell indices (x2 per step)": (lambda: 2 * best_ms(
            looped(lambda i, x: task.grid.cell_index(x + i * 1e-7)), st.x)),
        "row gathers, argmax and max": (lambda: best_ms(looped(
            lambda i, q, s: jnp.argmax(q[0].at[s + i].get(mode="promise_in_bounds"), -1)
            + jnp.max(q.at[:, s + 2 * i].get(mode="promise_in_bounds"), -1)), q, s)),
        "scatter update (with tally)": (lambda: best_ms(update_loop, q, s)),
        "restart states": (lambda: best_ms(looped(
            lambda i, e: start_states(task, cfg.horizon, seed, e + i).x),
            jnp.arange(batch, dtype=jnp.int32))),
    }
    print(f"compass walker, B = {batch}, thesis grid; ms per step (best of 25 calls of {N})")
    for name, measure in parts.items():
        print(f"  {name:30s} {measure():6.2f}")


if __name__ == "__main__":
    main()
