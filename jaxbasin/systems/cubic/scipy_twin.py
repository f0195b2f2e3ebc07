"""The cubic-linear system's decision by ``scipy.integrate.solve_ivp``
(``jaxbasin.baselines.scipy_episodes.ScipyTwin``) for the per-episode scipy Q baseline
(``scipy_baseline``, the cubic problem's ``BenchPlan.scipy``): reaching the goal or the
sink square is a terminal event (thesis §5.1.1). scipy is imported inside the decision.
"""

from __future__ import annotations

from jaxbasin.baselines.problem import FAIL, GOAL, RUNNING
from jaxbasin.baselines.scipy_episodes import ScipyTwin, scipy_per_episode


def cubic_scipy_decision(x, u, interval, options, *, a, r):
    """One decision of ``interval`` from x (2,) under control u: (x_after (2,), status),
    GOAL or FAIL in the square of half-width r around (a, 0) or (-a, 0)."""
    from scipy.integrate import solve_ivp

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
    sol = solve_ivp(rhs, (0.0, interval), x, events=[goal, sink], **options)
    y = sol.y[:, -1].tolist()
    if sol.status == 1:
        return y, GOAL if len(sol.t_events[0]) else FAIL
    if goal(0, y) < 0:
        return y, GOAL
    if sink(0, y) < 0:
        return y, FAIL
    return y, RUNNING


def cubic_scipy_twin(cubic) -> ScipyTwin:
    """The ``ScipyTwin`` of a ``CubicLinear`` (its a and goal radius)."""
    a, r = float(cubic.a), float(cubic.goal_radius)

    def decide(x, u, interval, options):
        return cubic_scipy_decision(x, u, interval, options, a=a, r=r)

    return ScipyTwin(decide=decide)


def scipy_baseline(setup, episodes: int, **kw) -> dict:
    """The cubic problem's ``BenchPlan.scipy``: ``scipy_per_episode`` on ``setup`` with the
    twin of its system (keywords: seed, options, q)."""
    return scipy_per_episode(setup, cubic_scipy_twin(setup.task.system), episodes, **kw)
