"""A/B: the two duplicate-update rules of ``apply_updates`` in the full learning loop.

    .venv/bin/python benchmarks/probes/update_rule.py [--grid 24,24,17,17] [--episodes N]

Both variants (``QConfig.update_rule`` "scatter" and "sorted") run the compass-walker
learner on the same episodes, interleaved, in one run; prints episodes/s and their ratio.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import jax
import jax.numpy as jnp

import jaxbasin.learn.qlearning as ql
from jaxbasin.learn.config import UPDATE_RULES
from jaxbasin.systems.compass_walker.problem import walker_setup


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--grid", default="24,24,17,17")
    p.add_argument("--episodes", type=int, default=1 << 20)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    setup = walker_setup(counts=tuple(int(v) for v in args.grid.split(",")))
    compiled = {}
    for rule in UPDATE_RULES:
        cfg = dataclasses.replace(setup.cfg, update_rule=rule)  # static: its own trace
        q = ql.init_tables(jax.random.PRNGKey(0), cfg, setup.task.grid.n_cells,
                           setup.task.n_actions)
        seed = jnp.uint32(1)
        slots = ql.init_slots(setup.task, cfg, seed, 0, args.episodes)
        steps = 4 * args.episodes // cfg.batch  # enough for every episode to finish
        exe = ql._q_chunk_jit.lower(setup.task, cfg, q, slots, seed, args.episodes,
                                    steps=steps).compile()
        compiled[rule] = (exe, cfg, q, slots, seed)
    best = {rule: float("inf") for rule in compiled}
    for _ in range(args.repeats):
        for rule, (exe, cfg, q, slots, seed) in compiled.items():
            t0 = time.perf_counter()
            jax.block_until_ready(exe(setup.task, cfg, q, slots, seed, args.episodes))
            best[rule] = min(best[rule], time.perf_counter() - t0)
    for rule, t in best.items():
        print(f"{rule:8s} {args.episodes / t:10,.0f} episodes/s  (grid {args.grid})")
    print(f"ratio scatter/sorted: {best['sorted'] / best['scatter']:.2f}")


if __name__ == "__main__":
    main()
