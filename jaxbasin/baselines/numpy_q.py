"""The hand-vectorized NumPy Q learner, the strongest "no JAX" baseline we could write quickly.

``numpy_vectorized`` learns the problem of a ``jaxbasin.problems.setup.Setup``
(``jaxbasin.baselines.problem``) by NumPy over the whole batch: the same fixed-step float32
RK4 (with k1 carried over, 4 vector-field evaluations per substep), arrays of shape (B,) per
state component, episodes that have ended are *dropped* from the arrays (compaction,
something a vmapped JAX program cannot do), epsilon-greedy on the whole batch and the
mean-of-TD-errors duplicate rule of ``jaxbasin.learn.qlearning.apply_updates`` with
``np.add.at`` (``numpy_apply_updates``). Heel strike: a sign change of g = 2θ - φ over a
substep (g0 > 0 >= g1) with θ < 0, φ < 0 at both ends, located by linear interpolation of g,
then (like jaxbasin) the partial step is re-integrated with one RK4 step and one Newton
correction on g. Unlike jaxbasin's Hermite cubic test this misses heel strikes whose dip lies
wholly inside one substep (rare, at the basin edge; acceptable for a throughput baseline).

``tests/test_baselines.py`` checks ``numpy_decision`` against ``decision_step`` and
``numpy_apply_updates`` against ``apply_updates``.
"""

from __future__ import annotations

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


def cell_index(problem: Problem, x) -> np.ndarray:
    """Flat C-order cell index of states x (d, n), the clip rule of jaxbasin.core.grid."""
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
