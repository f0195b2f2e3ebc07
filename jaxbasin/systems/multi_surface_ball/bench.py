"""The multi-surface ball's benchmark (its ``BenchPlan.runner``): M-learning throughput of
``learn_mtable`` on subtask M2->3 of ``jaxbasin connect``'s defaults (256 height cells,
16384 episodes in batches of 4096, hybrid-integrator flights, horizon 1) against the NumPy
bitset twin (``numpy_twin.numpy_mtable``: packed uint32 bitsets OR-ed in with
``np.bitwise_or.at``), both from empty tables, in the same process."""

from __future__ import annotations

import statistics

from jaxbasin.core.machine import machine
from jaxbasin.problems.bench import median_run, peak_rss_mib
from jaxbasin.problems.problem import Option

from . import numpy_twin as numpy_m
from .task import TRANSITIONS

#: The M-table subtask benchmarked: M2->3 (0-based (1, 2)) of ``jaxbasin connect``'s defaults.
MTABLE_SUBTASK = (1, 2)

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
                       subtask=MTABLE_SUBTASK) -> dict:
    """M-learning throughput of ``learn_mtable`` on ``subtask`` of ``setup``: one warm-up
    run (its compile time reported), then the median of ``repeats`` runs of ``episodes``
    (whole batches) from empty tables, compile time excluded."""
    from jaxbasin.learn.mtable import learn_mtable

    task, cfg = setup.task(*subtask), setup.mconfig()
    episodes = max(1, -(-episodes // cfg.batch)) * cfg.batch
    rss0 = peak_rss_mib()
    warm = learn_mtable(task, cfg, episodes, seed=seed)
    runs = [learn_mtable(task, cfg, episodes, seed=seed + 1 + r) for r in range(repeats)]
    rates = [r.episodes_per_s for r in runs]
    return {
        "batch": cfg.batch,
        "episodes_per_run": episodes,
        "episodes_per_s": statistics.median(rates),
        "runs_episodes_per_s": rates,
        "warmup_episodes_per_s": warm.episodes_per_s,
        "compile_seconds": warm.compile_seconds,
        "goal_hits_per_episode": runs[-1].goal_hits / episodes,
        "peak_rss_delta_mib": max(0.0, peak_rss_mib() - rss0),
        "table_mib": warm.nbytes / 2**20,
    }


def measure_numpy_mtable(setup, episodes: int, repeats: int = 3, seed: int = 0,
                         subtask=MTABLE_SUBTASK) -> dict | None:
    """``numpy_mtable`` (``jaxbasin.systems.multi_surface_ball.numpy_twin``) on the same
    subtask at the same batch: median of ``repeats`` runs of ``episodes`` from empty
    tables."""
    batch = setup.mconfig().batch
    runs = [numpy_m.numpy_mtable(setup, *subtask, episodes, batch=batch, seed=seed + r)
            for r in range(repeats)]
    mid = median_run(runs)
    return {"episodes_per_s": mid["episodes_per_s"], "episodes": mid["episodes"],
            "seconds": mid["seconds"], "batch": mid["batch"],
            "goal_hits_per_episode": mid["goal_hits"] / mid["episodes"],
            "runs_episodes_per_s": [r["episodes_per_s"] for r in runs]}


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
        rec = measure_jax_mtable(setup, episodes, repeats, seed)
        if baselines:
            rec["numpy_bitset"] = measure_numpy_mtable(setup, rec["episodes_per_run"],
                                                       repeats, seed)
        per_batch.append(rec)
    best = max(per_batch, key=lambda r: r["episodes_per_s"])
    np_best = best.get("numpy_bitset")
    base = {"numpy_bitset": np_best and np_best["episodes_per_s"]}
    ratios = {f"jax/{k}": best["episodes_per_s"] / v for k, v in base.items() if v}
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
