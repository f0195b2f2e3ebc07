"""The problem the NumPy and scipy Q baselines learn, read from a jaxbasin ``Setup``.

Both ``jaxbasin.baselines.numpy_q.numpy_vectorized`` and
``jaxbasin.baselines.scipy_episodes.scipy_per_episode`` take a
``jaxbasin.problems.setup.Setup`` (``walker_setup`` or ``cubic_setup``) and read from it,
through ``problem_from_setup``, everything that defines the problem: the system's parameters
(slope, torque levels, decision interval, RK4 substeps, lift-off test), the grid edges, the
start distribution (``sample_starts``), the horizon and the learning constants (α, γ,
ε-greedy, reward, initial values, reward schemes). Only the *way of computing* differs.

Random numbers come from NumPy's generator, not from jaxbasin's per-episode keys, so the
baselines learn the same problem but not bit-identical tables.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

RUNNING, GOAL, FAIL = 0, 1, 2  # the status codes of jaxbasin.core.system

F32 = np.float32


@dataclass(frozen=True)
class Problem:
    """Everything a baseline needs, as plain NumPy/Python values."""

    system: str  # "compass-walker" or "cubic"
    params: dict  # system parameters (floats / tuples)
    actions: np.ndarray  # (A,) float32 control levels
    interval: float
    substeps: int
    horizon: int
    inner_edges: tuple  # per dimension, interior cell edges (float32)
    shape: tuple  # cells per dimension
    sampler_low: np.ndarray
    sampler_high: np.ndarray
    alpha: float
    gamma: float
    explore: float
    reward: float
    init_max: float
    reward_schemes: tuple

    @property
    def n_cells(self) -> int:
        return math.prod(self.shape)

    @property
    def n_actions(self) -> int:
        return int(self.actions.shape[0])


def problem_from_setup(setup) -> Problem:
    """Extract a ``Problem`` from a jaxbasin experiment ``Setup`` (walker or cubic)."""
    system = setup.task.system
    name = setup.name
    if name == "compass-walker":
        params = {"slope": float(system.slope), "lift_off": bool(system.lift_off)}
    elif name == "cubic":
        params = {"a": float(system.a), "goal_radius": float(system.goal_radius)}
    else:
        raise ValueError(f"no NumPy/scipy baseline for {name!r} (compass-walker, cubic)")
    cfg = setup.cfg
    grid = setup.task.grid
    return Problem(
        system=name,
        params=params,
        actions=np.asarray(system.actions, F32),
        interval=float(system.interval),
        substeps=int(system.substeps),
        horizon=int(cfg.horizon),
        inner_edges=tuple(np.asarray(e)[1:-1].astype(F32) for e in grid.edges),
        shape=grid.shape,
        sampler_low=np.asarray(setup.task.sampler.low, F32),
        sampler_high=np.asarray(setup.task.sampler.high, F32),
        alpha=float(cfg.alpha),
        gamma=float(cfg.gamma),
        explore=float(cfg.explore),
        reward=float(cfg.reward),
        init_max=float(cfg.init_max),
        reward_schemes=tuple(tuple(s) for s in cfg.reward_schemes),
    )


def sample_starts(problem: Problem, rng, n: int) -> np.ndarray:
    """Initial states (d, n) float32 from the setup's start distribution."""
    lo, hi = problem.sampler_low, problem.sampler_high
    z = lo[:, None] + rng.random((lo.shape[0], n), dtype=F32) * (hi - lo)[:, None]
    if problem.system == "compass-walker":  # double-stance slice (θ, θ') -> full state
        th, dth = z[0], z[1]
        return np.stack([th, F32(2.0) * th, dth, (F32(1.0) - np.cos(F32(2.0) * th)) * dth])
    return z
