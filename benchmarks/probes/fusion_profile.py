"""Where a compiled learning loop spends its time, per XLA fusion (``jax.profiler``).

    .venv/bin/python benchmarks/probes/fusion_profile.py              # compass walker, Q engine
    .venv/bin/python benchmarks/probes/fusion_profile.py multi-surface-ball   # M engine
    .venv/bin/python benchmarks/probes/fusion_profile.py --hlo /tmp/step.hlo  # also the HLO

Runs the engine's compiled loop (the walker: 16 learning steps of ``qlearning._q_chunk`` at
B = 65536 on the thesis task; the ball: 4 steps of ``mtable._m_chunk`` at its default batch),
with the task passed as a ``jit`` argument as ``learn`` does, traces three calls and prints
each thunk's total time per step (per round), with how many times it ran per step. The
profiler adds ~30 %, thunks of one step run on both cores, and a ``while`` or ``cond``
thunk's time includes the thunks it runs, so the times add up to more than the step: read
them as shares. Look up a name in the HLO (``--hlo``) to see what a
fusion computes; a fusion that recomputes a producer for every element it reads (a gather
of table rows, a select that interleaves state components) shows up here as a cheap
operation with an expensive time. This is how the fixes in RESULTS.md's "Engine variants"
of the third revision were found.
"""

from __future__ import annotations

import argparse
import collections
import glob
import gzip
import json
import tempfile
import time

import jax

SKIP = ("ThunkExecutor", "$", "Pjit", "Slinky")


def walker_loop(steps: int = 16):
    from jaxbasin.learn import qlearning as ql
    from jaxbasin.systems.compass_walker.problem import walker_setup

    setup = walker_setup()
    task, cfg = setup.task, setup.cfg
    key_init, seed = ql.run_keys(0)
    q = ql.init_tables(key_init, cfg, task.grid.n_cells, task.n_actions)
    slots = ql.init_slots(task, cfg, seed, 0, 10**9)
    f = jax.jit(lambda task, q, sl: ql._q_chunk(task, cfg, q, sl, seed, 10**9, steps)[:2])
    q, slots = f(task, q, slots)  # compile, and move on from the initial slots
    return (lambda: f(task, q, slots)), f.lower(task, q, slots), steps, "step"


def mtable_loop(steps: int = 4):
    from jaxbasin.learn import mtable as mt
    from jaxbasin.learn.rng import run_keys
    from jaxbasin.systems.multi_surface_ball.connect import MultiSurfaceSetup

    setup = MultiSurfaceSetup()
    task, cfg = setup.task(1, 2), setup.mconfig()
    seed, m = run_keys(0)[1], mt.init_mtable(task)
    total = (steps + 1) * cfg.batch  # more episodes than the steps finish
    slots = mt._init_slots_jit(task, cfg, seed, 0, total, None)
    f = jax.jit(lambda task, m, slots: mt._m_chunk(task, cfg, m, slots, seed, total, steps))
    return (lambda: f(task, m, slots)), f.lower(task, m, slots), steps, "step"


def profile(run, units: int, calls: int = 3) -> dict:
    jax.block_until_ready(run())
    with tempfile.TemporaryDirectory() as trace_dir:
        jax.profiler.start_trace(trace_dir)
        for _ in range(calls):
            jax.block_until_ready(run())
        jax.profiler.stop_trace()
        (path,) = glob.glob(f"{trace_dir}/plugins/profile/*/*.trace.json.gz")
        events = json.load(gzip.open(path))["traceEvents"]
    total, count = collections.defaultdict(float), collections.Counter()
    for e in events:
        if e.get("ph") == "X" and not e["name"].startswith(SKIP):
            total[e["name"]] += e["dur"] / 1e3 / (calls * units)  # ms per unit
            count[e["name"]] += 1
    return {k: (v, count[k] / (calls * units)) for k, v in total.items()}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("system", nargs="?", default="compass-walker",
                    choices=("compass-walker", "multi-surface-ball"))
    ap.add_argument("--top", type=int, default=30, help="how many thunks to print")
    ap.add_argument("--hlo", help="write the optimized HLO to this file")
    args = ap.parse_args()
    run, lowered, units, unit = (walker_loop() if args.system == "compass-walker"
                                 else mtable_loop())
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        jax.block_until_ready(run())
        best = min(best, time.perf_counter() - t0)
    print(f"{args.system}: {best / units * 1e3:.2f} ms per {unit} (best of 5, no profiler)")
    rows = sorted(profile(run, units).items(), key=lambda kv: -kv[1][0])
    for name, (ms, n) in rows[:args.top]:
        print(f"  {ms:7.3f} ms/{unit}  {n:5.1f}x  {name}")
    if args.hlo:
        with open(args.hlo, "w") as fh:
            fh.write(lowered.compile().as_text())


if __name__ == "__main__":
    main()
