"""Baselines for the batched JAX learner: the same problem, solved the ways one would without it.

Both baselines take a ``jaxbasin.experiments.basins.Setup`` (``walker_setup`` or
``cubic_setup``) and read from it everything that defines the problem: the system's
parameters (slope, torque levels, decision interval, RK4 substeps, lift-off test), the grid
edges, the start distribution, the horizon and the learning constants (α, γ, ε-greedy,
reward, initial values, reward schemes). Only the *way of computing* differs:

- ``scipy_per_episode``: what the thesis did (§5.2.1, Matlab ode45): one episode at a time,
  one ``scipy.integrate.solve_ivp`` call per decision interval with event detection (heel
  strike; falls, over-reach and lift-off as terminal events), plain Python Q updates.
  Integrator: RK45 with rtol = 1e-6, atol = 1e-9 and max_step = 0.01 τ (SPEC §2.3: near the
  basin edge φ - 2θ dips below zero for < 0.1 τ; an uncapped adaptive step misses those
  heel strikes). ode45's own defaults (rtol 1e-3) would be faster and less accurate.
- ``numpy_vectorized``: a hand-vectorized NumPy learner over the whole batch, the
  strongest "no JAX" baseline we could write quickly: the same fixed-step float32 RK4 (with
  k1 carried over, 4 vector-field evaluations per substep), arrays of shape (B,) per state
  component, episodes that have ended are *dropped* from the arrays (compaction, something a
  vmapped JAX program cannot do), epsilon-greedy on the whole batch and the mean-of-TD-errors
  duplicate rule of ``jaxbasin.learn.qlearning.apply_updates`` with ``np.add.at``.
  Heel strike: a sign change of g = 2θ - φ over a substep (g0 > 0 >= g1) with θ < 0, φ < 0 at
  both ends, located by linear interpolation of g, then (like jaxbasin) the partial step is
  re-integrated with one RK4 step and one Newton correction on g. Unlike jaxbasin's Hermite
  cubic test this misses heel strikes whose dip lies wholly inside one substep (rare, at the
  basin edge; acceptable for a throughput baseline).

Random numbers come from NumPy's generator, not from jaxbasin's per-episode keys, so the
baselines learn the same problem but not bit-identical tables.

For the M-tables (``jaxbasin.learn.mtable``), ``numpy_mtable`` takes a
``jaxbasin.experiments.multi_surface.MultiSurfaceSetup`` and a subtask (start, target) and
learns the table of ``learn_subtask`` by hand-vectorized NumPy over the batch: the same
start sampler, apex-to-apex flight (``numpy_flight``: jaxbasin's fixed-step RK4 and event
location specialised to one ballistic arc, or the closed form), L1/L2 rule, uniform choice
among allowed shifts, cells and goal cells, and the same packed uint32 bitsets and lockstep
rule (read M at the start of the decision, then OR every row in with ``np.bitwise_or.at``).
Given jaxbasin's per-episode uniforms (``draws=``) it learns the JAX table bit for bit
(``tests/test_baselines.py``); by default it draws its own.

Run ``python benchmarks/baselines.py`` for a quick measurement of both on the compass walker.
"""

from __future__ import annotations

import bisect
import math
import time
from dataclasses import dataclass

import numpy as np

RUNNING, GOAL, FAIL = 0, 1, 2  # the status codes of jaxbasin.systems.base

F32 = np.float32


# ---------------------------------------------------------------------------------------
# Problem description, read from a jaxbasin Setup
# ---------------------------------------------------------------------------------------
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


def cell_index(problem: Problem, x) -> np.ndarray:
    """Flat C-order cell index of states x (d, n), the clip rule of jaxbasin.learn.grid."""
    flat = np.zeros(x.shape[1], np.int64)
    for i, (inner, n) in enumerate(zip(problem.inner_edges, problem.shape, strict=True)):
        flat = flat * n + np.searchsorted(inner, x[i], side="right")
    return flat


# ---------------------------------------------------------------------------------------
# NumPy dynamics: fixed-step float32 RK4 on component arrays
# ---------------------------------------------------------------------------------------
def walker_field(x, u, slope):
    """Compass-walker vector field on x (4, n), torques u (n,)."""
    th, ph, dth, dph = x
    s = np.sin(th - slope)
    c = np.cos(th - slope)
    return np.stack([dth, dph, s, s + np.sin(ph) * (dth * dth - c) + u])


def cubic_field(x, u, a):
    x1, x2 = x
    return np.stack([-x1 * (x1 + a) * (x1 - a) + u, -x2])


def rk4(f, x, h, k1):
    """One classical RK4 step, in the operation order of jaxbasin.simulate.hybrid.rk4_step;
    ``h`` is a float32 scalar or an (n,) array."""
    k2 = f(x + (F32(0.5) * h) * k1)
    k3 = f(x + (F32(0.5) * h) * k2)
    k4 = f(x + h * k3)
    return x + (h / F32(6.0)) * (k1 + F32(2.0) * (k2 + k3) + k4)


def walker_terminal(x, slope, lift_off):
    th, ph, dth = x[0], x[1], x[2]
    fail = (np.abs(th) > F32(0.5 * np.pi)) | (np.abs(ph) > F32(np.pi))
    if lift_off:
        fail |= np.cos(th - slope) - dth * dth < 0
    return fail


def walker_heel_strike_reset(x):
    th, dth = x[0], x[2]
    c2 = np.cos(F32(2.0) * th)
    return np.stack([-th, F32(-2.0) * th, c2 * dth, c2 * (F32(1.0) - c2) * dth])


def terminal_status(problem: Problem, x):
    """Status (n,) int32 of states x (d, n) from the terminal sets alone (no events)."""
    p = problem.params
    if problem.system == "compass-walker":
        fail = walker_terminal(x, F32(p["slope"]), p["lift_off"])
        return np.where(fail, FAIL, RUNNING).astype(np.int32)
    a, r = F32(p["a"]), F32(p["goal_radius"])
    near = lambda c: (np.abs(x[0] - c) < r) & (np.abs(x[1]) < r)  # noqa: E731
    return np.where(near(a), GOAL, np.where(near(-a), FAIL, RUNNING)).astype(np.int32)


def numpy_decision(problem: Problem, x, u):
    """One decision for states x (d, n) float32 under controls u (n,) float32.

    Returns (x_after (d, n), status (n,) int32). Every episode given is taken as running.
    Episodes that stop inside the decision are dropped from the working arrays."""
    p = problem.params
    n = x.shape[1]
    h = F32(problem.interval) / F32(problem.substeps)
    out_x = x.copy()
    status = np.zeros(n, np.int32)
    live = np.arange(n)
    if problem.system == "compass-walker":
        slope = F32(p["slope"])

        def field(xx, uu):
            return walker_field(xx, uu, slope)
    else:
        a = F32(p["a"])

        def field(xx, uu):
            return cubic_field(xx, uu, a)

    # Terminal sets are tested on the starting state too (as jaxbasin.simulate.integrate does).
    start = terminal_status(problem, x)
    xl, ul = x, u
    if start.any():
        status[:] = start
        keep = start == RUNNING
        live, xl, ul = live[keep], x[:, keep], u[keep]
    fl = field(xl, ul)
    for _ in range(problem.substeps):
        if live.size == 0:
            break
        f = lambda xx, uu=ul: field(xx, uu)  # noqa: E731
        x1 = rk4(f, xl, h, fl)
        if problem.system == "compass-walker":
            g0 = F32(2.0) * xl[0] - xl[1]
            g1 = F32(2.0) * x1[0] - x1[1]
            ev = ((xl[0] < 0) & (xl[1] < 0) & (x1[0] < 0) & (x1[1] < 0)
                  & (g0 > 0) & (g1 <= 0))
            if ev.any():  # locate: linear interpolation, RK4 partial step, Newton on g
                e = np.nonzero(ev)[0]
                tau = h * (g0[e] / (g0[e] - g1[e]))
                ue = ul[e]
                fe0 = fl[:, e]
                xe = rk4(lambda xx, uu=ue: field(xx, uu), xl[:, e], tau, fe0)
                fe = field(xe, ue)
                ge = F32(2.0) * xe[0] - xe[1]
                de = F32(2.0) * fe[0] - fe[1]
                dt = -ge / np.where(de == 0, F32(1.0), de)
                dt = np.where(np.isfinite(dt), dt, F32(0.0))
                xe = xe + dt * fe
                out_x[:, live[e]] = walker_heel_strike_reset(xe)
                status[live[e]] = GOAL
            fail = walker_terminal(x1, slope, p["lift_off"]) & ~ev
            stop_status = np.where(fail, FAIL, RUNNING)
            stop = fail | ev
        else:
            stop_status = terminal_status(problem, x1)
            stop = stop_status != RUNNING
            ev = np.zeros_like(stop)
        if stop.any():
            done = stop & ~ev
            out_x[:, live[done]] = x1[:, done]
            status[live[done]] = stop_status[done]
            keep = ~stop
            live, xl, ul = live[keep], x1[:, keep], ul[keep]
        else:
            xl = x1
        fl = field(xl, ul)
    out_x[:, live] = xl
    return out_x, status


def numpy_apply_updates(q, flat, delta, active, alpha, counts=None):
    """NumPy twin of ``jaxbasin.learn.qlearning.apply_updates``: q (T, S, A) float32 moves at
    flat indices s*A + a (n,) by α × the mean TD error (T, n) of the active episodes writing
    each entry. ``counts`` (S*A,) float32 zeros may be given as scratch (returned zeroed)."""
    n_tables = q.shape[0]
    qf = q.reshape(n_tables, -1)
    if counts is None:
        counts = np.zeros(qf.shape[1], q.dtype)
    w = active.astype(q.dtype)
    np.add.at(counts, flat, w)
    c = counts[flat]
    counts[flat] = 0  # leave the scratch zeroed without touching the other 3e6 entries
    upd = F32(alpha) * delta * w / np.where(c > 0, c, F32(1.0))
    for k in range(n_tables):
        np.add.at(qf[k], flat, upd[k])
    return q


def numpy_vectorized(setup, episodes: int, batch: int | None = None, seed: int = 0,
                     q=None, compact: bool = True) -> dict:
    """Batched Q-learning in NumPy on the setup's problem (module docstring).

    ``compact=False`` keeps finished episodes in the arrays and simulates every episode for
    the whole horizon (masked, as the vmapped JAX engine does): the same work as jaxbasin.

    Returns a dict with ``q`` (T, S, A), ``episodes``, ``seconds`` (the learning loop only),
    ``episodes_per_s``, ``decisions`` (simulated episode-decisions; the JAX engine simulates
    batch × horizon of them, finished or not) and ``batch``."""
    prob = problem_from_setup(setup)
    batch = batch or int(setup.cfg.batch)
    rng = np.random.default_rng(seed)
    n_tables, n_actions = len(prob.reward_schemes), prob.n_actions
    if q is None:
        q = rng.random((n_tables, prob.n_cells, n_actions), dtype=F32) * F32(prob.init_max)
    q = np.asarray(q, F32)
    counts = np.zeros(prob.n_cells * n_actions, F32)
    schemes = [np.asarray(s) for s in prob.reward_schemes]
    gamma, explore, reward = F32(prob.gamma), F32(prob.explore), F32(prob.reward)
    done, decisions = 0, 0
    t0 = time.perf_counter()
    while done < episodes:
        b = min(batch, episodes - done)
        x = sample_starts(prob, rng, b)
        alive = np.ones(b, bool)
        for _ in range(prob.horizon):
            if x.shape[1] == 0:
                break
            n = x.shape[1]
            decisions += n
            s = cell_index(prob, x)
            greedy = np.argmax(q[0, s], axis=-1)
            explore_mask = rng.random(n, dtype=F32) < explore
            a = np.where(explore_mask, rng.integers(0, n_actions, n), greedy)
            x2, status = numpy_decision(prob, x, prob.actions[a])
            if not compact:  # finished episodes stay frozen and inactive, as in jaxbasin
                x2 = np.where(alive, x2, x)
                status = np.where(alive, status, FAIL)
            s2 = cell_index(prob, x2)
            ended = status != RUNNING
            r = np.stack([np.where(np.isin(status, sch), reward, F32(0.0)) for sch in schemes])
            q_next = q[:, s2].max(axis=-1)
            target = r + gamma * np.where(ended, F32(0.0), q_next)
            flat = s * n_actions + a
            delta = target - q.reshape(n_tables, -1)[:, flat]
            numpy_apply_updates(q, flat, delta.astype(F32), alive if not compact
                                else np.ones(n, bool), prob.alpha, counts)
            if compact:
                x = x2[:, ~ended]
            else:
                x, alive = x2, alive & ~ended
        done += b
    seconds = time.perf_counter() - t0
    return {"q": q, "episodes": done, "seconds": seconds, "episodes_per_s": done / seconds,
            "decisions": decisions, "batch": batch, "compact": compact}


# ---------------------------------------------------------------------------------------
# scipy: one episode at a time, solve_ivp per decision (the thesis's way)
# ---------------------------------------------------------------------------------------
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


# ---------------------------------------------------------------------------------------
# NumPy M-table learner (multi-surface ball subtask), packed uint32 bitsets
# ---------------------------------------------------------------------------------------
WORD_BITS = 32


@dataclass(frozen=True)
class SwitchProblem:
    """A multi-surface-ball subtask (``jaxbasin.experiments.multi_surface.SwitchTask``) as
    plain NumPy/Python values."""

    restitutions: np.ndarray  # (n_surfaces,) float32, the integrator's ε (law applied)
    levels: tuple  # (L1, L2) float32
    max_shift: int
    gravity: float
    dt: float
    max_steps: int
    h_max: float
    inner_edges: np.ndarray  # (n_heights - 1,) float32, interior height-cell edges
    horizon: int
    start: int
    target: int
    transition: str  # "integrator" or "closed_form"

    @property
    def n_heights(self) -> int:
        return int(self.inner_edges.shape[0]) + 1

    @property
    def n_surfaces(self) -> int:
        return int(self.restitutions.shape[0])

    @property
    def n_cells(self) -> int:
        return self.horizon * self.n_surfaces * self.n_heights

    @property
    def n_actions(self) -> int:
        return 2 * self.max_shift + 1

    @property
    def n_words(self) -> int:
        return max(1, -(-self.n_heights // WORD_BITS))


def switch_problem_from_setup(setup, start: int, target: int) -> SwitchProblem:
    """Extract subtask ``start -> target`` (0-based surfaces) of a ``MultiSurfaceSetup``,
    reading the values off the very ``SwitchTask`` the JAX learner runs."""
    task = setup.task(start, target)
    ball = task.ball
    return SwitchProblem(
        restitutions=np.asarray(ball.restitutions, F32),
        levels=tuple(F32(v) for v in ball.levels),
        max_shift=int(ball.max_shift),
        gravity=float(ball.gravity),
        dt=float(task.dt),
        max_steps=int(task.max_steps),
        h_max=float(task.h_max),
        inner_edges=np.asarray(task.edges, F32)[1:-1],
        horizon=int(task.horizon),
        start=int(task.start),
        target=int(task.target),
        transition=str(task.transition),
    )


def _ballistic_rk4(x, v, h, g):
    """One RK4 step of x'' = -g for (x, v) arrays, in the operation order of
    ``jaxbasin.simulate.hybrid.rk4_step`` with k1 = (v, -g) (``h`` scalar or (n,))."""
    half = F32(0.5) * h
    v2 = v + half * -g
    v3 = v + half * -g
    v4 = v + h * -g
    x1 = x + (h / F32(6.0)) * (v + F32(2.0) * (v2 + v3) + v4)
    v1 = v + (h / F32(6.0)) * (-g + F32(2.0) * (-g + -g) + -g)
    return x1, v1


def _locate(x, v, tau, guard_is_x: bool, g):
    """``hybrid.locate_event`` for the ball: RK4 partial step to ``tau``, then one Newton
    correction of the guard (x for an impact, x' for an apex) along the flow.
    Returns (x_e, v_e, tau_e)."""
    xe, ve = _ballistic_rk4(x, v, tau, g)
    ge, de = (xe, ve) if guard_is_x else (ve, np.full_like(ve, -g))
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = -ge / np.where(de == 0, F32(1.0), de)
    dt = np.where(np.isfinite(dt), dt, F32(0.0)).astype(F32)
    return xe + dt * ve, ve + dt * -g, tau + dt


def numpy_flight(prob: SwitchProblem, h, surface) -> np.ndarray:
    """Next apex heights (n,) float32 of balls at rest at heights ``h`` (n,) over surfaces
    ``surface`` (n,): ``multi_surface.flight`` (or the closed form ε_S² h where
    ``prob.transition`` says so) in NumPy; +inf where no apex came within ``max_steps``.

    The integrator is jaxbasin's, specialised to one ballistic arc: fixed steps of ``dt``
    with RK4 as in ``hybrid.rk4_step``; the impact (guard x) and the apex (guard x') are
    found by a sign change of the guard over a step. That is exactly the crossing the
    Hermite cubic finds here: before the apex x falls monotonically, and x' is linear in t.
    The root in the step is the exact one of the step's quadratic (x) or line (x'), which is
    what the cubic reproduces for them; then, as in jaxbasin, the partial step is
    re-integrated with one RK4 step and one Newton correction on the guard, the bounce
    x'+ = -ε x'- is applied and the rest of the step integrated (an apex in it counts).
    Balls that have reached their apex are dropped from the working arrays."""
    h = np.asarray(h, F32)
    surface = np.asarray(surface, np.int64)
    eps = prob.restitutions[surface]
    if prob.transition == "closed_form":
        return eps * eps * h
    g, dt = F32(prob.gravity), F32(prob.dt)
    out = np.full(h.shape, np.inf, F32)
    live = np.arange(h.shape[0])
    x, v = h.copy(), np.zeros_like(h)
    for _ in range(prob.max_steps):
        if live.size == 0:
            break
        x1, v1 = _ballistic_rk4(x, v, dt, g)
        apex = (v > 0) & (v1 <= 0)  # the earlier event wins: an apex precedes a new impact
        impact = (x > 0) & (x1 <= 0) & ~apex
        stop = apex
        if apex.any():
            tau = dt * (v[apex] / (v[apex] - v1[apex]))
            out[live[apex]] = _locate(x[apex], v[apex], tau, False, g)[0]
        if impact.any():
            e = np.flatnonzero(impact)
            x0, v0 = x[e], v[e]
            # Root of x0 + v0 t - g t²/2 (v0 <= 0) in the cancellation-free form.
            tau = F32(2.0) * x0 / (np.sqrt(v0 * v0 + F32(2.0) * g * x0) - v0)
            _, ve, tau_e = _locate(x0, v0, tau, True, g)
            vp = -eps[e] * ve
            stuck = vp <= 0  # FAIL: no apex, the height stays +inf
            rest = np.maximum(dt - tau_e, F32(0.0))
            xr, vr = _ballistic_rk4(np.zeros_like(vp), vp, rest, g)
            apex2 = (vp > 0) & (vr <= 0)  # a small bounce: its apex within the same step
            if apex2.any():
                tau2 = rest[apex2] * (vp[apex2] / (vp[apex2] - vr[apex2]))
                out[live[e[apex2]]] = _locate(np.zeros_like(tau2), vp[apex2], tau2, False,
                                              g)[0]
            x1[e], v1[e] = xr, vr
            stop[e] |= stuck | apex2
        keep = ~stop
        live, x, v, eps = live[keep], x1[keep], v1[keep], eps[keep]
    return out


def switch_allowed(prob: SwitchProblem, h_next, surface) -> np.ndarray:
    """``SwitchTask.allowed``: (n, n_actions) bool, the shifts u = -max_shift..max_shift the
    L1/L2 rule permits at apex height ``h_next`` over ``surface``, none outside the window."""
    u = np.arange(-prob.max_shift, prob.max_shift + 1)
    l1, l2 = prob.levels
    reach = np.where(h_next >= l2, 2, np.where(h_next >= l1, 1, 0))
    to = surface[:, None] + u
    inside = np.isfinite(h_next) & (h_next < F32(prob.h_max))
    return ((np.abs(u) <= reach[:, None]) & (to >= 0) & (to < prob.n_surfaces)
            & inside[:, None])


def numpy_pick_allowed(mask, u) -> np.ndarray:
    """``mtable.pick_allowed`` over a batch: the floor(u · n)-th allowed action of each row
    of ``mask`` (n, A) (n = the row's allowed count, u (n,) float32 in [0, 1)); -1 if none."""
    count = mask.sum(axis=1)
    k = np.minimum((u * count.astype(F32)).astype(np.int64), np.maximum(count - 1, 0))
    rank = np.cumsum(mask, axis=1) - 1
    hit = mask & (rank == k[:, None])
    return np.where(count > 0, np.argmax(hit, axis=1), -1)


def numpy_mtable(setup, start: int, target: int, episodes: int, batch: int | None = None,
                 seed: int = 0, draws=None, m=None) -> dict:
    """Batched M-table learning in NumPy for subtask ``start -> target`` (0-based surfaces)
    of a ``MultiSurfaceSetup``: the problem of ``multi_surface.learn_subtask``.

    Same task as the JAX ``SwitchTask`` (start sampler, apex-to-apex flight, L1/L2 rule,
    cells, goal cells; ``numpy_flight``), same table ``(n_cells, n_actions, n_words)``
    uint32 (bit g of a set is bit g % 32 of word g // 32) and the same rule as
    ``jaxbasin.learn.mtable``: ``batch`` episodes in lockstep; at each decision every
    episode picks uniformly among its allowed actions (``numpy_pick_allowed``) and reads M
    as it was at the start of the decision; then all rows are OR-ed in at once with
    ``np.bitwise_or.at``, exact under colliding (s, a) (OR is idempotent and commutative).
    A goal writes the singleton {goal cell}, one word per episode; a wait (``horizon > 1``)
    writes ∪_a' M(s', a'). Episodes that ended are dropped from the arrays (as in
    ``numpy_vectorized``), and the next flight is only simulated for waiting episodes.

    Args:
      setup: a ``jaxbasin.experiments.multi_surface.MultiSurfaceSetup``.
      episodes: episodes to learn from; ``batch``: per lockstep batch (default the setup's
        ``mconfig().batch``).
      seed: NumPy generator seed (the default source of the uniforms).
      draws: optional per-episode uniforms ``(start (episodes, 1), action (episodes,
        horizon))`` float32 in [0, 1), e.g. jaxbasin's ``mtable.episode_randomness``, to
        learn from exactly the episodes the JAX learner draws (tests).
      m: table to continue (default empty).

    Returns a dict with ``m`` (the table), ``episodes``, ``goal_hits``, ``seconds`` (the
    learning loop, random draws included), ``episodes_per_s`` and ``batch``."""
    prob = switch_problem_from_setup(setup, start, target)
    batch = int(batch or setup.mconfig().batch)
    n_h, n_s, n_a, n_w = prob.n_heights, prob.n_surfaces, prob.n_actions, prob.n_words
    shape = (prob.n_cells, n_a, n_w)
    m = np.zeros(shape, np.uint32) if m is None else np.array(m, np.uint32)
    if m.shape != shape:
        raise ValueError(f"M-table has shape {m.shape}, the task needs {shape}")
    flat = m.reshape(-1, n_w)  # a view: rows s * n_actions + a
    words = m.reshape(-1)  # a view: words (s * n_actions + a) * n_words + w
    rng = np.random.default_rng(seed)
    h_max, floor = F32(prob.h_max), F32(1e-6) * F32(prob.h_max)
    inner = prob.inner_edges
    hits = 0
    t0 = time.perf_counter()
    for first in range(0, episodes, batch):
        b = min(batch, episodes - first)
        if draws is None:
            u0 = rng.random(b, dtype=F32)
            u_act = rng.random((b, prob.horizon), dtype=F32)
        else:
            u0 = np.asarray(draws[0][first:first + b, 0], F32)
            u_act = np.asarray(draws[1][first:first + b], F32)
        h = np.maximum(u0 * h_max, floor)
        surf = np.full(b, prob.start, np.int64)
        h_next = numpy_flight(prob, h, surf)
        live = np.arange(b)
        for t in range(prob.horizon):  # k = t for every live episode
            if live.size == 0:
                break
            s = (t * n_s + surf) * n_h + np.searchsorted(inner, h, side="right")
            a = numpy_pick_allowed(switch_allowed(prob, h_next, surf), u_act[live, t])
            ok = a >= 0  # no allowed action: the episode ends without an update
            s, a, surf, h_next, live = s[ok], a[ok], surf[ok], h_next[ok], live[ok]
            s2 = surf + a - prob.max_shift
            goal = s2 == prob.target
            wait = ~goal & (t + 1 < prob.horizon)
            g = np.searchsorted(inner, h_next[goal], side="right")
            row = s * n_a + a
            onward = None
            if wait.any():  # read M before this decision writes anything (lockstep rule)
                nxt = ((t + 1) * n_s + s2[wait]) * n_h + np.searchsorted(
                    inner, h_next[wait], side="right")
                onward = np.bitwise_or.reduce(m[nxt], axis=1)  # (n_wait, W)
            np.bitwise_or.at(words, row[goal] * n_w + g // WORD_BITS,
                             np.left_shift(np.uint32(1), (g % WORD_BITS).astype(np.uint32)))
            if onward is not None:
                np.bitwise_or.at(flat, row[wait], onward)
                surf, h = s2[wait], h_next[wait]
                h_next = numpy_flight(prob, h, surf)
                live = live[wait]
            else:
                live = live[:0]
            hits += int(goal.sum())
    seconds = time.perf_counter() - t0
    return {"m": m, "episodes": episodes, "goal_hits": hits, "seconds": seconds,
            "episodes_per_s": episodes / seconds, "batch": batch,
            "transition": prob.transition}


if __name__ == "__main__":
    import argparse

    from jaxbasin.experiments.basins import cubic_setup, walker_setup

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("system", nargs="?", default="compass-walker")
    ap.add_argument("--batch", type=int, default=65536)
    ap.add_argument("--numpy-episodes", type=int, default=131072)
    ap.add_argument("--scipy-episodes", type=int, default=200)
    args = ap.parse_args()
    make = walker_setup if args.system == "compass-walker" else cubic_setup
    setup = make(batch=args.batch)
    res = numpy_vectorized(setup, args.numpy_episodes, batch=args.batch)
    print(f"numpy_vectorized  batch {args.batch}: {res['episodes_per_s']:,.0f} episodes/s "
          f"({res['episodes']} episodes, {res['seconds']:.1f} s, "
          f"{res['decisions'] / res['episodes']:.2f} decisions/episode)")
    res = numpy_vectorized(setup, args.numpy_episodes, batch=args.batch, compact=False)
    print(f"numpy_vectorized (no compaction): {res['episodes_per_s']:,.0f} episodes/s")
    res = scipy_per_episode(setup, args.scipy_episodes)
    print(f"scipy_per_episode: {res['episodes_per_s']:,.1f} episodes/s "
          f"({res['episodes']} episodes, {res['seconds']:.1f} s, "
          f"{res['decisions'] / res['episodes']:.2f} decisions/episode)")
