"""The three-contact compass walker (thesis §2.3.1, §6.3 Fig. 6.14): its step map against
the ODE walker's, its period-one gait, walking trajectories with their contact modes, and
its one-step basin learned with the Q engine (docs/compass_contact.md).

- ``contact_step_map``: from double-stance states (θ, θ') to the state just after the next
  heel strike, time-stepped (``jaxbasin.systems.compass_contact.dynamics``), vmapped;
- ``ode_step_map``: the same map of the ODE walker (``jaxbasin.systems.compass_walker.gait.step_map``);
- ``map_convergence``: the difference of the two for a series of ``dt`` and its log-log
  slope (first order expected, thesis §2.4.1);
- ``find_contact_gait``: the period-one gait of the time-stepped walker (a fixed point of
  its step map);
- ``simulate_walker``: a walking run as plain arrays, with the contact configuration of
  every step (``contacts`` (n, 3) bool; ``modes``: the bitmask);
- ``contact_walker_setup``: the one-step basin task for ``jaxbasin learn compass-contact``.

Experiments return plain data; ``jaxbasin.systems.compass_contact.plots`` draws it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.grid import Grid
from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import FAIL, GOAL, RUNNING, check_range
from jaxbasin.learn.config import QConfig
from jaxbasin.learn.sampling import SliceSampler
from jaxbasin.problems.problem import BenchPlan, Problem
from jaxbasin.problems.registry import register
from jaxbasin.problems.setup import Setup
from jaxbasin.simulate import timestepping as ts
from jaxbasin.systems.compass_contact.dynamics import (
    CompassContact,
    WalkerState,
    fallen,
    heel_struck,
    lifted_off,
    walker_settings,
    walker_state,
    walker_step,
)
from jaxbasin.systems.compass_walker.dynamics import THESIS_INTERVAL, THESIS_TORQUES, CompassWalker
from jaxbasin.systems.compass_walker.gait import step_map as _ode_step_map
from jaxbasin.systems.compass_walker.grid import THESIS_WALKER_COUNTS, thesis_walker_grid
from jaxbasin.systems.compass_walker.problem import LABELS, slice_reference
from jaxbasin.tasks.contract import GridTask


def walker_outcome(walker: CompassContact | None = None):
    """``outcome(state) -> status`` of a one-step task: FAIL when the hip contact closed (a
    fall), GOAL at a heel strike, FAIL when the stance foot lifted off before (at the strike
    step the old stance foot leaves the ground: that is the step's end, not a lift-off),
    RUNNING otherwise. ``walker`` is unused (the tests read the contacts only)."""

    def outcome(state):
        status = jnp.where(lifted_off(state), FAIL, RUNNING)
        status = jnp.where(heel_struck(state), GOAL, status)
        return jnp.where(fallen(state), FAIL, status).astype(jnp.int32)

    return outcome


# -- the step map ------------------------------------------------------------------------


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
    settings = walker_settings() if settings is None else settings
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
        ``walker_settings()``).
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


def loglog_slope(x, y) -> float:
    """Least-squares slope of ``log y`` against ``log x``."""
    return float(np.polyfit(np.log(np.asarray(x, float)), np.log(np.asarray(y, float)), 1)[0])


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
        settings = walker_settings(dt=dt, iterations=iterations, relaxation=relaxation)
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
    settings = walker_settings() if settings is None else settings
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


# -- walking on ------------------------------------------------------------------------


def simulate_walker(theta: float = 0.2, dtheta: float = -0.2, t_final: float = 12.0, *,
                    walker: CompassContact | None = None,
                    settings: ts.TimeStepSettings | None = None, torque: float = 0.0,
                    dtype: str = "float32", state=None) -> dict:
    """A walking run from a double-stance state, step after step (``walk_step``: the legs
    are relabelled at every strike, so contact 0 is always the stance foot).

    ``state``: ``(q, v)`` (4,) each, a start anywhere (``theta``, ``dtheta`` are then
    ignored; the swing-foot latch is armed if that foot is clear in front, ``walker_state``).

    Returns:
      dict of NumPy arrays: ``t`` (n+1,) τ, ``q``, ``v`` (n+1, 4), ``contacts`` (n+1, 3)
      bool (stance foot, swing foot, hip closed at each step's midpoint; False at t = 0),
      ``modes`` (n+1,) the int32 bitmask, ``strikes`` (n+1,) bool (the step was a heel
      strike, the legs swapped after it), ``status`` (n+1,), ``residual`` (n+1,) the
      contact solver's (0 at t = 0), ``reduced`` (n+1, 4)
      the ODE walker's (θ, φ, θ', φ'), ``hip`` (n+1, 2), ``swing_foot`` (n+1, 2) in the
      slope frame.
    """
    walker = CompassContact() if walker is None else walker
    settings = walker_settings() if settings is None else settings
    check_range("t_final", t_final, 0.0, 1e4, low_open=True)
    n = max(1, int(round(t_final / float(settings.dt))))
    with jax.enable_x64(dtype == "float64"):
        jdt = jnp.float64 if dtype == "float64" else jnp.float32
        if state is None:
            q, v = walker.slice_to_state(jnp.asarray(theta, jdt), jnp.asarray(dtheta, jdt))
        else:
            q, v = (jnp.asarray(np.reshape(a, (4,)), jdt) for a in state)
        u = walker.hip_torque(torque, jdt)

        @jax.jit
        def run(s0):
            def body(s, _):
                nxt, strike = walker_step(walker, settings, s, u)
                return nxt, (nxt.ts, strike)

            return jax.lax.scan(body, s0, None, length=n)

        _, (traj, strikes) = run(walker_state(walker, q, v))
        s0 = ts.initial_state(walker, q, v)
        traj = jax.tree.map(np.asarray, traj)
        s0 = jax.tree.map(np.asarray, s0)
        pts = jax.vmap(walker.points)(jnp.asarray(np.concatenate([s0.q[None], traj.q])))
        red = jax.vmap(walker.reduced)(jnp.asarray(np.concatenate([s0.q[None], traj.q])),
                                       jnp.asarray(np.concatenate([s0.v[None], traj.v])))

    def stack(a, b):
        return np.concatenate([np.asarray(a)[None], np.asarray(b)], axis=0)

    modes = stack(np.int32(0), traj.closed)
    contacts = (modes[:, None] >> np.arange(3)) & 1 == 1
    return {"t": np.arange(n + 1) * float(settings.dt), "q": stack(s0.q, traj.q),
            "v": stack(s0.v, traj.v), "contacts": contacts, "modes": modes,
            "strikes": stack(False, np.asarray(strikes)), "status": stack(s0.status,
                                                                          traj.status),
            "residual": stack(np.zeros((), np.asarray(traj.residual).dtype), traj.residual),
            "reduced": np.asarray(red), "hip": np.asarray(pts[0]),
            "swing_foot": np.asarray(pts[2]), "dt": float(settings.dt)}


# -- learning: the one-step basin on the double-stance slice ---------------------------


@pytree_dataclass
class ContactWalkerTask(GridTask):
    """The three-contact walker as a decision task (docs/tasks.md): ``TimeSteppedTask``'s
    scheme (a decision holds ``controls[a]`` for ``steps`` Moreau steps; ``outcome`` after
    every step; a terminal outcome or ``UNSOLVED`` freezes the state) on ``WalkerState``,
    whose swing-foot latch a plain ``TimeStepState`` cannot carry. Cells over the ODE
    walker's reduced coordinates ``(θ, φ, θ', φ')`` (``CompassContact.reduced``).

    Args:
      system: the ``CompassContact`` walker; settings: the time-stepper's settings;
      controls: (A, 4) generalized forces (``hip_torque`` of each level); grid: cells over
      the reduced coordinates; sampler: ``sample(u) -> (q, v)`` concatenated (8,);
      steps: Moreau steps per decision (static).
    """

    system: CompassContact
    settings: ts.TimeStepSettings
    controls: jax.Array
    grid: Grid
    sampler: Any
    steps: int = static_field(31)
    allowed = None

    @property
    def n_actions(self) -> int:
        return int(jnp.shape(self.controls)[0])

    def at(self, point) -> WalkerState:
        point = jnp.asarray(point, jnp.float32)
        return walker_state(self.system, point[:4], point[4:])

    def start(self, u) -> WalkerState:
        return self.at(self.sampler.sample(u))

    def step(self, state: WalkerState, a) -> WalkerState:
        u = jnp.asarray(self.controls, state.ts.q.dtype)[a]
        outcome = walker_outcome(self.system)

        def body(_, st):
            nxt, _ = walker_step(self.system, self.settings, st, u, swap=False)
            status = jnp.where(nxt.ts.status == RUNNING, outcome(nxt.ts), nxt.ts.status)
            nxt = WalkerState(dataclasses.replace(nxt.ts, status=status.astype(jnp.int32)),
                              nxt.armed)
            return jax.tree.map(lambda n_, o_: jnp.where(st.ts.status == RUNNING, n_, o_),
                                nxt, st)

        return jax.lax.fori_loop(0, self.steps, body, state)

    def status(self, state: WalkerState):
        return state.ts.status

    def cell(self, state: WalkerState):
        return self.grid.cell_index(self.system.reduced(state.ts.q, state.ts.v))


def contact_walker_setup(counts=THESIS_WALKER_COUNTS, torques=THESIS_TORQUES,
                         passive: bool = False, dt: float = 1e-2, iterations: int = 20,
                         relaxation: float = 1.0, batch: int = 4096,
                         episodes: int = 200_000, horizon: int = 12, explore: float = 0.2,
                         points: int = 48, slope: float = 0.009,
                         leg_mass: float = 1e-5) -> Setup:
    """The one-step basin of the three-contact walker (issue 15, learning (a)): a decision
    holds a hip torque for 0.1 s (``THESIS_INTERVAL`` τ, ``round(interval/dt)`` Moreau
    steps); GOAL at a heel strike, FAIL at a fall (hip contact) or lift-off. Cells over the
    ODE walker's reduced coordinates ``(θ, φ, θ', φ')`` of the stance leg on the thesis
    grid (``reduced``), so the table is the ODE walker's. Episodes start uniformly on the
    double-stance slice θ in [0, 1], θ' in [-1.5, 0]. The reference is the ODE walker's
    actuated bound (``walker_actuated_bound``; passive: its simulated passive basin)."""
    walker = CompassContact(slope=slope, leg_mass=leg_mass)
    settings = walker_settings(dt=dt, iterations=iterations, relaxation=relaxation)
    levels = (0.0,) if passive else tuple(torques)
    controls = jnp.stack([walker.hip_torque(t) for t in levels])
    steps = max(1, int(round(THESIS_INTERVAL / dt)))

    def to_point(theta, dtheta):
        q, v = walker.slice_to_state(theta, dtheta)
        return jnp.concatenate([q, v], axis=-1)

    sampler = SliceSampler(jnp.asarray([0.0, -1.5]), jnp.asarray([1.0, 0.0]), to_point)
    task = ContactWalkerTask(walker, settings, controls, thesis_walker_grid(tuple(counts)),
                             sampler, steps=steps)
    theta, dtheta, th, dth, reference, ref_name = slice_reference(
        CompassWalker(slope=slope), points, passive)
    ref_name = "ODE walker's " + ref_name
    qv = to_point(jnp.asarray(th.ravel(), jnp.float32), jnp.asarray(dth.ravel(), jnp.float32))
    cfg = QConfig(batch=min(batch, max(episodes, 1)), horizon=horizon, explore=explore)
    extras = {"slope": slope, "leg_mass": leg_mass, "dt": dt, "iterations": iterations,
              "relaxation": relaxation, "steps_per_decision": steps, "horizon": horizon,
              "passive": passive}
    return Setup("compass-contact", task, cfg, {"theta": theta, "dtheta": dtheta},
                 np.asarray(qv), reference, ref_name, episodes, extras, labels=LABELS)


def _setup(grid=None, passive=False, batch=None, horizon=None, episodes=None) -> Setup:
    kw = {k: v for k, v in (("counts", grid), ("batch", batch), ("horizon", horizon),
                            ("episodes", episodes)) if v is not None}
    return contact_walker_setup(passive=passive, **kw)


def _footprint(counts, passive):
    return 1, 1 if passive else len(THESIS_TORQUES), 48 ** 2, 8 * 8 * 4 + 16


def _bench(batches, devices, repeats, **kw):
    from jaxbasin.problems.bench import bench_walker

    return bench_walker(batches, devices, repeats, name="compass-contact", **kw)


PROBLEM = register(Problem(
    name="compass-contact",
    order=70,
    description="compass walker with three contacts (feet, hip), Moreau time-stepping "
                "(§2.3.1, §6.3 Fig. 6.14)",
    system=CompassContact,
    setup=_setup,
    grid_axes=("theta", "phi", "dtheta", "dphi"),
    default_grid=THESIS_WALKER_COUNTS,
    named_grids={"thesis": THESIS_WALKER_COUNTS},
    variants=("passive",),
    footprint=_footprint,
    labels=LABELS,
    bench=BenchPlan(runner=_bench, batches=(4096,), episodes=4),
))

__all__ = ["run_until_event", "contact_step_map", "ode_step_map", "map_convergence",
           "find_contact_gait", "contact_gait_eigenvalues", "step_map_eigenvalues",
           "simulate_walker", "contact_walker_setup", "walker_outcome"]
