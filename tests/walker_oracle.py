"""An independent reference for actuated compass-walker episodes: scipy's solve_ivp with
events, written from the model's equations (docs/learning.md, thesis §2.3.1) and sharing no
code with the library.

One decision holds a constant hip torque for ``interval`` τ. Events:

- heel strike: φ - 2θ crossing zero upwards *with θ < 0 at the crossing* (scipy locates every
  upward crossing; crossings with θ >= 0 are the swing foot scuffing and are skipped);
- terminal sets: |θ| = π/2 (fall), |φ| = π (over-reach) and, with ``lift_off``, the stance
  normal force cos(θ - γ) - θ'^2 reaching zero from above.

The earliest of these wins; a heel strike is GOAL (the legs swap), a terminal set FAIL.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

RUNNING, GOAL, FAIL = 0, 1, 2
OPTIONS = {"method": "DOP853", "rtol": 1e-10, "atol": 1e-12, "max_step": 0.01}


def _failed(y, slope, lift_off):
    return (abs(y[0]) > 0.5 * math.pi or abs(y[1]) > math.pi
            or (lift_off and math.cos(y[0] - slope) - y[2] ** 2 < 0))


def decision(y, torque, interval, slope=0.009, lift_off=True, options=OPTIONS):
    """(status, state, time of the event or interval) after one decision from state ``y``."""
    if _failed(y, slope, lift_off):
        return FAIL, np.asarray(y), 0.0

    def rhs(t, z):
        th, ph, dth, dph = z
        s = math.sin(th - slope)
        return [dth, dph, s, s + math.sin(ph) * (dth * dth - math.cos(th - slope)) + torque]

    def heel(t, z):
        return z[1] - 2.0 * z[0]

    heel.direction = 1

    def fall(t, z):
        return abs(z[0]) - 0.5 * math.pi

    def over(t, z):
        return abs(z[1]) - math.pi

    def lift(t, z):
        return z[2] ** 2 - math.cos(z[0] - slope)

    for ev in (fall, over, lift):
        ev.terminal, ev.direction = True, 1
    events = [heel, fall, over] + ([lift] if lift_off else [])
    sol = solve_ivp(rhs, (0.0, interval), y, events=events, **options)
    t_end = sol.t[-1]
    for te, ye in zip(sol.t_events[0], sol.y_events[0], strict=True):
        if ye[0] < 0 and te <= t_end:
            return GOAL, ye, te
    if sol.status == 1:
        return FAIL, sol.y[:, -1], t_end
    return RUNNING, sol.y[:, -1], t_end


def episode(y0, torques, interval, slope=0.009, lift_off=True):
    """(status, time) of an episode holding ``torques[k]`` in decision k (status RUNNING if no
    event ended it within ``len(torques)`` decisions)."""
    y, t = np.asarray(y0, float), 0.0
    for torque in torques:
        status, y, dt = decision(y, torque, interval, slope, lift_off)
        t += dt
        if status != RUNNING:
            return status, t
    return RUNNING, t


def passive_step_map(z, gamma=0.009, rtol=1e-11, max_step=0.01):
    """The passive walker's step map by scipy (Garcia et al. 1998; the model's equations, no
    library code): post-strike (θ, θ') to the next post-strike state, and the step's period
    (τ). The strike is the first upward crossing of φ - 2θ with θ < 0 and φ < 0, located by
    ``solve_ivp`` at ``rtol`` (atol 1e-12) and ``max_step`` (near the basin edge φ - 2θ dips
    below zero for < 0.1 τ, docs/systems.md, "Compass walker")."""

    def rhs(t, y):
        th, ph, dth, dph = y
        return [dth, dph, np.sin(th - gamma),
                np.sin(th - gamma) + np.sin(ph) * (dth**2 - np.cos(th - gamma))]

    def crossing(t, y):  # φ - 2θ crossing upward; kept only where θ < 0 and φ < 0
        return y[1] - 2 * y[0]

    crossing.direction = 1
    th, dth = z
    y0 = [th, 2 * th, dth, (1 - np.cos(2 * th)) * dth]
    sol = solve_ivp(rhs, (0, 8), y0, events=crossing, rtol=rtol, atol=1e-12,
                    max_step=max_step)
    t_ev, y = next((t, y) for t, y in zip(sol.t_events[0], sol.y_events[0], strict=True)
                   if y[0] < 0 and y[1] < 0)
    return np.array([-y[0], np.cos(2 * y[0]) * y[2]]), t_ev
