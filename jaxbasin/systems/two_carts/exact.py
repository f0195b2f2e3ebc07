"""The two carts' exact solution (thesis §2.4.1, Fig. 2.8-2.10), independent of the
time-stepper: between impacts the motion is linear (modal solution of M q'' + K q = 0),
the wall contact's first touch is the first downward root of a Taylor series of the gap,
and the impact is Newton's law with the wall's restitution; plus the errors of a
time-stepped run against it.

The two carts (thesis §2.4.1, Fig. 2.5–2.10): time-stepped run, exact event-driven
reference, and the convergence of the one to the other.

- ``simulate_two_carts(dt, t_final)``: Moreau midpoint time-stepping
  (``jaxbasin.simulate.timestepping``) of ``jaxbasin.systems.two_carts.dynamics.TwoCarts``, as plain
  arrays (what ``jaxbasin simulate two-carts`` writes and the figures show);
- ``exact_solution(...)``: an independent event-driven solution in NumPy/SciPy float64.
  Between impacts the motion is linear, ``z' = A z`` for ``z = (x1, x2, x1', x2')``. Each
  impact time is the first root of ``x1(t)`` found on the Taylor series of ``expm(A t) z``
  (its coefficients ``A^k z / k!`` are exact, so a bounce of 1e-10 m/s is resolved to
  relative precision, which sampling ``expm`` could not: its rounding is ~1e-17 m absolute)
  by sampling for a sign change and ``scipy.optimize.brentq``; a known root at the segment
  start (just after an impact, or at a release from the wall) is divided out first. The state
  is carried between impacts by ``scipy.linalg.expm``. When the spring presses cart 1 onto
  the wall (``x2 < 0``), the bounces shrink by ``e_n`` each and accumulate in finite time;
  they are followed one by one until the rebound speed is below ``v_rest`` (default 1e-12
  m/s, reached after ~40 bounces for e_n = 0.5; the time and impulse left out are of order
  ``v_rest``), then cart 1 rests on the wall with contact force ``λ = -k2 x2`` until ``λ``
  would turn negative, i.e. until ``x2`` crosses 0 upwards (closed form: cart 2 then
  oscillates alone with ``ω = sqrt(k2/m2)``);
- ``convergence_study(dts, t_final)``: errors of the time-stepped run against the exact
  solution for a series of steps, and the log-log slope.

Experiments return plain data; ``jaxbasin.systems.two_carts.plots`` draws it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.linalg
import scipy.optimize

from jaxbasin.core.system import check_range

from .dynamics import THESIS_INITIAL_Q, THESIS_INITIAL_V, TwoCarts


@dataclasses.dataclass(frozen=True)
class ExactSolution:
    """The event-driven two-cart solution on [0, t_final] (float64, SI units).

    segments: list of ``(t_start, kind, z_start)``, kind 'free' or 'rest', ``z = (x1, x2,
    x1', x2')`` at the segment start (a segment ends where the next one starts, the last at
    ``t_final``); impact_times, impact_impulses: ``(k,)`` every wall impulse applied at an
    instant (the bounces, and the momentum taken out when an accumulation ends in rest).
    """

    m: tuple[float, float]
    k: tuple[float, float]
    e_n: float
    t_final: float
    segments: list
    impact_times: np.ndarray
    impact_impulses: np.ndarray

    @property
    def system_matrix(self) -> np.ndarray:
        return _system_matrix(self.m, self.k)

    def _segment_index(self, t):
        starts = np.array([s[0] for s in self.segments])
        return np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(starts) - 1)

    def state_at(self, t) -> tuple[np.ndarray, np.ndarray]:
        """``(q (len(t), 2), v (len(t), 2))`` at times ``t`` (closed form per segment).

        At an impact instant the post-impact velocity is returned."""
        t = np.atleast_1d(np.asarray(t, np.float64))
        idx = self._segment_index(t)
        z = np.empty((t.size, 4))
        modes = _modes(self.m, self.k)
        omega2 = math.sqrt(self.k[1] / self.m[1])
        for i, (t0, kind, z0) in enumerate(self.segments):
            sel = idx == i
            if not np.any(sel):
                continue
            tau = t[sel] - t0
            if kind == "free":
                z[sel] = _modal_states(modes, z0, tau)
            else:
                x2, v2 = _rest_x2(z0[1], z0[3], omega2, tau)
                z[sel] = np.stack([np.zeros_like(tau), x2, np.zeros_like(tau), v2], axis=1)
        return z[:, :2], z[:, 2:]

    def cumulative_impulse(self, t) -> np.ndarray:
        """Total wall impulse (N s) over [0, t] (impacts at instants ``<= t`` plus the
        resting contact force integrated), ``(len(t),)``."""
        t = np.atleast_1d(np.asarray(t, np.float64))
        cum = np.cumsum(np.concatenate([[0.0], self.impact_impulses]))
        total = cum[np.searchsorted(self.impact_times, t, side="right")]
        omega2 = math.sqrt(self.k[1] / self.m[1])
        ends = [s[0] for s in self.segments[1:]] + [self.t_final]
        for (t0, kind, z0), t1 in zip(self.segments, ends, strict=True):
            if kind != "rest":
                continue
            tau = np.clip(t, t0, t1) - t0
            total = total + _rest_impulse(self.k[1], z0[1], z0[3], omega2, tau)
        return total

    def impulse_per_step(self, t_edges) -> np.ndarray:
        """Wall impulse (N s) in each interval ``(t_edges[j], t_edges[j+1]]``."""
        return np.diff(self.cumulative_impulse(t_edges))


def _system_matrix(m, k) -> np.ndarray:
    """``A`` of ``z' = A z`` for the free motion, z = (x1, x2, x1', x2')."""
    m1, m2 = m
    k1, k2 = k
    stiff = np.array([[-(k1 + k2) / m1, k2 / m1], [k2 / m2, -k2 / m2]])
    return np.block([[np.zeros((2, 2)), np.eye(2)], [stiff, np.zeros((2, 2))]])


def _modes(m, k):
    """Modal form ``K φ = ω² M φ`` (mass-normalized): ``(ω (2,), Φ (2, 2), M (2, 2))``."""
    mass = np.diag(m)
    stiff = np.array([[k[0] + k[1], -k[1]], [-k[1], k[1]]])
    w2, phi = scipy.linalg.eigh(stiff, mass)
    return np.sqrt(np.maximum(w2, 0.0)), phi, mass


def _modal_states(modes, z0, tau) -> np.ndarray:
    """Free-motion states ``(len(tau), 4)`` from ``z0`` after times ``tau`` (closed form)."""
    omega, phi, mass = modes
    a = phi.T @ mass @ z0[:2]
    b = phi.T @ mass @ z0[2:]
    wt = np.outer(tau, omega)
    safe = np.where(omega > 0, omega, 1.0)
    sin_over_w = np.where(omega > 0, np.sin(wt) / safe, tau[:, None])
    w_sin = np.where(omega > 0, np.sin(wt) * omega, 0.0)
    coords = (np.cos(wt) * a + sin_over_w * b) @ phi.T
    vels = (-w_sin * a + np.cos(wt) * b) @ phi.T
    return np.concatenate([coords, vels], axis=1)


def _rest_x2(x2, v2, omega, tau):
    """Cart 2 alone (cart 1 on the wall): ``(x2(τ), x2'(τ))``."""
    c, s = np.cos(omega * tau), np.sin(omega * tau)
    return x2 * c + v2 / omega * s, -x2 * omega * s + v2 * c


def _rest_impulse(k2, x2, v2, omega, tau):
    """``∫_0^τ λ dt`` with ``λ = -k2 x2(t)`` while cart 1 rests on the wall."""
    return -k2 * (x2 * np.sin(omega * tau) / omega + v2 * (1.0 - np.cos(omega * tau))
                  / omega**2)


def _taylor_coefficients(a_mat, z0, order: int) -> np.ndarray:
    """``c[k] = A^k z0 / k!``, shape ``(order + 1, 4)``: ``z(t) = Σ c[k] t^k``."""
    c = np.empty((order + 1, z0.size))
    c[0] = z0
    for j in range(1, order + 1):
        c[j] = a_mat @ c[j - 1] / j
    return c


def _first_downward_root(coef: np.ndarray, horizon: float, n_samples: int) -> float | None:
    """First ``t`` in (0, horizon] where ``p(t) = Σ coef[k] t^k`` (p > 0 just after 0) turns
    non-positive, or None. Samples a uniform grid plus a geometric one near 0 (short
    bounces), then ``brentq`` on the first sign change."""

    def p(t):
        return np.polynomial.polynomial.polyval(t, coef)

    grid = np.unique(np.concatenate([
        horizon * np.geomspace(1e-16, 1.0, 200), np.linspace(0.0, horizon, n_samples)[1:]]))
    vals = p(grid)
    bad = np.nonzero(vals <= 0)[0]
    if bad.size == 0:
        return None
    j = bad[0]
    if j == 0:  # within 1e-16 horizon of the start: as good as at it
        return float(grid[0])
    return float(scipy.optimize.brentq(p, grid[j - 1], grid[j], xtol=1e-300, rtol=1e-15))


def exact_solution(carts: TwoCarts | None = None, q0=THESIS_INITIAL_Q, v0=THESIS_INITIAL_V,
                   t_final: float = 60.0, *, v_rest: float = 1e-12, window: float = 0.1,
                   taylor_order: int = 30, samples: int = 400,
                   max_impacts: int = 100_000) -> ExactSolution:
    """The two carts solved event by event in float64 (module docstring).

    Args:
      carts: parameters (default thesis Fig. 2.6); k2 > 0 required.
      q0, v0: initial positions (x1 >= 0) and velocities (m, m/s).
      t_final: end time (s), > 0.
      v_rest: rebound speed (m/s) below which an accumulation of impacts is ended by rest.
      window: length (s) of the windows the root search works in (the Taylor series is
        accurate to rounding there for ω window ~ 0.5: 30 terms).
      taylor_order, samples: terms of the series, sign-change samples per window.
      max_impacts: bound on events (a ValueError if reached: not expected for e_n < 1).
    """
    carts = TwoCarts() if carts is None else carts
    m = (float(carts.m1), float(carts.m2))
    k = (float(carts.k1), float(carts.k2))
    e = float(carts.e_n)
    if k[1] <= 0:
        raise ValueError(f"k2 must be > 0 for the exact solution, got {k[1]}")
    check_range("t_final", t_final, 0.0, 1e5, low_open=True)
    z = np.array([*q0, *v0], np.float64)
    if z[0] < 0:
        raise ValueError(f"q0[0] (x1) must be >= 0 (the wall is at x1 = 0), got {z[0]}")
    a_mat = _system_matrix(m, k)
    step_map = scipy.linalg.expm(a_mat * window)
    omega2 = math.sqrt(k[1] / m[1])

    t = 0.0
    segments = [(0.0, "free", z.copy())]
    impact_t, impact_p = [], []
    while t < t_final:
        if len(impact_t) > max_impacts:
            raise ValueError(f"more than max_impacts={max_impacts} events before t_final")
        kind = segments[-1][1]
        if kind == "rest":
            # λ = -k2 x2 >= 0 until x2 crosses 0 upwards: x2 = R cos(ω τ - φ)
            x2, v2 = z[1], z[3]
            phase = math.atan2(v2 / omega2, x2)
            tau = (phase - 0.5 * math.pi) / omega2
            while tau <= 0:
                tau += 2 * math.pi / omega2
            if t + tau >= t_final:
                break
            x2e, v2e = _rest_x2(x2, v2, omega2, tau)
            t += tau
            z = np.array([0.0, 0.0, 0.0, float(v2e)])  # x2e = 0 up to rounding: set it
            segments.append((t, "free", z.copy()))
            continue
        # free flight: look for the next impact window by window
        hit = None
        while hit is None and t < t_final:
            horizon = min(window, t_final - t)
            coef = _taylor_coefficients(a_mat, z, taylor_order)
            x1 = coef[:, 0].copy()
            lead = 0
            while lead < 3 and x1[lead] == 0.0:  # divide out the known root at τ = 0
                lead += 1
            root = _first_downward_root(x1[lead:], horizon, samples)
            if root is None:
                z = step_map @ z if horizon == window else scipy.linalg.expm(a_mat * horizon) @ z
                t += horizon
            else:
                hit = root
        if hit is None:
            break
        z = np.polynomial.polynomial.polyval(hit, coef)  # (4,) state at the impact
        t += hit
        v_minus = z[2]
        v_plus = -e * v_minus
        z[0] = 0.0
        wall_accel = k[1] * z[1] / m[0]  # x1'' at x1 = 0 without contact force
        if v_plus < v_rest and wall_accel <= 0:
            impact_t.append(t)
            impact_p.append(-m[0] * v_minus)  # the bounces left out bring v1 to 0
            z[2] = 0.0
            segments.append((t, "rest", z.copy()))
        else:
            impact_t.append(t)
            impact_p.append(m[0] * (v_plus - v_minus))
            z[2] = v_plus
            segments.append((t, "free", z.copy()))
    return ExactSolution(m=m, k=k, e_n=e, t_final=float(t_final), segments=segments,
                         impact_times=np.asarray(impact_t), impact_impulses=np.asarray(impact_p))


def errors_against_exact(run: dict, exact: ExactSolution) -> dict:
    """Errors of a time-stepped run (``simulate_two_carts``) against the exact solution.

    Returns floats: ``q_max`` (max over steps of max |Δx1|, |Δx2|, m), ``q_mean`` (the mean
    of the same, m), ``v_l1`` (time-average of |Δv| summed over both carts, m/s: velocity
    jumps make the max useless), ``impulse_l1`` (time-average of the error of the
    cumulative wall impulse, N s: its max is one impulse wherever an impact time is off by
    a step), ``impulse_total`` (error of the impulse over the whole run, N s),
    ``penetration`` (max of -x1, m).
    """
    t = run["t"]
    q_ex, v_ex = exact.state_at(t)
    dq = np.abs(run["q"] - q_ex).max(axis=1)
    dv = np.abs(run["v"] - v_ex).sum(axis=1)
    cum = np.cumsum(run["impulse"])
    return {
        "q_max": float(dq.max()),
        "q_mean": float(dq.mean()),
        "v_l1": float(dv.mean()),
        "impulse_l1": float(np.abs(cum - exact.cumulative_impulse(t)).mean()),
        "impulse_total": float(abs(cum[-1] - exact.cumulative_impulse(t[-1:])[0])),
        "penetration": float(max(0.0, -run["q"][:, 0].min())),
    }


def with_exact(run: dict, exact: ExactSolution) -> dict:
    """``run`` plus the exact solution at its times: ``exact_q``, ``exact_v`` (n, 2),
    ``exact_impulse`` (n,) per step, ``exact_impact_times``, ``exact_impact_impulses``."""
    q, v = exact.state_at(run["t"])
    return {**run, "exact_q": q, "exact_v": v,
            "exact_impulse": np.concatenate([[0.0], exact.impulse_per_step(run["t"])]),
            "exact_impact_times": exact.impact_times,
            "exact_impact_impulses": exact.impact_impulses}
