"""The three-contact walker's step map and gait (thesis §2.3.1, docs/compass_contact.md):
the map from double-stance states (θ, θ') to the state just after the next heel strike,
time-stepped and vmapped, against the ODE walker's; its convergence as dt shrinks
(first order expected, thesis §2.4.1); the period-one gait as a fixed point of the map and
finite-difference estimates of its eigenvalues.

Experiments return plain data; ``jaxbasin.systems.compass_contact.plots`` draws it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.numerics import loglog_slope
from jaxbasin.core.system import FAIL, GOAL, RUNNING, check_range
from jaxbasin.simulate import timestepping as ts
from jaxbasin.systems.compass_walker.dynamics import CompassWalker
from jaxbasin.systems.compass_walker.gait import step_map as _ode_step_map

from .dynamics import SWING, CompassContact
from .stepper import (
    WalkerState,
    contact_walker_settings,
    heel_struck,
    walker_outcome,
    walker_step,
)


def _run_one(walker, settings, q, v, armed, torque, max_steps, stop):
    """Moreau steps (legs never swapped) from ``(q, v)`` until a strike, a fall, a lift-off
    (only if ``stop``), an unsolved step or ``max_steps``: ``(time-stepper state, status)``."""
    decide = walker_outcome(walker)

    def outcome(state):
        return jnp.where(stop, decide(state), RUNNING)

    u = walker.hip_torque(torque, q.dtype)

    def cond(carry):
        state, status, k = carry
        return (status == RUNNING) & (k < max_steps)

    def body(carry):
        state, _, k = carry
        nxt, _ = walker_step(walker, settings, state, u, swap=False)
        status = jnp.where(nxt.ts.status == RUNNING, outcome(nxt.ts), nxt.ts.status)
        return nxt, status.astype(jnp.int32), k + 1

    start = WalkerState(ts.initial_state(walker, q, v), armed)
    state, status, _ = jax.lax.while_loop(
        cond, body, (start, jnp.asarray(RUNNING, jnp.int32), jnp.zeros((), max_steps.dtype)))
    return state.ts, status


@jax.jit
def _run_batch(walker, settings, q, v, armed, torque, max_steps, stop):
    # walker and settings are pytrees: one compilation serves every dt, slope, leg mass
    return jax.vmap(lambda q_, v_, a_: _run_one(walker, settings, q_, v_, a_, torque,
                                                max_steps, stop))(q, v, armed)


def run_until_event(q, v, walker: CompassContact | None = None,
                    settings: ts.TimeStepSettings | None = None, torque: float = 0.0,
                    max_time: float = 20.0, armed=None, stop: bool = True,
                    dtype: str = "float64") -> dict:
    """Time-step a batch of walkers from ``(q, v)`` (P, 4) each until the one-step
    outcome (``walker_outcome``) is decided (``stop=False``: never), an unsolved step, or
    ``max_time`` (τ). The batch shape, not the values, decides the compilation: one
    compilation serves every walker, dt and start of that batch size and dtype.

    ``armed``: (P,) bool latch of the swing-foot contact (None: armed where the swing foot
    is clear in front, ``walker_state``).

    Returns:
      dict of NumPy arrays: ``q``, ``v`` (P, 4) and ``t`` (P,) at the end (legs not
      swapped), ``status`` (P,) (GOAL, FAIL, UNSOLVED; RUNNING at ``max_time``),
      ``closed`` (P,) the last step's bitmask, ``impulse_n``, ``impulse_t`` (P, 3) its
      impulses, ``residual`` (P,), ``energy`` (P,) at the end (M g l).
    """
    walker = CompassContact() if walker is None else walker
    settings = contact_walker_settings() if settings is None else settings
    if dtype not in ("float32", "float64"):
        raise ValueError(f"dtype must be 'float32' or 'float64', got {dtype!r}")
    check_range("max_time", max_time, 0.0, 1e4, low_open=True)
    max_steps = int(math.ceil(max_time / float(settings.dt)))
    with jax.enable_x64(dtype == "float64"):
        jdt = jnp.float64 if dtype == "float64" else jnp.float32
        q = jnp.asarray(np.reshape(q, (-1, 4)), jdt)
        v = jnp.asarray(np.reshape(v, (-1, 4)), jdt)
        if armed is None:
            armed = jax.vmap(walker.swing_clear_in_front)(q)
        armed = jnp.broadcast_to(jnp.asarray(armed, bool), q.shape[:1])
        cast = partial(jax.tree.map, lambda a: jnp.asarray(a, jdt))
        state, status = _run_batch(cast(walker), cast(settings), q, v, armed,
                                   jnp.asarray(torque, jdt), jnp.asarray(max_steps, jnp.int32),
                                   jnp.asarray(bool(stop)))
        energy = jax.vmap(walker.energy)(state.q, state.v)
        out = {"q": state.q, "v": state.v, "t": state.t, "status": status,
               "closed": state.closed, "impulse_n": state.impulse_n,
               "impulse_t": state.impulse_t, "residual": state.residual, "energy": energy}
        return {k: np.asarray(a) for k, a in out.items()}


def contact_step_map(theta, dtheta, walker: CompassContact | None = None,
                     settings: ts.TimeStepSettings | None = None, torque: float = 0.0,
                     max_time: float = 20.0, dtype: str = "float64") -> dict:
    """Heel strike to heel strike of the time-stepped walker, from slice points.

    Args:
      theta, dtheta: ``(P,)`` double-stance states just after a strike (rad, rad/τ).
      walker, settings: the model and the time-stepper (defaults: ``CompassContact()``,
        ``contact_walker_settings()``).
      torque: constant hip torque (the ODE walker's units), 0: passive.
      max_time: give up after this time (τ); status stays RUNNING.
      dtype: 'float64' (runs under ``jax.enable_x64``) or 'float32'.

    Returns:
      dict of NumPy arrays ``(P,)``: ``theta``, ``dtheta`` just after the next strike (the
      struck leg's angle and rate: the next stance leg), ``period`` (τ, the strike step's
      end time), ``status`` (GOAL at a strike, FAIL, UNSOLVED or RUNNING), ``closed``,
      ``residual``.
    """
    walker = CompassContact() if walker is None else walker
    with jax.enable_x64(dtype == "float64"):
        jdt = jnp.float64 if dtype == "float64" else jnp.float32
        q, v = walker.slice_to_state(jnp.asarray(np.ravel(theta), jdt),
                                     jnp.asarray(np.ravel(dtheta), jdt))
        q, v = np.asarray(q), np.asarray(v)
    run = run_until_event(q, v, walker, settings, torque, max_time, armed=False, dtype=dtype)
    return {"theta": run["q"][:, 3], "dtheta": run["v"][:, 3], "period": run["t"],
            "status": run["status"], "closed": run["closed"], "residual": run["residual"]}


#: Bisections that place a heel strike inside its time step (``located_step_map``): the
#: strike's instant to ``dt 2⁻⁶⁰``, below float64 rounding of the period.
STRIKE_BISECTIONS = 60
#: Phases of ``_run_located``'s loop: stepping, bisecting the strike step, the impact, done.
_STEPPING, _BISECTING, _IMPACT, _DONE = 0, 1, 2, 3


def _run_located(walker, settings, q, v, torque, max_steps, bisections):
    """Moreau steps from ``(q, v)`` on the slice with the swing-foot contact disabled,
    until a step would end with the (armed, enabled) swing foot at or below the slope; that
    step's length is then bisected to the swing foot's zero height, and the impact is a
    zero-length Moreau step (``moreau_step(dt=0)``) with the contact enabled. One
    ``moreau_step`` in the loop body, its length and contacts picked by the phase, so it is
    compiled once. Returns ``(time-stepper state, status)``: at a strike (GOAL) the state
    just after the impact, else the last state (FAIL: fall or lift-off, UNSOLVED, or
    RUNNING at ``max_steps``)."""
    decide = walker_outcome(walker)
    u = walker.hip_torque(torque, q.dtype)
    dt = jnp.asarray(settings.dt, q.dtype)
    zero = jnp.zeros_like(dt)

    def swing_height(s):
        return walker.contact_heights(s.q)[SWING]

    def cond(carry):
        phase, k = carry[4], carry[7]
        return (phase != _DONE) & ((k < max_steps) | (phase != _STEPPING))

    def body(carry):
        base, sub, lo, hi, phase, n, status, k = carry
        stepping, bisecting, impact = (phase == _STEPPING), (phase == _BISECTING), \
            (phase == _IMPACT)
        length = jnp.where(stepping, dt, jnp.where(bisecting, 0.5 * (lo + hi), zero))
        start = jax.tree.map(lambda a, b: jnp.where(impact, a, b), sub, base.ts)
        nxt = ts.moreau_step(walker.with_armed(impact), settings, start, u, dt=length)
        below = (swing_height(nxt) <= 0) & (nxt.status == RUNNING)
        # stepping: a free step that ends with the armed, enabled swing foot on or below
        # the slope holds the strike; the step is not taken, its length is bisected
        enabled = base.armed & (nxt.q[2] < 0) & (nxt.q[3] > 0)
        cross = stepping & enabled & below
        outcome = jnp.where(nxt.status == RUNNING, decide(nxt), nxt.status)
        take = stepping & ~cross
        new_base = WalkerState(nxt, base.armed | walker.swing_clear_in_front(nxt.q))
        base = jax.tree.map(lambda a, b: jnp.where(take, a, b), new_base, base)
        # bisecting: keep the shortest length found so far that ends on or below the slope
        keep = cross | (bisecting & below) | impact
        sub = jax.tree.map(lambda a, b: jnp.where(keep, a, b), nxt, sub)
        lo = jnp.where(bisecting & ~below, 0.5 * (lo + hi), jnp.where(cross, zero, lo))
        hi = jnp.where(bisecting & below, 0.5 * (lo + hi), jnp.where(cross, dt, hi))
        n = jnp.where(bisecting, n + 1, 0)
        struck = heel_struck(nxt) & (nxt.status == RUNNING)
        status = jnp.where(take, outcome, status)
        status = jnp.where(impact, jnp.where(struck, GOAL, jnp.where(
            nxt.status == RUNNING, FAIL, nxt.status)), status)
        phase = jnp.where(take & (outcome != RUNNING), _DONE, phase)
        phase = jnp.where(cross, _BISECTING, phase)
        phase = jnp.where(bisecting & (n >= bisections), _IMPACT, phase)
        phase = jnp.where(impact, _DONE, phase)
        return base, sub, lo, hi, phase, n, status.astype(jnp.int32), k + stepping

    start = WalkerState(ts.initial_state(walker, q, v), jnp.asarray(False))
    int0 = jnp.zeros((), jnp.int32)
    carry = (start, start.ts, zero, dt, int0 + _STEPPING, int0, int0 + RUNNING, int0)
    base, sub, _, _, phase, _, status, _ = jax.lax.while_loop(cond, body, carry)
    final = jax.tree.map(lambda a, b: jnp.where(status == GOAL, a, b), sub, base.ts)
    return final, status


@jax.jit
def _located_batch(walker, settings, theta, dtheta, torque, max_steps, bisections):
    def one(th, dth):
        q, v = walker.slice_to_state(th, dth)
        return _run_located(walker, settings, q, v, torque, max_steps, bisections)

    return jax.vmap(one)(theta, dtheta)


def located_step_map(theta, dtheta, walker: CompassContact | None = None,
                     settings: ts.TimeStepSettings | None = None, torque: float = 0.0,
                     max_time: float = 20.0, bisections: int = STRIKE_BISECTIONS) -> dict:
    """Heel strike to heel strike of the time-stepped walker with the strike placed inside
    its time step: a map continuous in the start state (float64).

    ``contact_step_map`` ends at the Moreau step whose midpoint finds the swing foot on the
    slope, so its strike time moves in jumps of ``dt`` and the map jumps by O(dt) (~1e-4
    rad at dt = 1e-3) wherever the strike moves to the next step; a fixed-point search on it
    cannot get below that. Here the steps run with the swing-foot contact disabled until a
    step would end with the swing foot (armed and enabled, ``CompassContact.swing_enabled``)
    on or below the slope; that step's length ``h`` in ``(0, dt]`` is bisected
    (``bisections`` times) to the zero of the foot's height (the gap's zero), and the strike
    is the plastic impact at that instant: Moreau's step in the limit ``Δt -> 0``
    (``moreau_step(dt=0)``, both feet closed). A strike at the end of a step (``h = dt``) and
    at the start of the next (``h -> 0``) are the same state, so the map is continuous. The
    flight is still Moreau's midpoint rule, first order in ``dt`` (thesis §2.4.1).

    Args:
      theta, dtheta: ``(P,)`` double-stance states just after a strike (rad, rad/τ).
      walker, settings: the model and the time-stepper (defaults ``CompassContact()``,
        ``contact_walker_settings()``).
      torque: constant hip torque (the ODE walker's units), 0: passive.
      max_time: give up after this time (τ); status stays RUNNING.
      bisections: halvings of the strike step, in [1, 200].

    Returns:
      dict of NumPy arrays ``(P,)``: ``theta``, ``dtheta`` just after the strike (the
      struck leg's angle and rate), ``period`` (τ, the strike's instant), ``status``
      (GOAL at a strike; FAIL at a fall or lift-off; UNSOLVED; RUNNING at ``max_time``),
      ``impulse_n`` (P, 3) the impact's normal impulses, ``residual``.
    """
    walker = CompassContact() if walker is None else walker
    settings = contact_walker_settings() if settings is None else settings
    check_range("max_time", max_time, 0.0, 1e4, low_open=True)
    check_range("bisections", bisections, 1, 200)
    max_steps = int(math.ceil(max_time / float(settings.dt)))
    with jax.enable_x64(True):
        cast = partial(jax.tree.map, lambda a: jnp.asarray(a, jnp.float64))
        state, status = _located_batch(
            cast(walker), cast(settings), jnp.asarray(np.ravel(theta), jnp.float64),
            jnp.asarray(np.ravel(dtheta), jnp.float64), jnp.asarray(torque, jnp.float64),
            jnp.asarray(max_steps, jnp.int32), jnp.asarray(int(bisections), jnp.int32))
        out = {"theta": state.q[:, 3], "dtheta": state.v[:, 3], "period": state.t,
               "status": status, "impulse_n": state.impulse_n, "residual": state.residual}
        return {k: np.asarray(a) for k, a in out.items()}


def ode_step_map(theta, dtheta, slope: float = 0.009, h: float = 1e-3,
                 max_time: float = 20.0) -> dict:
    """The ODE walker's step map (``jaxbasin.systems.compass_walker.gait.step_map``, RK4 step ``h``
    τ, located strikes) in float64, passive: dict ``theta``, ``dtheta``, ``period``,
    ``status`` ``(P,)``."""
    walker = CompassWalker(slope=slope, torques=(0.0,))
    with jax.enable_x64(True):
        run = jax.jit(jax.vmap(lambda z: _ode_step_map(walker, z, h, max_time)))
        z = jnp.stack([jnp.asarray(np.ravel(theta), jnp.float64),
                       jnp.asarray(np.ravel(dtheta), jnp.float64)], axis=1)
        nxt, period, status = run(z)
        return {"theta": np.asarray(nxt[:, 0]), "dtheta": np.asarray(nxt[:, 1]),
                "period": np.asarray(period), "status": np.asarray(status)}




def map_convergence(theta, dtheta, dts: Sequence[float] = (4e-3, 2e-3, 1e-3),
                    walker: CompassContact | None = None, iterations: int = 20,
                    relaxation: float = 1.0, dtype: str = "float64") -> dict:
    """The time-stepped step map against the ODE walker's from the same slice points, for
    a series of steps ``dts`` (τ).

    Returns:
      dict: ``dt`` (k,), ``theta0``, ``dtheta0`` (P,), ``ode`` (the ODE map, dict),
      ``contact`` (list of k maps), ``error`` (k,) the largest ``|Δθ| + |Δθ'|`` over the
      points that strike in both models, ``mean_error`` (k,) its mean, ``period_error``
      (k,), ``agree`` (k,) the fraction of points with the same outcome (strike or not),
      and ``slope`` of log error vs log dt.
    """
    walker = CompassContact() if walker is None else walker
    theta0, dtheta0 = np.ravel(theta).astype(float), np.ravel(dtheta).astype(float)
    ode = ode_step_map(theta0, dtheta0, slope=float(walker.slope))
    maps, err, mean_err, perr, agree = [], [], [], [], []
    for dt in dts:
        settings = contact_walker_settings(dt=dt, iterations=iterations, relaxation=relaxation)
        m = contact_step_map(theta0, dtheta0, walker, settings, dtype=dtype)
        both = (m["status"] == GOAL) & (ode["status"] == GOAL)
        d = np.abs(m["theta"] - ode["theta"]) + np.abs(m["dtheta"] - ode["dtheta"])
        err.append(float(np.max(d[both])) if both.any() else np.nan)
        mean_err.append(float(np.mean(d[both])) if both.any() else np.nan)
        perr.append(float(np.max(np.abs(m["period"] - ode["period"])[both]))
                    if both.any() else np.nan)
        agree.append(float(np.mean((m["status"] == GOAL) == (ode["status"] == GOAL))))
        maps.append(m)
    err = np.asarray(err)
    return {"dt": np.asarray(dts, float), "theta0": theta0, "dtheta0": dtheta0, "ode": ode,
            "contact": maps, "error": err, "mean_error": np.asarray(mean_err),
            "period_error": np.asarray(perr),
            "agree": np.asarray(agree), "slope": loglog_slope(dts, err),
            "leg_mass": float(walker.leg_mass)}


#: Points per evaluation of the located map in the gait search (``GaitMap``): one batch
#: shape, so one compilation serves the Newton steps, the finite differences and every dt.
GAIT_BATCH = 4
#: Forward-difference step (rad, rad/τ) of the Newton Jacobian: far above the located map's
#: resolution (~1e-13, measured) and small against its curvature.
NEWTON_FD_STEP = 1e-6
#: Halvings of a Newton step that does not reduce ``|P(z) - z|``.
NEWTON_BACKTRACKS = 6
#: Resolution of the located map (rad, rad/τ, float64): a 1e-13 change of the start moves
#: its image by 6e-13, linearly (measured at the gait); the floor of a gait's uncertainty.
MAP_RESOLUTION = 1e-12


class GaitMap:
    """``located_step_map`` of one walker and time-stepper, evaluated ``GAIT_BATCH`` points
    at a time (the batch padded), so every call reuses one compilation. ``__call__(z)``:
    ``z`` (k, 2) slice points -> (k, 2) the next; RuntimeError if one does not strike.
    ``period(z)``: the step's duration (τ) from ``z`` (2,). ``evaluations`` counts the
    batches."""

    def __init__(self, walker: CompassContact, settings: ts.TimeStepSettings):
        self.walker, self.settings, self.evaluations = walker, settings, 0

    def run(self, z) -> dict:
        z = np.atleast_2d(np.asarray(z, float))
        k = z.shape[0]
        pad = np.concatenate([z, np.repeat(z[-1:], (-k) % GAIT_BATCH, axis=0)])
        outs = []
        for j in range(0, pad.shape[0], GAIT_BATCH):
            outs.append(located_step_map(pad[j:j + GAIT_BATCH, 0], pad[j:j + GAIT_BATCH, 1],
                                         self.walker, self.settings))
            self.evaluations += 1
        out = {key: np.concatenate([o[key] for o in outs])[:k] for key in outs[0]}
        bad = out["status"] != GOAL
        if bad.any():
            j = int(np.argmax(bad))
            raise RuntimeError(f"the step map from {z[j]} does not strike (status "
                               f"{int(out['status'][j])})")
        return out

    def __call__(self, z) -> np.ndarray:
        out = self.run(z)
        return np.stack([out["theta"], out["dtheta"]], axis=1)

    def period(self, z) -> float:
        return float(self.run(np.asarray(z, float)[None])["period"][0])


def _newton_fixed_point(step: GaitMap, z, tol: float, max_iter: int) -> dict:
    """Newton's method on ``P(z) - z = 0`` with a forward-difference Jacobian (the point and
    its two differences in one batch) and backtracking (``find_contact_gait``)."""
    z = np.asarray(z, float)
    eye = np.eye(2)
    history, converged = [], False
    for it in range(1, max_iter + 1):  # noqa: B007 (reported after the loop)
        out = step(np.stack([z, z + NEWTON_FD_STEP * eye[0], z + NEWTON_FD_STEP * eye[1]]))
        pz, jac = out[0], (out[1:] - out[0]).T / NEWTON_FD_STEP
        r = pz - z
        dz = np.linalg.solve(eye - jac, r)
        history.append(z.copy())
        if np.max(np.abs(dz)) <= tol:
            converged, z = True, z + dz
            break
        if it == max_iter:
            break
        # backtracking: a full step from far away can leave the region where P is smooth
        lam, best = 1.0, None
        for _ in range(NEWTON_BACKTRACKS):
            trial = z + lam * dz
            try:
                if np.max(np.abs(step(trial[None])[0] - trial)) < np.max(np.abs(r)):
                    best = trial
                    break
            except RuntimeError:
                pass
            lam *= 0.5
        z = z + lam * dz if best is None else best
    return {"z": z, "change": float(np.max(np.abs(r))),
            "uncertainty": max(float(np.max(np.abs(dz))), MAP_RESOLUTION),
            "jacobian": jac, "iterations": it, "converged": converged,
            "history": np.asarray(history)}


def find_contact_gait(walker: CompassContact | None = None,
                      settings: ts.TimeStepSettings | None = None, guess=(0.2, -0.2),
                      tol: float = 1e-9, max_iter: int = 12) -> dict:
    """The period-one gait of the time-stepped walker: the fixed point ``z = P(z)`` of its
    step map with located strikes (``located_step_map``, float64) on the double-stance
    slice, by Newton's method with a forward-difference Jacobian (steps
    ``NEWTON_FD_STEP``) and backtracking.

    The plain time-stepped map (``contact_step_map``) jumps by O(dt) where the strike moves
    to the next step, so no iteration on it settles below ~1e-4 at dt = 1e-3; the located
    map is continuous, resolved to ~1e-13 (its change for a 1e-13 change of the start is
    linear, measured), and Newton meets a tolerance of 1e-9 in a few steps.

    Args:
      walker, settings: the model and the time-stepper (defaults ``CompassContact()``,
        ``contact_walker_settings()``).
      guess: the start ``(θ, θ')`` (rad, rad/τ).
      tol: converged when the Newton correction ``dz = (I - J)⁻¹ (P(z) - z)`` at the last
        point ``z`` is at most ``tol`` (max over the two components).
      max_iter: Newton iterations (map evaluations with their differences) at most.

    Returns:
      dict: ``theta``, ``dtheta``: converged, the last point plus its correction
      ``z + dz`` (its error is of order ``|dz|²`` and the Jacobian's error times ``|dz|``,
      far below ``|dz|``); not converged, the last point ``z``; ``period`` (τ) from there;
      ``iterations``, ``converged``, ``change`` (``max |P(z) - z|`` at the last point),
      ``uncertainty`` (``max |dz|``, at least ``MAP_RESOLUTION``: a bound on the error when
      converged, only the linearised distance when not), ``jacobian`` (2, 2) the
      forward-difference Jacobian at the last point, ``history`` (iterations, 2) the
      points evaluated, ``evaluations`` (batches of the map). RuntimeError if the map from
      a Newton point does not strike.
    """
    walker = CompassContact() if walker is None else walker
    settings = contact_walker_settings() if settings is None else settings
    check_range("tol", tol, 0.0, 1.0, low_open=True, high_open=True)
    check_range("max_iter", max_iter, 1, 1000)
    step = GaitMap(walker, settings)
    fp = _newton_fixed_point(step, guess, tol, int(max_iter))
    z = fp["z"]
    return {"theta": float(z[0]), "dtheta": float(z[1]), "period": step.period(z),
            "iterations": fp["iterations"], "converged": fp["converged"],
            "change": fp["change"], "uncertainty": fp["uncertainty"],
            "jacobian": fp["jacobian"], "history": fp["history"],
            "evaluations": step.evaluations}


def contact_gait_limit(walker: CompassContact | None = None,
                       settings: ts.TimeStepSettings | None = None, guess=(0.2, -0.2),
                       levels: int = 3, tol: float = 1e-9, max_iter: int = 12,
                       first: dict | None = None) -> dict:
    """The gait as ``dt -> 0``: the fixed points of the located map at ``dt / 2^i``,
    ``i < levels``, and their Richardson extrapolation for a first-order error (thesis
    §2.4.1: Moreau's midpoint rule is first order with impacts).

    With ``z(h) = z* + c₁ h + c₂ h² + ...`` the estimate from ``h`` and ``h/2`` is
    ``r(h) = 2 z(h/2) - z(h) = z* - c₂ h²/2 + ...``; the reported estimate is the last
    ``r`` and its ``uncertainty`` the change from the one before (max over θ and θ'), which
    is 3× its error when the expansion holds (with two levels: ``|z(h/2) - z(h)|``). The
    observed order is ``log2(|z(h) - z(h/2)| / |z(h/2) - z(h/4)|)``. ``first``: the gait
    at ``settings.dt`` already found (``find_contact_gait``'s dict), not searched again.
    ``guess``, ``tol``, ``max_iter``: as ``find_contact_gait``'s, at every level.

    Returns:
      dict: ``dt`` (levels,), ``gaits`` (levels, 2) the fixed points, ``period`` (levels,),
      ``fixed_point_uncertainty`` (levels,), ``converged`` (all levels converged),
      ``theta``, ``dtheta``, ``period_limit`` (the extrapolated gait), ``uncertainty``
      (of θ and θ', the max), ``period_uncertainty`` (τ, the same rule), ``order``
      (observed, None with two levels).
    """
    walker = CompassContact() if walker is None else walker
    settings = contact_walker_settings() if settings is None else settings
    check_range("levels", levels, 2, 6)
    dts = [float(settings.dt) / 2 ** i for i in range(int(levels))]
    zs, periods, unc, conv = [], [], [], True
    z = np.asarray(guess, float)
    for i, dt in enumerate(dts):
        if i >= 2:  # start from the first-order extrapolation of the last two
            z = zs[-1] + 0.5 * (zs[-1] - zs[-2])
        g = first if (i == 0 and first is not None) else find_contact_gait(
            walker, dataclasses.replace(settings, dt=dt), guess=z, tol=tol,
            max_iter=max_iter)
        z = np.array([g["theta"], g["dtheta"]])
        zs.append(z)
        periods.append(g["period"])
        unc.append(g["uncertainty"])
        conv &= g["converged"]
    zs, periods = np.asarray(zs), np.asarray(periods)
    rich = 2.0 * zs[1:] - zs[:-1]
    rich_p = 2.0 * periods[1:] - periods[:-1]
    if len(dts) >= 3:
        uncertainty = float(np.max(np.abs(rich[-1] - rich[-2])))
        period_uncertainty = float(abs(rich_p[-1] - rich_p[-2]))
        d = np.max(np.abs(np.diff(zs, axis=0)), axis=1)
        order = float(np.log2(d[-2] / d[-1]))
    else:
        uncertainty, order = float(np.max(np.abs(zs[1] - zs[0]))), None
        period_uncertainty = float(abs(periods[1] - periods[0]))
    return {"dt": np.asarray(dts), "gaits": zs, "period": periods,
            "fixed_point_uncertainty": np.asarray(unc), "converged": bool(conv),
            "theta": float(rich[-1, 0]), "dtheta": float(rich[-1, 1]),
            "period_limit": float(rich_p[-1]), "uncertainty": uncertainty,
            "period_uncertainty": period_uncertainty, "order": order}


#: Finite-difference steps of ``contact_gait_eigenvalues``: along the map's steep direction
#: and along its flat one (on the slice, rad and rad/τ).
FD_STEEP_STEP = 5e-4


FD_FLAT_STEP = 2e-2


def step_map_eigenvalues(step, z, steep_step: float = FD_STEEP_STEP,
                         flat_step: float = FD_FLAT_STEP) -> np.ndarray:
    """Eigenvalues of the Jacobian of a step map at ``z`` (2,) by central finite
    differences: ``step(points)`` maps (k, 2) slice points to (k, 2), and is called twice
    with 4 points.

    The passive gait's Jacobian is nearly of rank one (singular values ~12 and ~0.03 at
    γ = 0.009) and the map curves strongly along its steep direction, while its eigenvalues
    (modulus 0.59) hang on the small singular value. So: a first pass along θ and θ' with
    ``steep_step`` gives the two singular directions; the second differences along the
    steep one with ``steep_step`` and along the flat one with the larger ``flat_step``
    (where the map is nearly constant). Measured: on the ODE walker's map (RK4 h = 1e-3)
    this gives -0.1912 ± 0.5576i against the exact -0.1901 ± 0.5576i.
    """
    z = np.asarray(z, float)

    def central(directions, steps):
        d = np.asarray(directions, float) * np.asarray(steps, float)[:, None]
        out = step(np.concatenate([z + d, z - d]))
        k = d.shape[0]
        return ((out[:k] - out[k:]) / (2.0 * np.asarray(steps, float)[:, None])).T

    coarse = central(np.eye(2), (steep_step, steep_step))
    _, _, vt = np.linalg.svd(coarse)
    basis = vt.T  # columns: steep, flat direction
    along = central(basis.T, (steep_step, flat_step))
    return np.linalg.eigvals(along @ np.linalg.inv(basis))


def contact_gait_eigenvalues(theta: float, dtheta: float,
                             walker: CompassContact | None = None,
                             settings: ts.TimeStepSettings | None = None,
                             **steps) -> np.ndarray:
    """Finite-difference estimate of the eigenvalues of the located step map
    (``located_step_map``, float64) at ``(theta, dtheta)`` (``step_map_eigenvalues``; the
    batches of ``GaitMap``, so the gait search's compilation is reused). RuntimeError if a
    difference point does not strike."""
    walker = CompassContact() if walker is None else walker
    settings = contact_walker_settings() if settings is None else settings
    return step_map_eigenvalues(GaitMap(walker, settings), (theta, dtheta), **steps)
