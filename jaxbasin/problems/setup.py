"""Learning experiments as functions returning data: ``Setup``, ``run_experiment``.

A ``Setup`` fixes everything a run needs: the decision task (``jaxbasin.tasks``), the
learning configuration, the slice on which the basin is read and drawn, and the reference
basin on that slice, computed from the system alone. Each system's problem file (e.g.
``jaxbasin.systems.cubic.problem``) builds its setups; ``run_experiment`` learns and
compares; ``jaxbasin.plots`` draws the result; the CLI and the notebooks call the same
functions.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from jaxbasin.basins.basin import BasinComparison, basin_from_q, cells_at, compare_masks
from jaxbasin.basins.verified import verified_basin
from jaxbasin.core.grid import cell_centres
from jaxbasin.core.system import system_parameters
from jaxbasin.learn.config import QConfig
from jaxbasin.learn.qlearning import LearnResult, learn


@dataclass(frozen=True)
class Setup:
    """A learning experiment, fully specified (see module docstring)."""

    name: str
    task: Any
    cfg: QConfig
    axes: dict[str, np.ndarray]
    slice_states: np.ndarray
    reference: np.ndarray
    reference_name: str
    episodes: int
    extras: dict = field(default_factory=dict)
    #: decisions the verified read-out rolls out (None: the learning horizon)
    verify_horizon: int | None = None
    #: slice points never read (axes' shape; e.g. the gridworld's goal cell, whose table row
    #: is never updated): False in both read-outs, as in the reference
    excluded: np.ndarray | None = None
    #: axis labels of the slice axes for figures (default: the axis names)
    labels: dict = field(default_factory=dict)

    def settings(self) -> dict:
        """Everything that made the run, for ``summary.json``."""
        cfg = self.cfg
        return {
            "system": self.name,
            "parameters": system_parameters(self.task.system),
            "grid": self.task.grid.describe(),
            "learning": {
                "alpha": float(cfg.alpha), "gamma": float(cfg.gamma),
                "explore": float(cfg.explore), "reward": float(cfg.reward),
                "eps": float(cfg.eps), "init_max": float(cfg.init_max),
                "horizon": cfg.horizon, "batch": cfg.batch,
                "reward_schemes": [list(s) for s in cfg.reward_schemes],
            },
            "reference": self.reference_name,
            **self.extras,
        }


def raster(window, n):
    """Cell centres of an n × n raster of the window ((a0, a1), (b0, b1))."""
    (a0, a1), (b0, b1) = window
    return cell_centres(a0, a1, n), cell_centres(b0, b1, n)


@dataclass
class Experiment:
    """A finished run: the setup, the learning result, and the basin read on the slice two
    ways: ``mask`` (max_a Q > eps, the thesis's Conjecture 5.1) and ``verified`` (points
    from which some first action and then the greedy policy reach the goal in simulation,
    ``jaxbasin.basins.verified``), each with its comparison against the reference."""

    setup: Setup
    result: LearnResult
    mask: np.ndarray | None
    value: np.ndarray | None
    comparison: BasinComparison | None
    extras: dict[str, Any] = field(default_factory=dict)
    verified: np.ndarray | None = None
    verified_comparison: BasinComparison | None = None

    def summary(self) -> dict:
        r = self.result
        return {
            **self.setup.settings(),
            "episodes": r.episodes,
            "batch": self.setup.cfg.batch,
            "seconds": r.seconds,
            "compile_seconds": r.compile_seconds,
            "episodes_per_s": r.episodes_per_s,
            "basin_cells": int((np.asarray(r.q[0]).max(-1) > self.setup.cfg.eps).sum()),
            "slice_points_in_basin": int(self.mask.sum()),
            **{k: v for k, v in self.comparison.as_dict().items()},
            **({"verified": {"slice_points_in_basin": int(self.verified.sum()),
                             **self.verified_comparison.as_dict()}}
               if self.verified is not None else {}),
            "interrupted": r.interrupted,
        }


def read_slice(setup: Setup, q) -> tuple[np.ndarray, np.ndarray]:
    """Learned basin mask and max-Q values on the setup's slice points (axes' shape)."""
    shape = tuple(len(a) for a in setup.axes.values())
    cells = cells_at(setup.task, setup.slice_states)
    value = np.asarray(q[0]).max(-1)[cells].reshape(shape)
    mask = basin_from_q(q, setup.cfg.eps)[cells]
    return _slice_mask(setup, mask), value


def _slice_mask(setup: Setup, points) -> np.ndarray:
    """A basin read-out at the slice points (P,) in the axes' shape, False at the setup's
    excluded points."""
    mask = np.asarray(points, bool).reshape(tuple(len(a) for a in setup.axes.values()))
    if setup.excluded is not None:
        mask = mask & ~np.asarray(setup.excluded, bool)
    return mask


def read_verified(setup: Setup, q) -> np.ndarray:
    """The verified basin on the setup's slice points (axes' shape): some first action, then
    the greedy policy of table 0, reaches the goal within ``setup.verify_horizon`` decisions
    (default: the learning horizon) in simulation."""
    horizon = setup.verify_horizon or setup.cfg.horizon
    return _slice_mask(setup, verified_basin(setup.task, q, setup.slice_states, horizon))


def finish_experiment(setup: Setup, result: LearnResult, verify: bool = True) -> Experiment:
    """Read a finished run's basin on the slice (both read-outs unless ``verify`` is False)
    and compare each with the setup's reference."""
    mask, value = read_slice(setup, result.q)
    exp = Experiment(setup, result, mask, value, compare_masks(mask, setup.reference))
    if verify:
        exp.verified = read_verified(setup, result.q)
        exp.verified_comparison = compare_masks(exp.verified, setup.reference)
    return exp


def run_experiment(setup: Setup, episodes: int | None = None, seed: int = 0,
                   verify: bool = True, **learn_kwargs) -> Experiment:
    """Learn the setup's task, read the basin on its slice, compare with the reference
    (``finish_experiment``). ``learn_kwargs`` go to ``jaxbasin.learn.learn`` (state,
    on_chunk, devices, ...); an interrupted run returns its result only (no read-out)."""
    episodes = setup.episodes if episodes is None else episodes
    result = learn(setup.task, setup.cfg, episodes, seed=seed, **learn_kwargs)
    if result.interrupted:  # nothing to read out yet: the state resumes the run
        return Experiment(setup, result, None, None, None)
    return finish_experiment(setup, result, verify)


