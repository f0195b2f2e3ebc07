"""The per-episode scipy Q learner: what the thesis did (§5.2.1, Matlab ode45).

``scipy_per_episode`` learns the problem of a ``jaxbasin.problems.setup.Setup``
(``jaxbasin.baselines.problem``) one episode at a time, one ``scipy.integrate.solve_ivp``
call per decision interval with event detection, plain Python Q updates. The decision is
the system's (``ScipyTwin``, written in its package: ``jaxbasin/systems/<name>/scipy_twin.py``,
which its ``BenchPlan.scipy`` passes in); the loop is the same for every system.
Integrator: RK45 with rtol = 1e-6, atol = 1e-9 and max_step = 0.01 τ (``SCIPY_OPTIONS``;
docs/systems.md, "Compass walker": near the basin edge of a walker φ - 2θ dips below zero
for < 0.1 τ, and an uncapped adaptive step misses those heel strikes). ode45's own defaults
(rtol 1e-3) would be faster and less accurate.

scipy is an optional dependency of jaxbasin: this module does not import it (the twins
import it inside their decisions), so importing the module works without it
(``have_scipy`` says whether the baseline can run).
"""

from __future__ import annotations

import bisect
import importlib.util
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from jaxbasin.baselines.problem import F32, RUNNING, problem_from_setup, sample_starts


def have_scipy() -> bool:
    """Whether scipy (an optional dependency, needed by ``scipy_per_episode``) is installed."""
    return importlib.util.find_spec("scipy") is not None


#: The adaptive integrator's settings (module docstring).
SCIPY_OPTIONS = {"method": "RK45", "rtol": 1e-6, "atol": 1e-9, "max_step": 0.01}


@dataclass(frozen=True)
class ScipyTwin:
    """A system's decision by ``scipy.integrate.solve_ivp``, written in its package (e.g.
    ``jaxbasin.systems.cubic.scipy_twin``) for ``scipy_per_episode``.

    decide(x (d,) list of floats, u float, interval float, options dict) -> (x_after (d,)
      list, status): one decision of ``interval`` from x under control u, ``options`` the
      keyword arguments of ``solve_ivp`` (``SCIPY_OPTIONS``); status RUNNING, GOAL or FAIL;
    start(z (k, n)) -> x (d, n) float32: the start box's points as states (None: the same;
      the NumPy twin's map, so both baselines start alike).
    """

    decide: Callable
    start: Callable | None = None


def scipy_per_episode(setup, twin: ScipyTwin, episodes: int, seed: int = 0,
                      options: dict | None = None, q=None) -> dict:
    """Sequential Q-learning, one ``solve_ivp`` call per decision of the system's ``twin``
    (module docstring).

    Returns a dict like ``numpy_vectorized``'s (``batch`` = 1)."""
    prob = problem_from_setup(setup)
    options = {**SCIPY_OPTIONS, **(options or {})}
    rng = np.random.default_rng(seed)
    n_tables, n_actions = len(prob.reward_schemes), prob.n_actions
    if q is None:
        q = rng.random((n_tables, prob.n_cells, n_actions), dtype=F32) * F32(prob.init_max)
    q = np.asarray(q, np.float64)  # plain Python floats in the update
    inner = [e.tolist() for e in prob.inner_edges]
    shape = prob.shape
    actions = prob.actions.tolist()
    schemes = [set(s) for s in prob.reward_schemes]

    def cell(y):
        flat = 0
        for edges, n, v in zip(inner, shape, y, strict=True):
            flat = flat * n + bisect.bisect_right(edges, v)
        return flat

    decisions = 0
    t0 = time.perf_counter()
    for _ in range(episodes):
        x = sample_starts(prob, rng, 1, twin.start)[:, 0].astype(np.float64).tolist()
        for _t in range(prob.horizon):
            decisions += 1
            s = cell(x)
            if rng.random() < prob.explore:
                a = int(rng.integers(n_actions))
            else:
                a = int(np.argmax(q[0, s]))
            x, status = twin.decide(x, actions[a], prob.interval, options)
            s2 = cell(x)
            for k, scheme in enumerate(schemes):
                r = prob.reward if status in scheme else 0.0
                future = 0.0 if status != RUNNING else max(q[k, s2])
                q[k, s, a] += prob.alpha * (r + prob.gamma * future - q[k, s, a])
            if status != RUNNING:
                break
    seconds = time.perf_counter() - t0
    return {"q": q.astype(F32), "episodes": episodes, "seconds": seconds,
            "episodes_per_s": episodes / seconds, "decisions": decisions, "batch": 1,
            "options": options}
