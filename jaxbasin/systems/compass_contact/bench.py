"""The three-contact compass walker's benchmark (its ``BenchPlan.runner``): decisions per
second of the vmapped learning-task decision (31 Moreau steps of 1e-2 τ with 20 sweeps,
``contact_walker_setup``) against its hand-vectorized NumPy twin (``numpy_twin``), paired
runs in the same process."""

from __future__ import annotations

from jaxbasin.problems.bench import check_one_device_no_horizon, decision_record

from . import numpy_twin


def bench_contact_walker(batches, devices: int = 1, repeats: int = 3, *, episodes: int,
                         baselines: bool = True, horizon: int | None = None, seed: int = 0,
                         name: str = "compass-contact") -> dict:
    """Per batch, ``episodes`` decisions per timed run of the JAX task and of the twin
    (``numpy_twin.measure``: paired runs, median ratio); the record is
    ``jaxbasin.problems.bench.decision_record``'s."""
    check_one_device_no_horizon(name, "walker", devices, horizon, "decisions")
    if not baselines:
        raise ValueError(f"{name}: the walker benchmark always runs its NumPy twin")
    per_batch = [numpy_twin.measure(b, episodes, repeats, seed) for b in batches]
    return decision_record(name, per_batch, episodes)
