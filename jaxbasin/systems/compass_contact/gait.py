"""The three-contact walker's step map and gait (thesis §2.3.1, docs/compass_contact.md):
the map from double-stance states (θ, θ') to the state just after the next heel strike,
time-stepped and vmapped, against the ODE walker's; its convergence as dt shrinks
(first order expected, thesis §2.4.1); the period-one gait as a fixed point of the map and
finite-difference estimates of its eigenvalues.

Experiments return plain data; ``jaxbasin.systems.compass_contact.plots`` draws it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.numerics import loglog_slope
from jaxbasin.core.system import GOAL, RUNNING, check_range
from jaxbasin.simulate import timestepping as ts
from jaxbasin.systems.compass_walker.dynamics import CompassWalker
from jaxbasin.systems.compass_walker.gait import step_map as _ode_step_map

from .dynamics import CompassContact
from .stepper import (
    WalkerState,
    contact_walker_settings,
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


def find_contact_gait(walker: CompassContact | None = None,
                      settings: ts.TimeStepSettings | None = None, guess=(0.2, -0.2),
                      tol: float = 1e-6, max_iter: int = 25, dtype: str = "float64") -> dict:
    """The period-one gait of the time-stepped walker: a fixed point ``z = P(z)`` of its
    step map on the double-stance slice, found by the averaged fixed-point iteration
    ``z <- (z + P(z)) / 2`` (the passive gait's step-map eigenvalues, -0.19 ± 0.56i, have
    modulus 0.59, so the iteration converges). The time-stepped map is only piecewise
    smooth in ``z``: the strike falls on a step boundary, so ``P`` jumps by O(dt) where the
    strike moves to the next step, and the iteration settles to within about that (the
    ``change`` it reports) rather than to ``tol``; Newton's Jacobian would miss the jumps.

    Returns:
      dict: ``theta``, ``dtheta`` (the fixed point), ``period`` (τ), ``iterations``,
      ``change`` (the last ``|P(z) - z|``), ``history`` (iterations, 2).
    """
    walker = CompassContact() if walker is None else walker
    settings = contact_walker_settings() if settings is None else settings
    z = np.asarray(guess, float)
    history = []
    change = np.inf
    for it in range(1, max_iter + 1):  # noqa: B007 (reported after the loop)
        m = contact_step_map(z[:1], z[1:], walker, settings, dtype=dtype)
        if int(m["status"][0]) != GOAL:
            raise RuntimeError(f"the gait iteration left the basin at {z} "
                               f"(status {int(m['status'][0])})")
        pz = np.array([m["theta"][0], m["dtheta"][0]])
        change = float(np.max(np.abs(pz - z)))
        history.append(pz)
        z = 0.5 * (z + pz)
        if change < tol:
            break
    m = contact_step_map(z[:1], z[1:], walker, settings, dtype=dtype)
    return {"theta": float(z[0]), "dtheta": float(z[1]), "period": float(m["period"][0]),
            "iterations": it, "change": change, "history": np.asarray(history)}


#: Finite-difference steps of ``contact_gait_eigenvalues``: along the map's steep direction
#: and along its flat one (on the slice, rad and rad/τ).
FD_STEEP_STEP = 5e-4


FD_FLAT_STEP = 2e-2


def _central_columns(step, z, directions, steps):
    """Central differences of ``step((θ, θ')) -> (θ, θ')`` along ``directions`` (k, 2):
    the (2, k) matrix of directional derivatives."""
    cols = []
    for d, h in zip(directions, steps, strict=True):
        cols.append((step(z + h * d) - step(z - h * d)) / (2.0 * h))
    return np.column_stack(cols)


def step_map_eigenvalues(step, z, steep_step: float = FD_STEEP_STEP,
                         flat_step: float = FD_FLAT_STEP) -> np.ndarray:
    """Eigenvalues of the Jacobian of a step map ``step(z) -> P(z)`` ((2,) NumPy each) at
    ``z``, by central finite differences (8 evaluations of ``step``).

    The passive gait's Jacobian is nearly of rank one (singular values ~12 and ~0.03 at
    γ = 0.009) and the map curves strongly along its steep direction, while its eigenvalues
    (modulus 0.59) hang on the small singular value. So: a first pass along θ and θ' with
    ``steep_step`` gives the two singular directions; the second differences along the
    steep one with ``steep_step`` (where the change is ~12 × the step, far above the
    time-stepped map's O(dt) jumps) and along the flat one with the larger ``flat_step``
    (where the map is nearly constant and a small step would see only the jumps).
    Measured: on the ODE walker's map (RK4 h = 1e-3) this gives -0.1912 ± 0.5576i against
    the exact -0.1901 ± 0.5576i; on the time-stepped map at dt = 1e-3 the O(dt) jumps
    (~1e-4 rad) leave the estimate uncertain by a few 0.01 (e.g. -0.24 ± 0.58i), so read it
    as an estimate of the modulus and the sign of the real part, not to more digits.
    """
    z = np.asarray(z, float)
    coarse = _central_columns(step, z, np.eye(2), (steep_step, steep_step))
    _, _, vt = np.linalg.svd(coarse)
    basis = vt.T  # columns: steep, flat direction
    along = _central_columns(step, z, basis.T, (steep_step, flat_step))
    return np.linalg.eigvals(along @ np.linalg.inv(basis))


def contact_gait_eigenvalues(theta: float, dtheta: float,
                             walker: CompassContact | None = None,
                             settings: ts.TimeStepSettings | None = None,
                             dtype: str = "float64", **steps) -> np.ndarray:
    """Finite-difference estimate of the time-stepped step map's eigenvalues at
    ``(theta, dtheta)`` (``step_map_eigenvalues``; one start at a time, so the compilation
    of ``find_contact_gait``'s single-start map is reused). RuntimeError if a difference
    point does not strike."""

    def step(z):
        m = contact_step_map(z[:1], z[1:], walker, settings, dtype=dtype)
        if int(m["status"][0]) != GOAL:
            raise RuntimeError(f"a finite-difference point {z} of the step map does not "
                               f"strike (status {int(m['status'][0])})")
        return np.array([m["theta"][0], m["dtheta"][0]])

    return step_map_eigenvalues(step, (theta, dtheta), **steps)
