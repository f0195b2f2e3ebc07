"""The compass walker's decision by ``scipy.integrate.solve_ivp``
(``jaxbasin.baselines.scipy_episodes.ScipyTwin``) for the per-episode scipy Q baseline
(``scipy_baseline``, the walker's ``BenchPlan.scipy``): heel strike (φ - 2θ crossing
upward with θ < 0 and φ < 0) as an event; falls, over-reach and lift-off as terminal
events (thesis §2.3.1, §5.2.1; docs/systems.md). scipy is imported inside the decision.
"""

from __future__ import annotations

import math

from jaxbasin.baselines.problem import FAIL, GOAL, RUNNING
from jaxbasin.baselines.scipy_episodes import ScipyTwin, scipy_per_episode

from .numpy_twin import slice_to_state


def walker_failed(y, slope, lift_off) -> bool:
    """Whether the state y (4,) has fallen, over-reached or (with ``lift_off``) lifted off."""
    return abs(y[0]) > 0.5 * math.pi or abs(y[1]) > math.pi or (
        lift_off and math.cos(y[0] - slope) - y[2] * y[2] < 0)


def walker_scipy_decision(x, u, interval, options, *, slope, lift_off):
    """One decision of ``interval`` from x (4,) under hip torque u: (x_after (4,), status)
    with GOAL at the first heel strike (its reset applied), FAIL in a terminal set."""
    from scipy.integrate import solve_ivp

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
    if walker_failed(x, slope, lift_off):  # starting inside a terminal set
        return list(x), FAIL
    sol = solve_ivp(rhs, (0.0, interval), x, events=events, **options)
    t_end = sol.t[-1]
    for te, ye in zip(sol.t_events[0], sol.y_events[0], strict=True):
        if ye[0] < 0 and ye[1] < 0 and te <= t_end:  # the first real heel strike wins
            th, dth = ye[0], ye[2]
            c2 = cos(2.0 * th)
            return [-th, -2.0 * th, c2 * dth, c2 * (1.0 - c2) * dth], GOAL
    y = sol.y[:, -1].tolist()
    if sol.status == 1:
        return y, FAIL
    return y, FAIL if walker_failed(y, slope, lift_off) else RUNNING


def walker_scipy_twin(walker) -> ScipyTwin:
    """The ``ScipyTwin`` of a ``CompassWalker`` (its slope and lift-off test)."""
    slope, lift_off = float(walker.slope), bool(walker.lift_off)

    def decide(x, u, interval, options):
        return walker_scipy_decision(x, u, interval, options, slope=slope, lift_off=lift_off)

    return ScipyTwin(decide=decide, start=slice_to_state)


def scipy_baseline(setup, episodes: int, **kw) -> dict:
    """The walker's ``BenchPlan.scipy``: ``scipy_per_episode`` on ``setup`` with the twin
    of its walker (keywords: seed, options, q)."""
    return scipy_per_episode(setup, walker_scipy_twin(setup.task.system), episodes, **kw)
