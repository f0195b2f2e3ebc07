"""The two carts' benchmark (their ``BenchPlan.runner``): the vmapped Moreau time-stepper
against its hand-vectorized NumPy twin (``numpy_twin``), in the same run."""

from __future__ import annotations

from jaxbasin.core.machine import machine
from jaxbasin.problems.bench import check_one_device_no_horizon
from jaxbasin.problems.checks import positive_int
from jaxbasin.problems.problem import Option

#: ``jaxbasin bench two-carts --sweeps``: its ``BenchPlan.options``.
SWEEPS_OPTION = Option(("--sweeps",), {
    "type": positive_int,
    "help": "Gauss-Seidel sweeps per Moreau step (default 50); --episodes is then the steps "
            "per run (default 1000)"})


def bench_two_carts(batches, devices: int = 1, repeats: int = 3, *, episodes: int,
                    baselines: bool = True, horizon: int | None = None, seed: int = 0,
                    sweeps: int = 50, name: str = "two-carts") -> dict:
    """The two carts' benchmark (their ``BenchPlan.runner``): the vmapped Moreau
    time-stepper against its hand-vectorized NumPy twin, per batch, in the same run
    (``jaxbasin.systems.two_carts.numpy_twin``). ``episodes`` is the Moreau steps per timed
    run (each of ``batch`` instances), ``sweeps`` the Gauss–Seidel sweeps per step. Figures
    are instance-steps per second."""
    from . import numpy_twin as numpy_timestepping

    check_one_device_no_horizon(name, "time-stepper", devices, horizon, "steps")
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
        "dt": numpy_timestepping.DT,
        "per_batch": per_batch, "machine": machine(),
    }
