"""The multi-surface ball's benchmark (its ``BenchPlan.runner``): M-learning throughput of
``learn_mtable`` on subtask M2->3 of ``jaxbasin connect``'s defaults (256 height cells,
batches of 4096, hybrid-integrator flights, horizon 1) against the NumPy bitset twin
(``numpy_twin.numpy_mtable``: packed uint32 bitsets OR-ed in with ``np.bitwise_or.at``),
both from empty tables, in the same process.

Runs are long enough to be timed: 2^21 episodes per run by default (the plan's), about 2 s
of JAX and 6-14 s of NumPy on this project's 2-core machine when it is quiet, 8-9 s and
18-20 s at a load of 20 (runs of 16,384 episodes lasted
~17 ms and their ratios scattered from 2.3 to 5.9, issue 26); each run's seconds are in the
record (``runs_seconds``), and a JAX run under ``MIN_SECONDS`` is flagged
(``short_runs``). The rounds
are paired: JAX run r, then NumPy run r on the same episodes, so a change of machine load
hits both sides of a pair alike; the ratio reported is the median of the paired ratios."""

from __future__ import annotations

import statistics

from jaxbasin.core.machine import machine
from jaxbasin.problems.bench import median_run, peak_rss_mib
from jaxbasin.problems.problem import Option

from . import numpy_twin as numpy_m
from .task import TRANSITIONS

#: The M-table subtask benchmarked: M2->3 (0-based (1, 2)) of ``jaxbasin connect``'s defaults.
MTABLE_SUBTASK = (1, 2)

#: The shortest timed run (s) the record does not flag as short (module docstring).
MIN_SECONDS = 1.0

#: ``jaxbasin bench multi-surface-ball --flight``: its ``BenchPlan.options``.
FLIGHT_OPTION = Option(("--flight",), {
    "choices": TRANSITIONS,
    "help": "flights, on both sides: the hybrid integrator (default, as connect) or the "
            "exact apex map, closed_form (times the M-table logic alone)"})


def mtable_setup(batch: int, episodes: int, horizon: int | None = None,
                 flight: str = "integrator"):
    """The ``MultiSurfaceSetup`` benchmarked for ``multi-surface-ball``: connect's defaults
    with the given batch, episodes per run, horizon (default 1) and ``flight``
    ('integrator', the hybrid RK4 of connect; 'closed_form', the exact apex map, which
    leaves the M-table logic alone to be timed)."""
    from .connect import MultiSurfaceSetup

    kw = {} if horizon is None else {"horizon": horizon}
    return MultiSurfaceSetup(batch=batch, episodes=episodes, transition=flight, **kw)


def measure_jax_mtable(setup, episodes: int, repeats: int = 3, seed: int = 0,
                       subtask=MTABLE_SUBTASK, between=None) -> dict:
    """M-learning throughput of ``learn_mtable`` on ``subtask`` of ``setup``: one warm-up
    run (its compile time reported), then the median of ``repeats`` runs of ``episodes``
    (whole batches) from empty tables, compile time excluded. ``between(r, episodes)``,
    if given, runs after timed run r (the paired baseline run)."""
    from jaxbasin.learn.mtable import learn_mtable

    task, cfg = setup.task(*subtask), setup.mconfig()
    episodes = max(1, -(-episodes // cfg.batch)) * cfg.batch
    rss0 = peak_rss_mib()
    warm = learn_mtable(task, cfg, episodes, seed=seed)
    runs = []
    for r in range(repeats):
        runs.append(learn_mtable(task, cfg, episodes, seed=seed + 1 + r))
        if between is not None:
            between(r, episodes)
    rates = [r.episodes_per_s for r in runs]
    return {
        "batch": cfg.batch,
        "episodes_per_run": episodes,
        "episodes_per_s": statistics.median(rates),
        "runs_episodes_per_s": rates,
        "runs_seconds": [r.seconds for r in runs],
        "short_runs": sum(r.seconds < MIN_SECONDS for r in runs),
        "warmup_episodes_per_s": warm.episodes_per_s,
        "compile_seconds": warm.compile_seconds,
        "goal_hits_per_episode": runs[-1].goal_hits / episodes,
        "peak_rss_delta_mib": max(0.0, peak_rss_mib() - rss0),
        "table_mib": warm.nbytes / 2**20,
    }


def numpy_mtable_run(setup, episodes: int, seed: int = 0, subtask=MTABLE_SUBTASK) -> dict:
    """One run of ``numpy_mtable`` (``jaxbasin.systems.multi_surface_ball.numpy_twin``) on
    the subtask at the setup's batch, from empty tables."""
    return numpy_m.numpy_mtable(setup, *subtask, episodes, batch=setup.mconfig().batch,
                                seed=seed)


def measure_numpy_mtable(setup, episodes: int, repeats: int = 3, seed: int = 0,
                         subtask=MTABLE_SUBTASK, runs: list | None = None) -> dict | None:
    """``numpy_mtable`` on the same subtask at the same batch: median of ``repeats`` runs
    of ``episodes`` from empty tables, or of the given ``runs`` (made between the JAX
    runs)."""
    if runs is None:
        runs = [numpy_mtable_run(setup, episodes, seed + r, subtask) for r in range(repeats)]
    mid = median_run(runs)
    return {"episodes_per_s": mid["episodes_per_s"], "episodes": mid["episodes"],
            "seconds": mid["seconds"], "batch": mid["batch"],
            "goal_hits_per_episode": mid["goal_hits"] / mid["episodes"],
            "runs_episodes_per_s": [r["episodes_per_s"] for r in runs],
            "runs_seconds": [r["seconds"] for r in runs]}


def bench_mtable(batches, devices: int = 1, repeats: int = 3, *, episodes: int,
                 baselines: bool = True, horizon: int | None = None, seed: int = 0,
                 flight: str = "integrator", name: str = "multi-surface-ball") -> dict:
    """The multi-surface ball's benchmark (its ``BenchPlan.runner``): JAX ``learn_mtable``
    against the NumPy bitset learner, per batch, in the same process (module docstring).
    Returns a record with the keys of ``bench_system``'s (``slope``, ``interval``,
    ``substeps`` None) plus ``subtask``, ``grid``, ``dt``, ``max_steps``, ``transition``
    and ``episodes_per_run``."""
    if devices != 1:
        raise ValueError(f"{name}: the M-table learner runs on one device, got "
                         f"devices={devices}")
    per_batch, setup = [], None
    for b in batches:
        setup = mtable_setup(b, episodes, horizon, flight)
        np_runs: list = []

        def numpy_run(r, n, setup=setup, np_runs=np_runs):
            np_runs.append(numpy_mtable_run(setup, n, seed + r))

        rec = measure_jax_mtable(setup, episodes, repeats, seed,
                                 between=numpy_run if baselines else None)
        if baselines:
            rec["numpy_bitset"] = measure_numpy_mtable(setup, rec["episodes_per_run"],
                                                       repeats, seed, runs=np_runs)
            rec["paired_ratios"] = [j / n["episodes_per_s"] for j, n in
                                    zip(rec["runs_episodes_per_s"], np_runs, strict=True)]
            rec["median_ratio"] = statistics.median(rec["paired_ratios"])
        per_batch.append(rec)
    best = max(per_batch, key=lambda r: r["episodes_per_s"])
    np_best = best.get("numpy_bitset")
    base = {"numpy_bitset": np_best and np_best["episodes_per_s"]}
    # the median of the paired ratios (each JAX run over the NumPy run right after it)
    ratios = {"jax/numpy_bitset": best["median_ratio"]} if np_best else {}
    task = setup.task(*MTABLE_SUBTASK)
    return {
        "system": name,
        "kind": "mtable",
        "episodes_per_s": best["episodes_per_s"],
        "baselines": base,
        "ratios": ratios,
        "devices": 1,
        "batch": best["batch"],
        "episodes_per_run": best["episodes_per_run"],
        "slope": None, "interval": None, "substeps": None,
        "horizon": int(setup.horizon),
        "subtask": f"{MTABLE_SUBTASK[0] + 1}->{MTABLE_SUBTASK[1] + 1}",
        "grid": int(setup.n_cells),
        "dt": float(setup.dt),
        "max_steps": int(task.max_steps),
        "transition": setup.transition,
        "per_batch": per_batch,
        "baseline_details": {},
        "machine": machine(),
    }
