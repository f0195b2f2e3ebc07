"""The per-episode scipy Q learner: what the thesis did (§5.2.1, Matlab ode45).

``scipy_per_episode`` learns the problem of a ``jaxbasin.problems.setup.Setup``
(``jaxbasin.baselines.problem``) one episode at a time, one ``scipy.integrate.solve_ivp``
call per decision interval with event detection (heel strike; falls, over-reach and
lift-off as terminal events), plain Python Q updates. Integrator: RK45 with rtol = 1e-6,
atol = 1e-9 and max_step = 0.01 τ (docs/systems.md, "Compass walker": near the basin
edge φ - 2θ dips below zero for < 0.1 τ; an uncapped adaptive step misses those heel
strikes). ode45's own defaults (rtol 1e-3) would be faster and less accurate.

scipy is an optional dependency of jaxbasin: this module imports it only inside the decision
functions, so importing the module works without it (``have_scipy`` says whether the
baseline can run).
"""

from __future__ import annotations

import bisect
import importlib.util
import math
import time

import numpy as np

from jaxbasin.baselines.problem import (
    F32,
    FAIL,
    GOAL,
    RUNNING,
    Problem,
    problem_from_setup,
    sample_starts,
)


def have_scipy() -> bool:
    """Whether scipy (an optional dependency, needed by ``scipy_per_episode``) is installed."""
    return importlib.util.find_spec("scipy") is not None


#: The adaptive integrator's settings (module docstring).
SCIPY_OPTIONS = {"method": "RK45", "rtol": 1e-6, "atol": 1e-9, "max_step": 0.01}


def _walker_scipy_decision(prob: Problem, x, u, options):
    from scipy.integrate import solve_ivp

    slope, lift_off = prob.params["slope"], prob.params["lift_off"]
    sin, cos = math.sin, math.cos

    def rhs(t, y):
        th, ph, dth, dph = y
        s = sin(th - slope)
        return [dth, dph, s, s + sin(ph) * (dth * dth - cos(th - slope)) + u]

    def heel(t, y):  # φ - 2θ crossing upward; a heel strike only where θ < 0 and φ < 0
        return y[1] - 2.0 * y[0]

    heel.direction = 1

    def fall(t, y):
        return abs(y[0]) - 0.5 * math.pi

    def over(t, y):
        return abs(y[1]) - math.pi

    def lift(t, y):
        return y[2] * y[2] - cos(y[0] - slope)

    for ev in (fall, over, lift):
        ev.terminal, ev.direction = True, 1
    events = [heel, fall, over] + ([lift] if lift_off else [])
    if _walker_failed(x, slope, lift_off):  # starting inside a terminal set
        return list(x), FAIL
    sol = solve_ivp(rhs, (0.0, prob.interval), x, events=events, **options)
    t_end = sol.t[-1]
    for te, ye in zip(sol.t_events[0], sol.y_events[0], strict=True):
        if ye[0] < 0 and ye[1] < 0 and te <= t_end:  # the first real heel strike wins
            th, dth = ye[0], ye[2]
            c2 = cos(2.0 * th)
            return [-th, -2.0 * th, c2 * dth, c2 * (1.0 - c2) * dth], GOAL
    y = sol.y[:, -1].tolist()
    if sol.status == 1:
        return y, FAIL
    return y, FAIL if _walker_failed(y, slope, lift_off) else RUNNING


def _walker_failed(y, slope, lift_off) -> bool:
    return abs(y[0]) > 0.5 * math.pi or abs(y[1]) > math.pi or (
        lift_off and math.cos(y[0] - slope) - y[2] * y[2] < 0)


def _cubic_scipy_decision(prob: Problem, x, u, options):
    from scipy.integrate import solve_ivp

    a, r = prob.params["a"], prob.params["goal_radius"]

    def rhs(t, y):
        return [-y[0] * (y[0] + a) * (y[0] - a) + u, -y[1]]

    def goal(t, y):
        return max(abs(y[0] - a), abs(y[1])) - r

    def sink(t, y):
        return max(abs(y[0] + a), abs(y[1])) - r

    for ev in (goal, sink):
        ev.terminal, ev.direction = True, -1
    if goal(0, x) < 0:  # starting inside a terminal set
        return list(x), GOAL
    if sink(0, x) < 0:
        return list(x), FAIL
    sol = solve_ivp(rhs, (0.0, prob.interval), x, events=[goal, sink], **options)
    y = sol.y[:, -1].tolist()
    if sol.status == 1:
        return y, GOAL if len(sol.t_events[0]) else FAIL
    if goal(0, y) < 0:
        return y, GOAL
    if sink(0, y) < 0:
        return y, FAIL
    return y, RUNNING


def scipy_per_episode(setup, episodes: int, seed: int = 0, options: dict | None = None,
                      q=None) -> dict:
    """Sequential Q-learning, one ``solve_ivp`` call per decision (module docstring).

    Returns a dict like ``numpy_vectorized``'s (``batch`` = 1)."""
    prob = problem_from_setup(setup)
    options = {**SCIPY_OPTIONS, **(options or {})}
    decide = _walker_scipy_decision if prob.system == "compass-walker" else _cubic_scipy_decision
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
        x = sample_starts(prob, rng, 1)[:, 0].astype(np.float64).tolist()
        for _t in range(prob.horizon):
            decisions += 1
            s = cell(x)
            if rng.random() < prob.explore:
                a = int(rng.integers(n_actions))
            else:
                a = int(np.argmax(q[0, s]))
            x, status = decide(prob, x, actions[a], options)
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
