"""The benchmark harness: learning throughput of the batched engine, with the problem's
baselines measured in the same run; every problem is measured through its ``BenchPlan``.

``bench_system(name, batches=(...))`` measures, per batch size, how many learning episodes
per second the JAX engine runs (simulation and table update together: ``jaxbasin.learn``'s
``learn`` on the problem's benchmark setup, fresh tables each run, compile time excluded
and reported separately, the median of ``repeats`` runs after a warm-up run). Beside it, in
the same process and on the same problem (dynamics, decision interval, substeps, horizon,
grid, reward rule), the plan's baselines (``jaxbasin.baselines`` with the system's twins):

- ``numpy_vectorized`` (the plan's ``numpy``): hand-vectorized NumPy over the batch,
  finished episodes dropped from the arrays (``numpy_vectorized_full_horizon``: the same
  without dropping, i.e. the work the vmapped engine does);
- ``scipy_per_episode`` (the plan's ``scipy``): one episode at a time, ``solve_ivp`` per
  decision (the thesis's way);
- ``numba`` (the plan's ``numba``, where numba is installed): the engine's own algorithm
  (slots, counter hashes, the same decision and update) compiled by numba, parallel over
  tiles of slots (``jaxbasin.baselines.numba_q``): the fastest non-JAX learner we could
  write; compiled in a warm-up run before the timed runs.

A plan with a ``runner`` measures itself instead (e.g. the multi-surface ball's M-table
learner, ``jaxbasin/systems/multi_surface_ball/bench.py``); ``decision_record`` is the
record of the time-stepped decision benchmarks among them (decisions per second of a
vmapped task step, with or without a NumPy twin), ``check_one_device_no_horizon`` their
common refusal.

Figures reported per batch:

- ``episodes_per_s``: episodes learned per second of wall-clock time (median of repeats);
- ``substeps_per_s``: slot steps × batch / seconds × substeps, the RK4 substeps the vmapped
  engine integrates per second (idle slots at the end of a run included);
- ``paired_ratios``: JAX run r over NumPy run r, each NumPy run made right after its JAX run
  (the NumPy runs are interleaved with the JAX ones, so a change of machine load hits both
  sides of a pair alike); ``numba_paired_ratios``: the same for the numba runs (JAX run r,
  NumPy run r, numba run r, then run r + 1) and ``numba_median_ratio`` their median;
- ``peak_rss_delta_mib``: growth of the process's peak resident set size (``ru_maxrss``)
  during that batch's measurement (the interleaved NumPy runs included). It is a high-water
  mark: it grows only if this batch needs more memory than anything before it in the
  process, so batches are measured in ascending order; 0 means "no more than an earlier
  measurement".

``devices > 1`` splits each batch over that many JAX devices (``learn(..., devices=D)``); on
a CPU the process must start with ``XLA_FLAGS=--xla_force_host_platform_device_count=D``
(set before JAX starts), else a ``ValueError`` says so. The baselines always use one core
(NumPy elementwise code is single-threaded).

Example::

    from jaxbasin.problems.bench import bench_system
    rec = bench_system("compass-walker", batches=(16384, 65536))  # any benchmarked problem
    print(rec["episodes_per_s"], rec["baselines"])
"""

from __future__ import annotations

import resource
import statistics
import sys

import jax
import numpy as np

from jaxbasin.baselines import numba_q, scipy_episodes
from jaxbasin.core.machine import machine
from jaxbasin.learn.qlearning import learn
from jaxbasin.problems import registry


def bench_systems() -> list[str]:
    """The problems with a benchmark plan (``Problem.bench``), in registry order."""
    return [p.name for p in registry.problems() if p.bench is not None]


def bench_plan(name: str):
    """The ``BenchPlan`` of problem ``name`` (ValueError naming the benchmarked ones)."""
    problem = registry.get(name)
    if problem.bench is None:
        raise ValueError(f"unknown benchmark system {name!r}; known: "
                         f"{', '.join(bench_systems())}")
    return problem.bench


def default_bench_systems() -> list[str]:
    """What ``jaxbasin bench`` measures when given no system: the problems whose plan says
    ``default`` (all benchmarked problems if none does), in registry order."""
    marked = [p.name for p in registry.problems() if p.bench is not None and p.bench.default]
    return marked or bench_systems()


def option_name(option) -> str:
    """The keyword of a plan option: a bare name, or an ``Option``'s ``dest`` (default: its
    first long flag without the dashes, '-' as '_', as argparse names it)."""
    if isinstance(option, str):
        return option
    if "dest" in option.kwargs:
        return option.kwargs["dest"]
    flag = next((f for f in option.flags if f.startswith("--")), option.flags[0])
    return flag.lstrip("-").replace("-", "_")


def plan_option_names(plan) -> tuple[str, ...]:
    """The keywords of a ``BenchPlan``'s options (``option_name``)."""
    return tuple(option_name(o) for o in plan.options)


def bench_setup(name: str, batch: int, horizon: int | None = None, **options):
    """The experiment setup benchmarked for ``name`` at ``batch``: the one ``jaxbasin learn``
    runs, with the problem's bench options (``BenchPlan.options``, e.g. the compass walker's
    slope, interval (τ) and substeps) as given; None or absent: the problem's defaults."""
    plan = bench_plan(name)
    names = plan_option_names(plan)
    unknown = sorted(k for k, v in options.items() if v is not None and k not in names)
    if unknown:
        raise ValueError(f"{name} takes no bench option {', '.join(unknown)} (it takes: "
                         f"{', '.join(names) or 'none'})")
    return plan.setup(batch, horizon, **{k: v for k, v in options.items() if v is not None})


def peak_rss_mib() -> float:
    # Linux reports ru_maxrss in KiB, macOS in bytes.
    scale = 1.0 / 1024 if sys.platform != "darwin" else 1.0 / (1024 * 1024)
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * scale


def measure_jax(setup, episodes: int, repeats: int = 3, seed: int = 0,
                devices: int = 1, between=None) -> dict:
    """Learning throughput of the JAX engine on ``setup`` (module docstring), its batch
    split over ``devices`` devices. ``between(r)``, if given, is called after timed run r:
    ``bench_system`` runs a baseline there, so each JAX run has a baseline run next to it
    under the same machine load."""
    batch = setup.cfg.batch
    kw = {"devices": devices} if devices > 1 else {}
    rounds = max(1, -(-episodes // batch))
    episodes = rounds * batch
    rss0 = peak_rss_mib()
    warm = learn(setup.task, setup.cfg, episodes, seed=seed, **kw)
    rates, slot_rates = [], []
    for r in range(repeats):
        res = learn(setup.task, setup.cfg, episodes, seed=seed + 1 + r, **kw)
        rates.append(res.episodes_per_s)
        slot_rates.append(res.steps * batch / res.seconds)
        if between is not None:
            between(r)
    eps = statistics.median(rates)
    system = setup.task.system
    substeps = int(getattr(system, "substeps", 1))
    return {
        "batch": batch,
        "episodes_per_run": episodes,
        "episodes_per_s": eps,
        "runs_episodes_per_s": rates,
        "warmup_episodes_per_s": warm.episodes_per_s,
        "compile_seconds": warm.compile_seconds,
        # decisions actually integrated (slot steps x batch; idle slots at the end included)
        "substeps_per_s": statistics.median(slot_rates) * substeps,
        "peak_rss_delta_mib": max(0.0, peak_rss_mib() - rss0),
        "table_mib": np.asarray(warm.q).nbytes / 2**20,
    }


def median_run(runs: list) -> dict:
    """The run of median episodes/s (the upper middle one for an even count)."""
    return sorted(runs, key=lambda r: r["episodes_per_s"])[len(runs) // 2]


def _baseline_summary(res: dict) -> dict:
    return {"episodes_per_s": res["episodes_per_s"], "episodes": res["episodes"],
            "seconds": res["seconds"], "batch": res["batch"],
            "decisions_per_episode": res["decisions"] / res["episodes"]}


def measure_numpy(numpy, setup, episodes: int, repeats: int = 3, compact: bool = True,
                  seed: int = 0, runs: list | None = None) -> dict | None:
    """The problem's NumPy baseline ``numpy`` (``BenchPlan.numpy``; None: none) on
    ``setup`` at its batch: median of ``repeats`` runs of ``episodes`` episodes from fresh
    tables (as the JAX runs), or of the given ``runs`` (results made elsewhere, e.g. between
    the JAX runs)."""
    if numpy is None:
        return None
    if runs is None:
        runs = [numpy(setup, episodes, seed=seed + r, compact=compact)
                for r in range(repeats)]
    best = median_run(runs)
    out = _baseline_summary(best)
    out["runs_episodes_per_s"] = [r["episodes_per_s"] for r in runs]
    out["compact"] = compact
    return out


def measure_scipy(scipy, setup, episodes: int, seed: int = 0) -> dict | None:
    """The problem's per-episode scipy baseline ``scipy`` (``BenchPlan.scipy``; None: none)
    on ``setup`` for ``episodes`` episodes (one run); None without scipy installed."""
    if scipy is None or not scipy_episodes.have_scipy():
        return None
    res = scipy(setup, episodes, seed=seed)
    out = _baseline_summary(res)
    out["options"] = res["options"]
    return out


def check_one_device_no_horizon(name: str, kind: str, devices: int, horizon, unit: str):
    """ValueError unless ``devices == 1`` and ``horizon`` is None (the time-stepped
    benchmarks run on one device and count ``unit`` per run, not episodes)."""
    if devices != 1:
        raise ValueError(f"{name}: the {kind} benchmark runs on one device, got "
                         f"devices={devices}")
    if horizon is not None:
        raise ValueError(f"{name}: the {kind} benchmark has no horizon (give --episodes, "
                         f"the {unit} per run)")


#: ``kind`` of the records of ``bench_system`` (the Q engine) and of ``decision_record``.
EPISODES_KIND, DECISIONS_KIND = "episodes", "decisions"


def decision_record(name: str, per_batch: list, decisions: int) -> dict:
    """The record of a time-stepped decision benchmark (a vmapped task step, e.g. of a
    walker with contacts) from its per-batch measurements (each with
    ``jax_decisions_per_s``, ``jax_instance_steps_per_s``, ``batch``,
    ``steps_per_decision``, ``sweeps`` and, with a NumPy twin, ``numpy_decisions_per_s`` and
    ``median_ratio``): keys ``system``, ``kind`` (``DECISIONS_KIND``), ``decisions_per_s``,
    ``instance_steps_per_s``, ``baselines`` ({'numpy_twin'} decisions/s or {}), ``ratios``,
    ``batch``, ``decisions``, ``steps_per_decision``, ``sweeps``, ``per_batch``,
    ``machine`` (the fastest batch's figures)."""
    best = max(per_batch, key=lambda r: r["jax_decisions_per_s"])
    twin = best.get("numpy_decisions_per_s")
    return {
        "system": name, "kind": DECISIONS_KIND,
        "decisions_per_s": best["jax_decisions_per_s"],
        "instance_steps_per_s": best["jax_instance_steps_per_s"],
        "baselines": {"numpy_twin": twin} if twin else {},
        "ratios": {"jax/numpy_twin": best["median_ratio"]} if twin else {},
        "devices": 1, "batch": best["batch"], "decisions": decisions,
        "steps_per_decision": best["steps_per_decision"], "sweeps": best["sweeps"],
        "per_batch": per_batch, "machine": machine(),
    }


def _recorder(run, setup, episodes: int, seed: int, out: list):
    """``r -> out.append(run(setup, episodes, seed=seed + r))``: a baseline run per call."""
    return lambda r: out.append(run(setup, episodes, seed=seed + r))


def _in_turn(*calls):
    """``r -> call(r)`` for each of ``calls`` (None skipped), in order."""
    calls = [c for c in calls if c is not None]
    if not calls:
        return None

    def run(r):
        for c in calls:
            c(r)
    return run


def check_devices(devices: int) -> None:
    """Refuse a device count this process cannot run (before any measurement)."""
    if not isinstance(devices, int) or devices < 1:
        raise ValueError(f"devices must be a positive integer, got {devices!r}")
    if devices == 1:
        return
    have = jax.device_count()
    if have < devices:
        raise ValueError(
            f"--devices {devices}: JAX sees {have} device(s); on a CPU start the process with "
            f"XLA_FLAGS=--xla_force_host_platform_device_count={devices} set before JAX "
            "starts")


def bench_system(name: str, batches=None, devices: int = 1, repeats: int = 3, *,
                 episodes: int | None = None, scipy_episodes: int | None = None,
                 baselines: bool = True, full_horizon_baseline: bool = True,
                 horizon: int | None = None, seed: int = 0, **options) -> dict:
    """Benchmark one problem: JAX learning throughput per batch, baselines in the same run.

    Args:
      name: a problem with a ``BenchPlan`` (``bench_systems()``); a plan with a ``runner``
        (e.g. an M-table or time-stepped benchmark) returns the runner's record.
      batches: batch sizes (default the plan's), measured in ascending order.
      devices: JAX devices each batch is split over (see module docstring).
      repeats: timed runs per batch (median reported), after one warm-up run.
      episodes: episodes per timed run (default the plan's, whole batches).
      scipy_episodes: episodes of the scipy baseline (default the plan's, a few hundred).
      baselines: measure the baselines (NumPy per batch, scipy once).
      full_horizon_baseline: also NumPy without dropping finished episodes.
      horizon: decisions per episode (default the problem's).
      options: the plan's own options (``BenchPlan.options``, e.g. the compass walker's
        slope, interval (τ) and substeps), None: the plan's default.

    Returns a dict: ``system``, ``kind`` (``EPISODES_KIND``; a runner's record has its
    own), ``episodes_per_s`` and ``batch`` of the fastest batch,
    ``baselines`` ({'scipy_per_episode', 'numpy_vectorized'} episodes/s, NumPy at that
    batch), ``ratios``, ``devices``, ``slope``, ``interval``, ``substeps``, ``horizon``,
    ``per_batch`` (all figures per batch), ``baseline_details`` and ``machine``.
    """
    check_devices(devices)
    plan = bench_plan(name)
    batches = sorted(int(b) for b in (plan.batches if batches is None else batches))
    if not batches or batches[0] < 1:
        raise ValueError(f"batch sizes must be positive integers, got {batches}")
    if not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be a positive integer, got {repeats!r}")
    for label, v in (("episodes", episodes), ("scipy_episodes", scipy_episodes)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
            raise ValueError(f"{label} must be a positive integer or None, got {v!r}")
    episodes = plan.episodes if episodes is None else episodes
    if plan.runner is not None:
        return plan.runner(batches, devices, repeats, name=name, episodes=episodes,
                           baselines=baselines, horizon=horizon, seed=seed,
                           **{k: v for k, v in options.items() if v is not None})
    per_batch = []
    setup = None
    for b in batches:
        setup = bench_setup(name, b, horizon, **options)
        if b % devices:
            raise ValueError(f"batch {b} must be divisible by devices ({devices})")
        n_np = max(1, -(-episodes // b)) * b  # the JAX runs' episodes (whole batches)
        np_runs = []  # NumPy run r right after JAX run r: under the same machine load
        nb_runs = []  # then numba run r
        with_numba = baselines and plan.numba is not None and numba_q.have_numba()
        if with_numba:  # compile (and warm) before the timed rounds
            plan.numba(setup, min(n_np, b), seed=seed)
        between = _in_turn(
            _recorder(plan.numpy, setup, n_np, seed, np_runs)
            if baselines and plan.numpy is not None else None,
            _recorder(plan.numba, setup, n_np, seed, nb_runs) if with_numba else None)
        rec = measure_jax(setup, episodes, repeats, seed, devices, between)
        if baselines:
            rec["numpy_vectorized"] = measure_numpy(plan.numpy, setup, n_np, repeats, True,
                                                    seed, runs=np_runs or None)
            if np_runs:
                rec["paired_ratios"] = [j / n["episodes_per_s"] for j, n in
                                        zip(rec["runs_episodes_per_s"], np_runs, strict=True)]
            if nb_runs:
                rec["numba"] = {k: v for k, v in measure_numpy(
                    plan.numba, setup, n_np, repeats, seed=seed, runs=nb_runs).items()
                    if k != "compact"}
                rec["numba_paired_ratios"] = [
                    j / n["episodes_per_s"]
                    for j, n in zip(rec["runs_episodes_per_s"], nb_runs, strict=True)]
                rec["numba_median_ratio"] = statistics.median(rec["numba_paired_ratios"])
            if full_horizon_baseline:
                rec["numpy_vectorized_full_horizon"] = measure_numpy(plan.numpy, setup, n_np,
                                                                     1, False, seed)
        per_batch.append(rec)
    best = max(per_batch, key=lambda r: r["episodes_per_s"])
    scipy = None
    if baselines:
        n_scipy = plan.scipy_episodes if scipy_episodes is None else scipy_episodes
        scipy = measure_scipy(plan.scipy, setup, n_scipy, seed)
    np_best = best.get("numpy_vectorized")
    nb_best = best.get("numba")
    base = {"scipy_per_episode": scipy and scipy["episodes_per_s"],
            "numpy_vectorized": np_best and np_best["episodes_per_s"],
            "numba": nb_best and nb_best["episodes_per_s"]}
    ratios = {f"jax/{k}": best["episodes_per_s"] / v for k, v in base.items() if v}
    system = setup.task.system
    slope = getattr(system, "slope", None)
    return {
        "system": name,
        "kind": EPISODES_KIND,
        "episodes_per_s": best["episodes_per_s"],
        "baselines": base,
        "ratios": ratios,
        "devices": devices,
        "batch": best["batch"],
        "slope": None if slope is None else float(slope),
        "interval": float(getattr(system, "interval", 1.0)),
        "substeps": int(getattr(system, "substeps", 1)),
        "horizon": int(setup.cfg.horizon),
        "per_batch": per_batch,
        "baseline_details": {"scipy_per_episode": scipy},
        "machine": machine(),
    }


