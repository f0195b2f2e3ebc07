"""Throughput benchmarks of the batched learner, with baselines measured in the same run.

``bench_system(name, batches=(...))`` measures, per batch size, how many learning episodes
per second the JAX engine runs (simulation and table update together: ``jaxbasin.learn``'s
``learn`` on the experiment's own setup, fresh tables each run, compile time excluded and
reported separately, the median of ``repeats`` runs after a warm-up run). Beside it, in the
same process and on the same problem (dynamics, decision interval, substeps, horizon, grid,
reward rule), the baselines of ``jaxbasin.baselines``:

- ``numpy_vectorized``: hand-vectorized NumPy over the batch, finished episodes dropped from
  the arrays (``numpy_vectorized_full_horizon``: the same without dropping, i.e. the work
  the vmapped engine does);
- ``scipy_per_episode``: one episode at a time, ``solve_ivp`` per decision (the thesis's way).

``multi-surface-ball`` benchmarks the M-table learner instead (``jaxbasin.learn.mtable``):
``learn_mtable`` on subtask M2->3 of ``jaxbasin connect``'s defaults (256 height cells,
16384 episodes in batches of 4096, hybrid-integrator flights, horizon 1), against
``numpy_mtable`` of ``jaxbasin.systems.multi_surface_ball.numpy_twin`` (``numpy_bitset``: NumPy over the batch,
packed uint32 bitsets OR-ed in with ``np.bitwise_or.at``), both from empty tables.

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

    from jaxbasin.problems.bench import bench_system
    rec = bench_system("compass-walker", batches=(16384, 65536))
    print(rec["episodes_per_s"], rec["baselines"])
"""

from __future__ import annotations

import os
import platform
import resource
import statistics
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.baselines import scipy_episodes
from jaxbasin.learn.qlearning import learn
from jaxbasin.problems import registry
from jaxbasin.systems.multi_surface_ball import numpy_twin as numpy_m

#: The M-table subtask benchmarked: M2->3 (0-based (1, 2)) of ``jaxbasin connect``'s defaults.
MTABLE_SUBTASK = (1, 2)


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


def bench_setup(name: str, batch: int, horizon: int | None = None, **options):
    """The experiment setup benchmarked for ``name`` at ``batch``: the one ``jaxbasin learn``
    runs, with the problem's bench options (the compass walker's slope, interval (τ) and
    substeps) as given; None or absent: the problem's defaults."""
    plan = bench_plan(name)
    unknown = sorted(k for k, v in options.items() if v is not None and k not in plan.options)
    if unknown:
        raise ValueError(f"{name} takes no bench option {', '.join(unknown)} (it takes: "
                         f"{', '.join(plan.options) or 'none'})")
    return plan.setup(batch, horizon, **{k: v for k, v in options.items() if v is not None})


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
    best = _median_run(runs)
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


def mtable_setup(batch: int, episodes: int, horizon: int | None = None,
                 flight: str = "integrator"):
    """The ``MultiSurfaceSetup`` benchmarked for ``multi-surface-ball``: connect's defaults
    with the given batch, episodes per run, horizon (default 1) and ``flight``
    ('integrator', the hybrid RK4 of connect; 'closed_form', the exact apex map, which
    leaves the M-table logic alone to be timed)."""
    from jaxbasin.systems.multi_surface_ball.problem import MultiSurfaceSetup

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
    """``numpy_mtable`` (``jaxbasin.systems.multi_surface_ball.numpy_twin``) on the same subtask at the same
    batch: median of ``repeats`` runs of ``episodes`` from empty tables."""
    batch = setup.mconfig().batch
    runs = [numpy_m.numpy_mtable(setup, *subtask, episodes, batch=batch, seed=seed + r)
            for r in range(repeats)]
    mid = _median_run(runs)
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


def _check_one_device_no_horizon(name: str, kind: str, devices: int, horizon, unit: str):
    """ValueError unless ``devices == 1`` and ``horizon`` is None (the time-stepped
    benchmarks run on one device and count ``unit`` per run, not episodes)."""
    if devices != 1:
        raise ValueError(f"{name}: the {kind} benchmark runs on one device, got "
                         f"devices={devices}")
    if horizon is not None:
        raise ValueError(f"{name}: the {kind} benchmark has no horizon (give --episodes, "
                         f"the {unit} per run)")


def bench_two_carts(batches, devices: int = 1, repeats: int = 3, *, episodes: int,
                    baselines: bool = True, horizon: int | None = None, seed: int = 0,
                    sweeps: int = 50, name: str = "two-carts") -> dict:
    """The two carts' benchmark (their ``BenchPlan.runner``): the vmapped Moreau
    time-stepper against its hand-vectorized NumPy twin, per batch, in the same run
    (``jaxbasin.systems.two_carts.numpy_twin``). ``episodes`` is the Moreau steps per timed
    run (each of ``batch`` instances), ``sweeps`` the Gauss–Seidel sweeps per step. Figures
    are instance-steps per second."""
    from jaxbasin.systems.two_carts import numpy_twin as numpy_timestepping

    _check_one_device_no_horizon(name, "time-stepper", devices, horizon, "steps")
    if not baselines:
        raise ValueError(f"{name}: the time-stepper benchmark always runs its NumPy twin")
    per_batch = [numpy_timestepping.measure(b, episodes, sweeps, repeats) for b in batches]
    best = max(per_batch, key=lambda r: r["jax_instance_steps_per_s"])
    return {
        "system": name,
        "kind": "timestepping",
        "instance_steps_per_s": best["jax_instance_steps_per_s"],
        "baselines": {"numpy_twin": best["numpy_instance_steps_per_s"]},
        "ratios": {"jax/numpy_twin": best["median_ratio"]},
        "devices": 1, "batch": best["batch"], "steps": episodes, "sweeps": sweeps,
        "per_batch": per_batch, "machine": machine(),
    }


def multilink_task(name: str):
    """The decision task benchmarked for ``four-link`` (the push-recovery task,
    ``push_recovery_task``) and ``seven-link`` (the same scheme on the seven-link walker:
    its torque patterns held for ``PUSH_STEPS`` steps of ``PUSH_DT``, its sweeps, FAIL when
    a fall point touches the ground)."""
    from jaxbasin.systems.multilink import problem as pr

    if name == "four-link":
        return pr.push_recovery_task()
    from jaxbasin.core.grid import uniform_grid
    from jaxbasin.systems.multilink.dynamics import SevenLinkWalker
    from jaxbasin.tasks.timestepped import TimeSteppedTask

    walker = SevenLinkWalker()
    return TimeSteppedTask(walker, pr.walker_settings(walker),
                           jnp.asarray(walker.torque_patterns(), jnp.float32),
                           uniform_grid([-1.0], [1.0], [4]), None, pr.PushOutcome(walker),
                           steps=pr.PUSH_STEPS, features=lambda st: st.q[2:3])


def multilink_starts(task, name: str, batch: int, seed: int = 0):
    """``(points (batch, 2n), actions (batch,))``: four-link: pushes uniform over the push
    window (``PushSampler``); seven-link: the stance with the hip velocity uniform in
    ±0.3 m/s (rigid rotation about the front or rear sole: the twin of a small push).
    Actions uniform over the torque patterns."""
    rng = np.random.default_rng(seed)
    if name == "four-link":
        u = jnp.asarray(rng.uniform(size=(batch, 2)), jnp.float32)
        points = np.asarray(jax.vmap(task.sampler.sample)(u), np.float32)
    else:
        walker = task.system
        q0 = np.asarray(walker.stance_q(jnp.float32))
        q = np.repeat(q0[None], batch, 0)
        v = np.zeros_like(q)
        v[:, 0] = rng.uniform(-0.3, 0.3, batch)  # torso's horizontal velocity (m/s)
        points = np.concatenate([q, v], 1).astype(np.float32)
    return points, rng.integers(0, task.n_actions, batch).astype(np.int32)


def measure_multilink(name: str, batch: int, decisions: int, repeats: int = 3,
                      seed: int = 0) -> dict:
    """JAX decisions/s of ``vmap(task.step)`` of ``multilink_task(name)`` on ``batch``
    instances: ``decisions`` decisions in one ``fori_loop``, compile time excluded (one
    warm-up), median of ``repeats`` runs. No NumPy twin (compass-contact has one)."""
    task = multilink_task(name)
    points, actions = multilink_starts(task, name, batch, seed)
    jp, ja = jnp.asarray(points), jnp.asarray(actions)

    @jax.jit
    def run(task, points, actions):
        s = jax.vmap(task.at)(points)
        step = jax.vmap(task.step)
        return jax.lax.fori_loop(0, decisions, lambda _, s: step(s, actions), s)

    t0 = time.perf_counter()
    final = jax.block_until_ready(run(task, jp, ja))
    compile_s = time.perf_counter() - t0
    secs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        final = jax.block_until_ready(run(task, jp, ja))
        secs.append(time.perf_counter() - t0)
    work = batch * decisions
    steps = int(task.steps)
    status = np.bincount(np.asarray(final.status), minlength=6)
    return {"batch": batch, "decisions": decisions, "steps_per_decision": steps,
            "sweeps": int(task.settings.iterations), "jax_compile_s": round(compile_s, 2),
            "jax_decisions_per_s": work / statistics.median(secs),
            "jax_instance_steps_per_s": work * steps / statistics.median(secs),
            "runs_s": [round(x, 3) for x in secs],
            "final_status_counts": status.tolist()}


def bench_walker(batches, devices: int = 1, repeats: int = 3, *, episodes: int,
                 baselines: bool = True, horizon: int | None = None, seed: int = 0,
                 name: str = "compass-contact") -> dict:
    """A time-stepped walker's throughput (its ``BenchPlan.runner``): decisions per second
    of the vmapped learning-task decision, per batch; ``episodes`` is the decisions per
    timed run (compass-contact: 31 Moreau steps of 1e-2 τ with 20 sweeps,
    ``contact_walker_setup``; four-link and seven-link: ``PUSH_STEPS`` = 20 steps of
    ``PUSH_DT`` = 5 ms with 100 and 300 sweeps, ``push_recovery.walker_settings``).
    compass-contact also runs its hand-vectorized NumPy twin in the same run
    (``jaxbasin.systems.compass_contact.numpy_twin``: paired runs, median ratio); the
    multilinks have no twin. Record keys: ``system``, ``kind`` ('walker'),
    ``decisions_per_s``, ``instance_steps_per_s``, ``baselines`` ({'numpy_twin'} decisions/s
    or {}), ``ratios``, ``batch``, ``decisions``, ``steps_per_decision``, ``sweeps``,
    ``per_batch``, ``machine``."""
    _check_one_device_no_horizon(name, "walker", devices, horizon, "decisions")
    if name == "compass-contact":
        from jaxbasin.systems.compass_contact import numpy_twin as numpy_compass_contact

        if not baselines:
            raise ValueError(f"{name}: the walker benchmark always runs its NumPy twin")
        per_batch = [numpy_compass_contact.measure(b, episodes, repeats, seed)
                     for b in batches]
    else:
        per_batch = [measure_multilink(name, b, episodes, repeats, seed) for b in batches]
    best = max(per_batch, key=lambda r: r["jax_decisions_per_s"])
    twin = best.get("numpy_decisions_per_s")
    return {
        "system": name, "kind": "walker",
        "decisions_per_s": best["jax_decisions_per_s"],
        "instance_steps_per_s": best["jax_instance_steps_per_s"],
        "baselines": {"numpy_twin": twin} if twin else {},
        "ratios": {"jax/numpy_twin": best["median_ratio"]} if twin else {},
        "devices": 1, "batch": best["batch"], "decisions": episodes,
        "steps_per_decision": best["steps_per_decision"], "sweeps": best["sweeps"],
        "per_batch": per_batch, "machine": machine(),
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
      name: a problem with a ``BenchPlan`` (``bench_systems()``: the compass walker, cubic
        and gridworld (no baselines) with Q-learning; the multi-surface ball with M-tables,
        ``bench_mtable``, NumPy baseline only).
      batches: batch sizes (default the plan's), measured in ascending order.
      devices: JAX devices each batch is split over (see module docstring).
      repeats: timed runs per batch (median reported), after one warm-up run.
      episodes: episodes per timed run (default the plan's, whole batches).
      scipy_episodes: episodes of the scipy baseline (default the plan's, a few hundred).
      baselines: measure the baselines (NumPy per batch, scipy once).
      full_horizon_baseline: also NumPy without dropping finished episodes.
      horizon: decisions per episode (default the problem's).
      options: the plan's own options (``BenchPlan.options``): the compass walker's slope,
        interval (τ) and substeps; the multi-surface ball's flight ('integrator' or
        'closed_form', both sides).

    Returns a dict: ``system``, ``episodes_per_s`` and ``batch`` of the fastest batch,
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
        return plan.runner(batches, devices, repeats, episodes=episodes,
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
        between = (_recorder(plan.numpy, setup, n_np, seed, np_runs)
                   if baselines and plan.numpy is not None else None)
        rec = measure_jax(setup, episodes, repeats, seed, devices, between)
        if baselines:
            rec["numpy_vectorized"] = measure_numpy(plan.numpy, setup, n_np, repeats, True,
                                                    seed, runs=np_runs or None)
            if np_runs:
                rec["paired_ratios"] = [j / n["episodes_per_s"] for j, n in
                                        zip(rec["runs_episodes_per_s"], np_runs, strict=True)]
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
    base = {"scipy_per_episode": scipy and scipy["episodes_per_s"],
            "numpy_vectorized": np_best and np_best["episodes_per_s"]}
    ratios = {f"jax/{k}": best["episodes_per_s"] / v for k, v in base.items() if v}
    system = setup.task.system
    slope = getattr(system, "slope", None)
    return {
        "system": name,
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


def machine() -> dict:
    """What the figures were measured on."""
    return {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine(),
            "jax": jax.__version__, "backend": jax.default_backend(),
            "jax_devices": jax.device_count(), "numpy": np.__version__,
            "time": time.strftime("%Y-%m-%d %H:%M:%S")}
