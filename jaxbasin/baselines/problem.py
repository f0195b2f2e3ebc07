"""The problem the NumPy and scipy Q baselines learn, read from a jaxbasin ``Setup``.

Both ``jaxbasin.baselines.numpy_q.numpy_vectorized`` and
``jaxbasin.baselines.scipy_episodes.scipy_per_episode`` take a
``jaxbasin.problems.setup.Setup`` and read from it, through ``problem_from_setup``,
everything that defines the learning problem apart from the dynamics: the controls, the
decision interval and its RK4 substeps, the grid edges, the start box (``sample_starts``),
the horizon and the learning constants (α, γ, ε-greedy, reward, initial values, reward
schemes). The dynamics come from the system's twin (``numpy_q.NumpyTwin``,
``scipy_episodes.ScipyTwin``, written in the system's package, e.g.
``jaxbasin.systems.cubic.numpy_twin``). Only the *way of computing* differs from the engine.

Random numbers come from NumPy's generator, not from jaxbasin's per-episode keys, so the
baselines learn the same problem but not bit-identical tables.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from jaxbasin.core.system import FAIL, GOAL, RUNNING

F32 = np.float32

__all__ = ["F32", "FAIL", "GOAL", "RUNNING", "TwinProblem", "problem_from_setup", "sample_starts"]


@dataclass(frozen=True)
class TwinProblem:
    """Everything a baseline needs apart from the dynamics, as plain NumPy/Python values."""

    actions: np.ndarray  # (A,) float32 control levels
    interval: float  # decision interval (the system's time unit)
    substeps: int  # fixed RK4 substeps per decision
    horizon: int  # decisions per episode
    inner_edges: tuple  # per dimension, interior cell edges (float32)
    shape: tuple  # cells per dimension
    sampler_low: np.ndarray  # (k,) float32 corner of the start box
    sampler_high: np.ndarray  # (k,) float32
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


def problem_from_setup(setup) -> TwinProblem:
    """A ``TwinProblem`` from a jaxbasin experiment ``Setup`` whose task is a ``HybridTask``
    (system with ``actions``, ``interval``, ``substeps``; a box sampler with ``low``,
    ``high``)."""
    system = setup.task.system
    cfg = setup.cfg
    grid = setup.task.grid
    return TwinProblem(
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


def sample_starts(problem: TwinProblem, rng, n: int,
                  to_state: Callable | None = None) -> np.ndarray:
    """Initial states (d, n) float32: points uniform in the start box (k, n), mapped by
    ``to_state`` (k, n) -> (d, n) (the twin's ``start``, e.g. a slice of the state space to
    full states; None: the box is the state space)."""
    lo, hi = problem.sampler_low, problem.sampler_high
    z = lo[:, None] + rng.random((lo.shape[0], n), dtype=F32) * (hi - lo)[:, None]
    return z if to_state is None else to_state(z)
