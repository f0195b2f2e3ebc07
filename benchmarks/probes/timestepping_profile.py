"""Where the vmapped Moreau time-stepper spends its time, per XLA thunk (``jax.profiler``).

    .venv/bin/python benchmarks/probes/timestepping_profile.py [--batch 4096] [--steps 300]
                                                               [--iterations 50] [--hlo FILE]

Compiles the benchmark's JAX side (``jaxbasin.systems.two_carts.numpy_twin``, as
``jaxbasin bench two-carts`` runs it: ``--steps`` Moreau steps
of ``--batch`` two-cart instances in one ``fori_loop``, the system a ``jit`` argument),
prints the optimized HLO's shape (fusions, ``while`` loops, custom calls, the largest fused
computations: a long one that appears several times is a producer recomputed by each of its
consumers) and each thunk's time per step, with how many times it ran per step. As in
``benchmarks/probes/fusion_profile.py``: the profiler adds overhead and a ``while`` thunk's time
includes the thunks it runs, so read the times as shares.
"""

from __future__ import annotations

import argparse
import collections
import re
import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a script from a checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import jax
import jax.numpy as jnp

from benchmarks.probes.fusion_profile import profile  # the same per-thunk profiler
from jaxbasin.systems.two_carts import numpy_twin as bench


def hlo_summary(text: str, top: int = 5) -> dict:
    """Counts in optimized HLO text: fusions by kind, while loops, custom calls, and the
    ``top`` largest fused computations (name, lines)."""
    sizes, name, lines = [], None, 0
    for line in text.splitlines():
        if line.startswith("%fused_computation") or line.startswith("%fused_"):
            name, lines = line.split()[0], 0
        lines += 1
        if line.startswith("}") and name:
            sizes.append((lines, name))
            name = None
    return {"fusion_kinds": dict(collections.Counter(re.findall(r"kind=(k\w+)", text))),
            "while": text.count(" while("), "custom_call": text.count("custom-call("),
            "largest_fused": sorted(sizes, reverse=True)[:top]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=4096)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--iterations", type=int, default=bench.ITERATIONS)
    p.add_argument("--top", type=int, default=15, help="how many thunks to print")
    p.add_argument("--hlo", help="write the optimized HLO to this file")
    args = p.parse_args(argv)
    from jaxbasin.systems.two_carts.dynamics import TwoCarts

    carts = TwoCarts()
    run, compile_s = bench.jax_runner(carts, args.batch, args.steps, args.iterations)
    q0, v0 = (jnp.asarray(a) for a in bench.initial_batch(args.batch))
    text = run.lower(carts, q0, v0).compile().as_text()
    if args.hlo:
        Path(args.hlo).write_text(text)
    print(f"compile {compile_s:.2f} s; HLO: {hlo_summary(text)}")
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        jax.block_until_ready(run(carts, q0, v0))
        best = min(best, time.perf_counter() - t0)
    print(f"{best / args.steps * 1e3:.3f} ms per step, "
          f"{args.batch * args.steps / best:.3g} instance-steps/s (best of 5, no profiler)")
    rows = profile(lambda: run(carts, q0, v0), args.steps)
    for name, (ms, n) in sorted(rows.items(), key=lambda kv: -kv[1][0])[:args.top]:
        print(f"  {ms * 1e3:8.2f} us/step  {n:6.1f}x  {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
