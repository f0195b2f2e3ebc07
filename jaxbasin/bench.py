"""Throughput benchmarks of the batched learner, with baselines measured in the same run.

``bench_system(name, batches=(...))`` measures, per batch size, how many learning episodes
per second the JAX engine runs (simulation and table update together: ``jaxbasin.learn``'s
``learn`` on the experiment's own setup, fresh tables each run, compile time excluded and
reported separately, the median of ``repeats`` runs after a warm-up run). Beside it, in the
same process and on the same problem (dynamics, decision interval, substeps, horizon, grid,
reward rule), the baselines of ``benchmarks/baselines.py``:

- ``numpy_vectorized``: hand-vectorized NumPy over the batch, finished episodes dropped from
  the arrays (``numpy_vectorized_full_horizon``: the same without dropping, i.e. the work
  the vmapped engine does);
- ``scipy_per_episode``: one episode at a time, ``solve_ivp`` per decision (the thesis's way).

``multi-surface-ball`` benchmarks the M-table learner instead (``jaxbasin.learn.mtable``):
``learn_mtable`` on subtask M2->3 of ``jaxbasin connect``'s defaults (256 height cells,
16384 episodes in batches of 4096, hybrid-integrator flights, horizon 1), against
``numpy_mtable`` of the same file (``numpy_bitset``: NumPy over the batch, packed uint32
bitsets OR-ed in with ``np.bitwise_or.at``), both from empty tables.

Figures reported per batch:

- ``episodes_per_s``: episodes learned per second of wall-clock time (median of repeats);
- ``substeps_per_s``: slot steps × batch / seconds × substeps, the RK4 substeps the vmapped
  engine integrates per second (idle slots at the end of a run included);
- ``paired_ratios``: JAX run r over NumPy run r, each NumPy run made right after its JAX run
  (the NumPy runs are interleaved with the JAX ones, so a change of machine load hits both
  sides of a pair alike);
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

    from jaxbasin.bench import bench_system
    rec = bench_system("compass-walker", batches=(16384, 65536))
    print(rec["episodes_per_s"], rec["baselines"])
"""

from __future__ import annotations

import dataclasses
import importlib.util
import inspect
import os
import platform
import resource
import statistics
import sys
import time
from pathlib import Path

import jax
import numpy as np

from jaxbasin.learn.qlearning import learn
from jaxbasin.systems.compass_walker import THESIS_INTERVAL

#: The M-table system: subtask M2->3 (0-based (1, 2)) of ``jaxbasin connect``'s defaults.
MTABLE_SYSTEM = "multi-surface-ball"
MTABLE_SUBTASK = (1, 2)
BENCH_SYSTEMS = ("compass-walker", "cubic", "gridworld", MTABLE_SYSTEM)
DEFAULT_BATCHES = {"compass-walker": (65536,), "cubic": (16384,), "gridworld": (1024,),
                   MTABLE_SYSTEM: (4096,)}
#: Episodes per timed JAX run (rounded up to whole batches). The walker's 2^21 (about 2 s)
#: is long enough that filling and draining the 65536 slots (the first and last ~10 steps
#: of ~120) costs little, as in the 5·10^6-episode thesis run; runs of 2^19 measured
#: 12-14 % fewer episodes/s (best of 4, interleaved). The M-table subtask: connect's 16384
#: episodes per subtask (one lockstep decision per episode, no slots to fill or drain).
DEFAULT_EPISODES = {"compass-walker": 1 << 21, "cubic": 1 << 19, "gridworld": 1 << 17,
                    MTABLE_SYSTEM: 16384}
#: Episodes of the per-episode scipy baseline ("a few hundred").
DEFAULT_SCIPY_EPISODES = {"compass-walker": 200, "cubic": 300}

_BASELINES_NAME = "jaxbasin_benchmarks_baselines"


def load_baselines():
    """The module ``benchmarks/baselines.py`` of a source checkout, or None without one
    (the baselines are not part of the installed package)."""
    if _BASELINES_NAME in sys.modules:
        return sys.modules[_BASELINES_NAME]
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "baselines.py"
    if not path.exists():
        return None
    spec = importlib.util.spec_from_file_location(_BASELINES_NAME, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[_BASELINES_NAME] = module  # dataclasses look their module up here
    spec.loader.exec_module(module)
    return module


def bench_setup(name: str, batch: int, *, slope: float = 0.009,
                interval: float = THESIS_INTERVAL, substeps: int = 4,
                horizon: int | None = None):
    """The experiment setup benchmarked for ``name`` at ``batch``: the one ``jaxbasin learn``
    runs (``jaxbasin.experiments.basins``), with the compass walker's slope, decision
    interval (τ), substeps and horizon as given (defaults: the thesis settings)."""
    from jaxbasin.experiments import basins as ex

    if name == "compass-walker":
        setup = ex.walker_setup(batch=batch, episodes=batch, slope=slope, substeps=substeps,
                                horizon=10 if horizon is None else horizon)
        walker = dataclasses.replace(setup.task.system, interval=float(interval))
        task = dataclasses.replace(setup.task, system=walker)
        return dataclasses.replace(setup, task=task,
                                   extras={**setup.extras, "interval": float(interval)})
    kw = {} if horizon is None else {"horizon": horizon}
    if name == "cubic":
        return ex.cubic_setup(passive=False, batch=batch, episodes=batch, **kw)
    if name == "gridworld":
        return ex.gridworld_setup(batch=batch, episodes=batch, **kw)
    if name == MTABLE_SYSTEM:
        raise ValueError(f"{MTABLE_SYSTEM} is an M-table task: its setup is mtable_setup()")
    raise ValueError(f"unknown benchmark system {name!r}; known: {', '.join(BENCH_SYSTEMS)}")


def _peak_rss_mib() -> float:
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
    rss0 = _peak_rss_mib()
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
        "peak_rss_delta_mib": max(0.0, _peak_rss_mib() - rss0),
        "table_mib": np.asarray(warm.q).nbytes / 2**20,
    }


def _median_run(runs: list) -> dict:
    """The run of median episodes/s (the upper middle one for an even count)."""
    return sorted(runs, key=lambda r: r["episodes_per_s"])[len(runs) // 2]


def _baseline_summary(res: dict) -> dict:
    return {"episodes_per_s": res["episodes_per_s"], "episodes": res["episodes"],
            "seconds": res["seconds"], "batch": res["batch"],
            "decisions_per_episode": res["decisions"] / res["episodes"]}


def measure_numpy(setup, episodes: int, repeats: int = 3, compact: bool = True,
                  seed: int = 0, runs: list | None = None) -> dict | None:
    """``numpy_vectorized`` on ``setup`` at its batch: median of ``repeats`` runs of
    ``episodes`` episodes from fresh tables (as the JAX runs), or of the given ``runs``
    (results of ``numpy_vectorized`` made elsewhere, e.g. between the JAX runs)."""
    bl = load_baselines()
    if bl is None or setup.name not in ("compass-walker", "cubic"):
        return None
    if runs is None:
        runs = [bl.numpy_vectorized(setup, episodes, seed=seed + r, compact=compact)
                for r in range(repeats)]
    best = _median_run(runs)
    out = _baseline_summary(best)
    out["runs_episodes_per_s"] = [r["episodes_per_s"] for r in runs]
    out["compact"] = compact
    return out


def measure_scipy(setup, episodes: int, seed: int = 0) -> dict | None:
    """``scipy_per_episode`` on ``setup`` for ``episodes`` episodes (one run)."""
    bl = load_baselines()
    if bl is None or setup.name not in ("compass-walker", "cubic"):
        return None
    res = bl.scipy_per_episode(setup, episodes, seed=seed)
    out = _baseline_summary(res)
    out["options"] = res["options"]
    return out


def mtable_setup(batch: int, episodes: int, horizon: int | None = None,
                 transition: str = "integrator"):
    """The ``MultiSurfaceSetup`` benchmarked for ``multi-surface-ball``: connect's defaults
    with the given batch, episodes per run, horizon (default 1) and flight ``transition``
    ('integrator', the hybrid RK4 of connect; 'closed_form', the exact apex map, which
    leaves the M-table logic alone to be timed)."""
    from jaxbasin.experiments.multi_surface import MultiSurfaceSetup

    kw = {} if horizon is None else {"horizon": horizon}
    return MultiSurfaceSetup(batch=batch, episodes=episodes, transition=transition, **kw)


def measure_jax_mtable(setup, episodes: int, repeats: int = 3, seed: int = 0,
                       subtask=MTABLE_SUBTASK) -> dict:
    """M-learning throughput of ``learn_mtable`` on ``subtask`` of ``setup``: one warm-up
    run (its compile time reported), then the median of ``repeats`` runs of ``episodes``
    (whole batches) from empty tables, compile time excluded."""
    from jaxbasin.learn.mtable import learn_mtable

    task, cfg = setup.task(*subtask), setup.mconfig()
    episodes = max(1, -(-episodes // cfg.batch)) * cfg.batch
    rss0 = _peak_rss_mib()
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
        "peak_rss_delta_mib": max(0.0, _peak_rss_mib() - rss0),
        "table_mib": warm.nbytes / 2**20,
    }


def measure_numpy_mtable(setup, episodes: int, repeats: int = 3, seed: int = 0,
                         subtask=MTABLE_SUBTASK) -> dict | None:
    """``numpy_mtable`` (benchmarks/baselines.py) on the same subtask at the same batch:
    median of ``repeats`` runs of ``episodes`` from empty tables; None without the file."""
    bl = load_baselines()
    if bl is None:
        return None
    batch = setup.mconfig().batch
    runs = [bl.numpy_mtable(setup, *subtask, episodes, batch=batch, seed=seed + r)
            for r in range(repeats)]
    mid = _median_run(runs)
    return {"episodes_per_s": mid["episodes_per_s"], "episodes": mid["episodes"],
            "seconds": mid["seconds"], "batch": mid["batch"],
            "goal_hits_per_episode": mid["goal_hits"] / mid["episodes"],
            "runs_episodes_per_s": [r["episodes_per_s"] for r in runs]}


def bench_mtable(batches=None, devices: int = 1, repeats: int = 3, *,
                 episodes: int | None = None, baselines: bool = True,
                 horizon: int | None = None, seed: int = 0,
                 transition: str = "integrator") -> dict:
    """``bench_system("multi-surface-ball", ...)``: JAX ``learn_mtable`` against the NumPy
    bitset learner, per batch, in the same process (module docstring). Returns a record
    with the keys of ``bench_system``'s (``slope``, ``interval``, ``substeps`` None) plus
    ``subtask``, ``grid``, ``dt``, ``max_steps``, ``transition`` and
    ``episodes_per_run``."""
    if devices != 1:
        raise ValueError(f"{MTABLE_SYSTEM}: the M-table learner runs on one device, got "
                         f"devices={devices}")
    batches = sorted(int(b) for b in (DEFAULT_BATCHES[MTABLE_SYSTEM] if batches is None
                                       else batches))
    episodes = DEFAULT_EPISODES[MTABLE_SYSTEM] if episodes is None else episodes
    per_batch, setup = [], None
    for b in batches:
        setup = mtable_setup(b, episodes, horizon, transition)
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
        "system": MTABLE_SYSTEM,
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


def _recorder(run, setup, episodes: int, seed: int, out: list):
    """``r -> out.append(run(setup, episodes, seed=seed + r))``: a baseline run per call."""
    return lambda r: out.append(run(setup, episodes, seed=seed + r))


def check_devices(devices: int) -> None:
    """Refuse a device count this process cannot run (before any measurement)."""
    if not isinstance(devices, int) or devices < 1:
        raise ValueError(f"devices must be a positive integer, got {devices!r}")
    if devices == 1:
        return
    if "devices" not in inspect.signature(learn).parameters:
        raise ValueError(f"--devices {devices}: this jaxbasin.learn does not shard episodes "
                         "over devices; benchmark with --devices 1")
    have = jax.device_count()
    if have < devices:
        raise ValueError(
            f"--devices {devices}: JAX sees {have} device(s); on a CPU start the process with "
            f"XLA_FLAGS=--xla_force_host_platform_device_count={devices} set before JAX "
            "starts")


def bench_system(name: str, batches=None, devices: int = 1, repeats: int = 3, *,
                 episodes: int | None = None, scipy_episodes: int | None = None,
                 baselines: bool = True, full_horizon_baseline: bool = True,
                 slope: float = 0.009, interval: float = THESIS_INTERVAL, substeps: int = 4,
                 horizon: int | None = None, seed: int = 0,
                 transition: str = "integrator") -> dict:
    """Benchmark one system: JAX learning throughput per batch, baselines in the same run.

    Args:
      name: 'compass-walker', 'cubic' or 'gridworld' (no baselines for the gridworld), or
        'multi-surface-ball' (M-table learner, ``bench_mtable``; NumPy baseline only).
      batches: batch sizes (default ``DEFAULT_BATCHES[name]``), measured in ascending order.
      devices: JAX devices each batch is split over (see module docstring).
      repeats: timed runs per batch (median reported), after one warm-up run.
      episodes: episodes per timed run (default ``DEFAULT_EPISODES[name]``, whole batches).
      scipy_episodes: episodes of the scipy baseline (default a few hundred).
      baselines: measure the baselines (NumPy per batch, scipy once).
      full_horizon_baseline: also NumPy without dropping finished episodes.
      slope, interval, substeps, horizon: compass-walker settings (default: the thesis's:
        γ = 0.009, 0.3132 τ, 4 RK4 substeps, 10 decisions).
      transition: multi-surface-ball flights, 'integrator' or 'closed_form' (both sides).

    Returns a dict: ``system``, ``episodes_per_s`` and ``batch`` of the fastest batch,
    ``baselines`` ({'scipy_per_episode', 'numpy_vectorized'} episodes/s, NumPy at that
    batch), ``ratios``, ``devices``, ``slope``, ``interval``, ``substeps``, ``horizon``,
    ``per_batch`` (all figures per batch), ``baseline_details`` and ``machine``.
    """
    check_devices(devices)
    if name not in BENCH_SYSTEMS:
        raise ValueError(f"unknown benchmark system {name!r}; known: {', '.join(BENCH_SYSTEMS)}")
    batches = sorted(int(b) for b in (DEFAULT_BATCHES[name] if batches is None else batches))
    if not batches or batches[0] < 1:
        raise ValueError(f"batch sizes must be positive integers, got {batches}")
    if not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be a positive integer, got {repeats!r}")
    for label, v in (("episodes", episodes), ("scipy_episodes", scipy_episodes)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
            raise ValueError(f"{label} must be a positive integer or None, got {v!r}")
    if name == MTABLE_SYSTEM:
        return bench_mtable(batches, devices, repeats, episodes=episodes,
                            baselines=baselines, horizon=horizon, seed=seed,
                            transition=transition)
    episodes = DEFAULT_EPISODES[name] if episodes is None else episodes
    kw = {"slope": slope, "interval": interval, "substeps": substeps, "horizon": horizon}
    per_batch = []
    setup = None
    for b in batches:
        setup = bench_setup(name, b, **kw)
        if b % devices:
            raise ValueError(f"batch {b} must be divisible by devices ({devices})")
        bl = load_baselines() if baselines and name in ("compass-walker", "cubic") else None
        n_np = max(1, -(-episodes // b)) * b  # the JAX runs' episodes (whole batches)
        np_runs = []  # NumPy run r right after JAX run r: under the same machine load
        between = None if bl is None else _recorder(bl.numpy_vectorized, setup, n_np, seed,
                                                    np_runs)
        rec = measure_jax(setup, episodes, repeats, seed, devices, between)
        if baselines:
            rec["numpy_vectorized"] = measure_numpy(setup, n_np, repeats, True, seed,
                                                    runs=np_runs or None)
            if np_runs:
                rec["paired_ratios"] = [j / n["episodes_per_s"] for j, n in
                                        zip(rec["runs_episodes_per_s"], np_runs, strict=True)]
            if full_horizon_baseline:
                rec["numpy_vectorized_full_horizon"] = measure_numpy(setup, n_np, 1, False,
                                                                     seed)
        per_batch.append(rec)
    best = max(per_batch, key=lambda r: r["episodes_per_s"])
    scipy = None
    if baselines:
        n_scipy = DEFAULT_SCIPY_EPISODES.get(name, 200) if scipy_episodes is None \
            else scipy_episodes
        scipy = measure_scipy(setup, n_scipy, seed)
    np_best = best.get("numpy_vectorized")
    base = {"scipy_per_episode": scipy and scipy["episodes_per_s"],
            "numpy_vectorized": np_best and np_best["episodes_per_s"]}
    ratios = {f"jax/{k}": best["episodes_per_s"] / v for k, v in base.items() if v}
    system = setup.task.system
    return {
        "system": name,
        "episodes_per_s": best["episodes_per_s"],
        "baselines": base,
        "ratios": ratios,
        "devices": devices,
        "batch": best["batch"],
        "slope": float(system.slope) if name == "compass-walker" else None,
        "interval": float(getattr(system, "interval", 1.0)),
        "substeps": int(getattr(system, "substeps", 1)),
        "horizon": int(setup.cfg.horizon),
        "per_batch": per_batch,
        "baseline_details": {"scipy_per_episode": scipy},
        "machine": machine(),
    }


def machine() -> dict:
    """What the figures were measured on."""
    return {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine(),
            "jax": jax.__version__, "backend": jax.default_backend(),
            "jax_devices": jax.device_count(), "numpy": np.__version__,
            "time": time.strftime("%Y-%m-%d %H:%M:%S")}
