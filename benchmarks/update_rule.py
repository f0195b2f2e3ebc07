"""A/B: table update by sorted segmented sums (current) vs scatter-add with a count table.

    .venv/bin/python benchmarks/update_rule.py [--grid 24,24,17,17] [--episodes N]

Both variants run the compass-walker learner on the same episodes, interleaved, in one run;
prints episodes/s for each and their ratio.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp

import jaxbasin.learn.qlearning as ql
from jaxbasin.experiments.basins import walker_setup


def scatter_count_updates(q, flat, delta, active, alpha):
    """The first formulation: table-sized counts and scatter-adds (order left to XLA)."""
    n_tables, n_cells, n_actions = q.shape
    w = active.astype(q.dtype)
    counts = jnp.zeros((n_cells * n_actions,), q.dtype).at[flat].add(w)
    c = counts[flat]
    upd = alpha * delta * w / jnp.where(c > 0, c, 1.0)
    return q.reshape(n_tables, -1).at[:, flat].add(upd).reshape(q.shape)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--grid", default="24,24,17,17")
    p.add_argument("--episodes", type=int, default=1 << 20)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    setup = walker_setup(counts=tuple(int(v) for v in args.grid.split(",")))
    variants = {"sorted-segments": ql.apply_updates, "scatter-count": scatter_count_updates}
    compiled = {}
    for name, fn in variants.items():
        ql.apply_updates = fn
        f = jax.jit(ql._run_steps, static_argnames=("steps", "sharding"))
        q = ql.init_tables(jax.random.PRNGKey(0), setup.cfg, setup.task.grid.n_cells,
                           setup.task.n_actions)
        seed = jnp.uint32(1)
        slots = ql.init_slots(setup.task, setup.cfg, seed, 0, args.episodes)
        steps = 4 * args.episodes // setup.cfg.batch  # enough for every episode to finish
        compiled[name] = (f.lower(setup.task, setup.cfg, q, slots, seed, args.episodes,
                                  steps=steps).compile(), q, slots, seed)
    best = {n: float("inf") for n in variants}
    for _ in range(args.repeats):
        for name, (f, q, slots, seed) in compiled.items():
            t0 = time.perf_counter()
            jax.block_until_ready(f(setup.task, setup.cfg, q, slots, seed, args.episodes))
            best[name] = min(best[name], time.perf_counter() - t0)
    for name, t in best.items():
        print(f"{name:16s} {args.episodes / t:10,.0f} episodes/s  (grid {args.grid})")
    print(f"ratio sorted/scatter: {best['scatter-count'] / best['sorted-segments']:.2f}")


if __name__ == "__main__":
    main()
