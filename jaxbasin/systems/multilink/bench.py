"""The four- and seven-link walkers' benchmark (their ``BenchPlan.runner``): decisions per
second of the vmapped learning-task decision (no NumPy twin)."""

from __future__ import annotations

import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.system import STATUS_NAMES
from jaxbasin.problems.bench import check_one_device_no_horizon, decision_record


def multilink_task(name: str):
    """The decision task benchmarked for ``four-link`` (the push-recovery task,
    ``push_recovery_task``) and ``seven-link`` (the same scheme on the seven-link walker:
    its torque patterns held for ``PUSH_STEPS`` steps of ``PUSH_DT``, its sweeps, FAIL when
    a fall point touches the ground)."""
    from .push_recovery import (
        PUSH_STEPS,
        PushOutcome,
        multilink_settings,
        push_recovery_task,
    )

    if name == "four-link":
        return push_recovery_task()
    from jaxbasin.core.grid import uniform_grid
    from jaxbasin.tasks.timestepped import TimeSteppedTask

    from .dynamics import SevenLinkWalker

    walker = SevenLinkWalker()
    return TimeSteppedTask(walker, multilink_settings(walker),
                           jnp.asarray(walker.torque_patterns(), jnp.float32),
                           uniform_grid([-1.0], [1.0], [4]), None, PushOutcome(walker),
                           steps=PUSH_STEPS, features=lambda st: st.q[2:3])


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
    status = np.bincount(np.asarray(final.status), minlength=len(STATUS_NAMES))
    return {"batch": batch, "decisions": decisions, "steps_per_decision": steps,
            "sweeps": int(task.settings.iterations), "jax_compile_s": round(compile_s, 2),
            "jax_decisions_per_s": work / statistics.median(secs),
            "jax_instance_steps_per_s": work * steps / statistics.median(secs),
            "runs_s": [round(x, 3) for x in secs],
            "final_status_counts": status.tolist()}


def bench_multilink(batches, devices: int = 1, repeats: int = 3, *, episodes: int,
                    baselines: bool = True, horizon: int | None = None, seed: int = 0,
                    name: str = "four-link") -> dict:
    """The four- or seven-link walker's throughput: decisions per second of the vmapped
    learning-task decision per batch (``measure_multilink``), ``episodes`` decisions per
    timed run (``PUSH_STEPS`` = 20 steps of ``PUSH_DT`` = 5 ms with 100 and 300 sweeps,
    ``push_recovery.multilink_settings``). No NumPy twin; the record is
    ``jaxbasin.problems.bench.decision_record``'s."""
    check_one_device_no_horizon(name, "walker", devices, horizon, "decisions")
    per_batch = [measure_multilink(name, b, episodes, repeats, seed) for b in batches]
    return decision_record(name, per_batch, episodes)
