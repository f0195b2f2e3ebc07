"""The transition-table build (``jaxbasin.transitions.build_table``) against a NumPy twin of
it, in paired rounds (issue 26, item 4).

    .venv/bin/python benchmarks/transitions_numpy.py [--grid 20,20,15,15] [--samples 8]
                                                     [--rounds 3] [--seed 0]

The compass walker's table (``jaxbasin transitions compass-walker``'s setup: the learning
task, boundary speed cells out to ±4 rad/τ) on ``--grid``: for every cell the same K points
(the engine's counter hash of (seed, cell, stream), mapped into the cell's box exactly as
``GridCells.state``), one decision per action, the successor keys, then ``compress``
(shared: it is NumPy already). The twin's decision is ``numpy_q.numpy_decision`` with the
walker's ``NumpyTwin`` (float32 RK4 on component arrays, finished episodes dropped; heel
strike by a sign change, so it misses the rare strikes whose dip lies inside one substep:
the printed key agreement says how often the two builds differ).

Each round times the JAX build (compiled in a warm-up build before the rounds), then the
NumPy build; printed per round: both times, the ratio; then the median of the paired
ratios, the load and the key agreement. Each side should run >= 1 s per round: the default
grid is 90,000 cells × 19 actions × 8 points = 13.7 M decisions.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from jaxbasin.baselines import numpy_q
from jaxbasin.baselines.problem import problem_from_setup
from jaxbasin.core.system import GOAL, RUNNING
from jaxbasin.problems.transitions import table_setup
from jaxbasin.systems.compass_walker.numpy_twin import walker_numpy_twin
from jaxbasin.transitions.table import (
    N_CODES,
    build_table,
    compress,
    goal_count,
    sample_keys,
)


def _mix32(x):
    x = x ^ (x >> np.uint32(16))
    x = x * np.uint32(0x7FEB352D)
    x = x ^ (x >> np.uint32(15))
    x = x * np.uint32(0x846CA68B)
    return x ^ (x >> np.uint32(16))


def stream_uniform_np(seed: int, episode, stream):
    """``jaxbasin.learn.rng.stream_uniform`` in NumPy (uint32 arithmetic wraps)."""
    with np.errstate(over="ignore"):
        e = np.asarray(episode).astype(np.uint32)
        h = _mix32(_mix32(np.uint32(seed) ^ _mix32(e * np.uint32(0x9E3779B9)))
                   + np.asarray(stream).astype(np.uint32))
    return (h >> np.uint32(8)).astype(np.float32) * np.float32(1.0 / (1 << 24))


def numpy_table(ts, setup_like, samples: int, seed: int):
    """The table of ``ts`` built in NumPy (module docstring): (table, raw keys (S, A, K))."""
    task = ts.task
    grid = task.grid
    prob = problem_from_setup(setup_like)
    twin = walker_numpy_twin(task.system)
    s, nd = grid.n_cells, grid.ndim
    outer = ts.cells.outer
    cells = np.arange(s)
    u = stream_uniform_np(seed, cells[:, None], np.arange(samples * nd)[None, :])
    u = u.reshape(s, samples, nd)
    multi = np.stack(np.unravel_index(cells, grid.shape), 1)  # (S, d)
    lo = np.empty((s, nd), np.float32)
    hi = np.empty((s, nd), np.float32)
    out_lo, out_hi = [], []
    for i, e in enumerate(grid.edges):
        e = np.asarray(e, np.float32)
        a_lo, a_hi = e[0], e[-1]
        if outer is not None:
            a_lo = min(a_lo, np.float32(outer[i][0]))
            a_hi = max(a_hi, np.float32(outer[i][1]))
        out_lo.append(np.float32(a_lo))
        out_hi.append(np.float32(a_hi))
        j = multi[:, i]
        lo[:, i] = np.where(j == 0, a_lo, e[j])
        hi[:, i] = np.where(j == grid.shape[i] - 1, a_hi, e[np.minimum(j + 1, len(e) - 1)])
    points = np.minimum(lo[:, None, :] + u * (hi - lo)[:, None, :],
                        np.nextafter(hi, lo)[:, None, :])  # (S, K, d)
    x = points.reshape(-1, nd).T.copy()  # (d, S·K)
    out_lo, out_hi = np.asarray(out_lo), np.asarray(out_hi)
    raw = np.empty((s, prob.n_actions, samples), np.int32)
    for a in range(prob.n_actions):
        x2, status = numpy_q.numpy_decision(prob, twin, x, np.full(x.shape[1],
                                                                    prob.actions[a]))
        cell = numpy_q.cell_index(prob, x2)
        outside = np.any((x2[:nd] < out_lo[:, None]) | (x2[:nd] > out_hi[:, None]), axis=0)
        # the goal cell of a GridTask is the cell of the post-strike state
        key = np.where(status == RUNNING, cell + np.where(outside, s, 0),
                       np.where(status == GOAL, 2 * s + N_CODES + cell, 2 * s + status))
        raw[:, a, :] = key.reshape(s, samples)
    return compress(raw, s, goal_count(task), samples), raw


class _SetupLike:
    """What ``problem_from_setup`` reads, from a table setup (task, its cfg, sampler)."""

    def __init__(self, ts, learn_setup):
        self.task = ts.task
        self.cfg = learn_setup.cfg


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", default="20,20,15,15")
    ap.add_argument("--samples", type=int, default=8)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    from jaxbasin.problems import registry

    counts = tuple(int(c) for c in args.grid.split(","))
    ts = table_setup("compass-walker", grid=counts)
    setup_like = _SetupLike(ts, registry.get("compass-walker").make_setup(grid=counts))
    task, cells = ts.task, ts.cells
    build_table(task, cells, args.samples, args.seed)  # compile
    jax_raw = sample_keys(task, cells, args.samples, args.seed)
    _, np_raw = numpy_table(ts, setup_like, args.samples, args.seed)
    agree = float((jax_raw == np_raw).mean())
    decisions = task.n_cells * task.n_actions * args.samples
    rows = []
    for r in range(args.rounds):
        load = open("/proc/loadavg").read().split()[0]
        t0 = time.perf_counter()
        build_table(task, cells, args.samples, args.seed)
        t_jax = time.perf_counter() - t0
        t0 = time.perf_counter()
        numpy_table(ts, setup_like, args.samples, args.seed)
        t_np = time.perf_counter() - t0
        rows.append({"round": r + 1, "jax_s": t_jax, "numpy_s": t_np,
                     "ratio": t_np / t_jax, "load": load})
        print(json.dumps(rows[-1]), flush=True)
    ratios = [row["ratio"] for row in rows]
    print(json.dumps({"grid": counts, "cells": task.n_cells, "actions": task.n_actions,
                      "samples": args.samples, "decisions": decisions,
                      "key_agreement": agree, "paired_ratios": ratios,
                      "median_ratio": statistics.median(ratios),
                      "jax_decisions_per_s": decisions / statistics.median(
                          [row["jax_s"] for row in rows]),
                      "numpy_decisions_per_s": decisions / statistics.median(
                          [row["numpy_s"] for row in rows]),
                      "load_after": open("/proc/loadavg").read().strip()}))


if __name__ == "__main__":
    main()
