"""Fixed-step RK4 for hybrid systems, with events located inside the step
(docs/hybrid_systems.md; thesis §2.1, §2.4).

One integrator serves every continuous system. Per step of size ``h``:

1. a classical RK4 step ``x0 -> x1`` in the current mode (``k1 = f(x0)`` is carried over from
   the previous step, so a step costs four vector-field evaluations);
2. every guard ``g`` is modelled on the step by the cubic Hermite polynomial through
   ``g(x0), dg/dt(x0), g(x1), dg/dt(x1)`` (``dg/dt = ∇g·f`` by ``jax.jvp``). Its first
   downward zero in ``[0, h]`` is the event candidate. Because the cubic also sees a dip
   *between* two positive end values, an event whose guard goes negative and back inside one
   step (the compass walker's short heel-strike dips near the basin edge, docs/systems.md) is not
   missed, unlike a sign test on the end values;
3. the crossing is located: the step is re-integrated from ``x0`` to the cubic's root with
   one RK4 step of that size, and one Newton correction on the guard along the flow removes
   the interpolation error. The event state is then as accurate as an RK4 step (local error
   O(h^5)), so the event time converges at RK4's own order rather than like ``h`` (measured
   log-log slope ~4 in ``tests/test_hybrid.py``);
4. the reset is applied at the event; a non-terminal event (a bounce) continues the remaining
   part of the step in the new mode, looking for further events, at most ``max_events``
   times per step. Exceeding that bound (a Zeno accumulation) stops the trajectory with
   status ``ZENO`` instead of hanging.

Enabling conditions (``guard_enabled``: the walker's heel strike needs the swing foot in
front) are tested *at the crossing*, on the step's Hermite-interpolated state there (the
learners' steps estimate the crossing cheaply, ``_crossing_estimate``), never at the step's
ends: a crossing whose conditions fail there is not an event and
integration continues through it. Before a reset is applied, the located event state is
tested against the terminal sets: a trajectory that entered one earlier in the step (the
walker's stance foot lifting off just before a heel strike) ends there, it does not jump.

Events a system declares always terminal (``terminal_events``, e.g. a heel strike that ends
a learning episode) are not *located* inside the vmapped substep loop: the trajectory is
frozen at the start of the step and the step's crossing is stored (``Crossing``); the
accurate location (an RK4 re-integration and a Newton correction) runs once at the end of
the decision. Under ``vmap`` a ``lax.cond`` becomes a ``select`` that runs both branches for
every episode, so this keeps the rare work from being paid by all at every step. The step's
test (step-end vector field, crossing, terminal sets) is compiled apart from the step's
outputs (``jaxbasin.core.fusion.apart``): fused into each of them, XLA computed it four times.

All functions are pure and work under ``jit`` and ``vmap``. Times are in the system's time
unit (normalized time τ for the compass walker).
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from jaxbasin.core.fusion import apart
from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import RUNNING, ZENO
from jaxbasin.simulate.events import (
    PENDING,
    downward_bracket,
    first_downward_root,
    hermite_coefficients,
    hermite_slope,
    hermite_state,
    hermite_value,
    root_in_bracket,
)

LOCATE_METHODS = ("rk4", "off")


@pytree_dataclass
class SimState:
    """State of one trajectory.

    x: (n,) continuous state; mode: () int32 discrete mode; status: () int32 (RUNNING, GOAL,
    FAIL, ZENO, HALT: ``jaxbasin.core.system``); t: () time since the start; events: () int32
    number of events applied.
    """

    x: jax.Array
    mode: jax.Array
    status: jax.Array
    t: jax.Array
    events: jax.Array


def initial_state(x, mode=0) -> SimState:
    """A running ``SimState`` at time 0 from a state vector ``x`` (shape ``(n,)``)."""
    x = jnp.asarray(x)
    if not jnp.issubdtype(x.dtype, jnp.floating):
        x = x.astype(jnp.float32)
    if not isinstance(x, jax.core.Tracer) and not bool(jnp.all(jnp.isfinite(x))):
        raise ValueError(f"initial state x must be finite, got {x}")
    return SimState(
        x=x,
        mode=jnp.asarray(mode, jnp.int32),
        status=jnp.asarray(RUNNING, jnp.int32),
        t=jnp.zeros((), x.dtype),
        events=jnp.zeros((), jnp.int32),
    )


@pytree_dataclass
class IntegratorSettings:
    """How to integrate: ``locate`` is 'rk4' (in-step location) or 'off' (events applied at
    the end of the step in which they are detected, for contrast only); ``max_events`` bounds
    the events per step (Zeno guard); ``root_iterations``: Newton steps on the guard's cubic
    before the location's own Newton correction on the re-integrated trajectory. From the
    quadratic-model start of ``root_in_bracket``, 2 leave the cubic's root well below the
    RK4 error. Systems with non-terminal events pay them in every vmapped step; systems
    whose events are all terminal once per ``integrate`` call."""

    locate: str = static_field("rk4")
    max_events: int = static_field(8)
    root_iterations: int = static_field(2)

    def __post_init__(self):
        if self.locate not in LOCATE_METHODS:
            raise ValueError(f"locate must be one of {LOCATE_METHODS}, got {self.locate!r}")
        if not isinstance(self.max_events, int) or self.max_events < 1:
            raise ValueError(f"max_events must be a positive integer, got {self.max_events!r}")


def rk4_step(f: Callable, x, h, k1=None):
    """One classical RK4 step of size ``h`` for ``x' = f(x)``; ``k1 = f(x)`` may be given."""
    k1 = f(x) if k1 is None else k1
    k2 = f(x + (0.5 * h) * k1)
    k3 = f(x + (0.5 * h) * k2)
    k4 = f(x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def contact_guards(system, k: int) -> tuple[bool, ...]:
    """Per guard, whether it is a *contact* (``system.contact_guards``; default all True): a
    state exactly on a contact guard and moving inward (g = 0, dg/dt < 0 at a step's start)
    is an event at once — a ball at x = 0 with x' < 0 bounces rather than falling through
    the floor. A guard that only marks a crossing (the multi-surface ball's apex, where its
    decisions are taken and its flights start) is not crossed by a state that starts on it."""
    flags = tuple(bool(f) for f in getattr(system, "contact_guards", (True,) * k))
    if len(flags) != k:
        raise ValueError(f"contact_guards must have one flag per guard ({k}), got {flags}")
    return flags


@pytree_dataclass
class Crossing:
    """The guards of one step, enough to locate its first event later: values ``g0``, ``g1``
    and time derivatives ``d0``, ``d1`` at both ends (k,), ``hit`` (k,) bool (the guard
    crosses downwards on the step and its enabling conditions hold at the crossing), the
    step size ``h`` and, static, which guards are contacts (``contact_guards``)."""

    g0: jax.Array
    d0: jax.Array
    g1: jax.Array
    d1: jax.Array
    hit: jax.Array
    h: jax.Array
    contacts: tuple[bool, ...] = static_field(())


def _crossing(system, mode, x0, f0, x1, f1, h, iterations: int) -> Crossing:
    """The guards over a step ``x0 -> x1`` (``f`` the vector field at both ends).

    Each guard's first downward zero on the step is found on its Hermite cubic (values and
    time derivatives at both ends, by ``jax.jvp``; ``iterations`` Newton steps from the
    quadratic-model start), and the guard's enabling conditions are tested *at that
    crossing*, on the Hermite-interpolated state (``hermite_state``): a crossing whose
    conditions fail there is no event, and integration goes on through it (the compass
    walker's scuffing crossing at mid-stance). Testing them at the step's ends instead lost
    heel strikes under strong hip torque, where θ or φ changes sign inside the strike's step
    (issue 10). With ``iterations = 0`` the crossing is estimated cheaply
    (``_crossing_estimate``), as the learners' decisions do every step; the event is then
    located accurately once (``_first_event``, ``locate_event``). Only the first downward
    zero of each guard in a step is considered: a guard that crosses downwards twice inside
    one step is beyond the step's resolution."""

    def guards(x):
        return system.guards(x, mode)

    g0, d0 = jax.jvp(guards, (x0,), (f0,))
    g1, d1 = jax.jvp(guards, (x1,), (f1,))
    h = jnp.asarray(h, x0.dtype)
    contacts = contact_guards(system, g0.shape[0])
    hits = []
    for i in range(g0.shape[0]):
        c = hermite_coefficients(g0[i], d0[i], g1[i], d1[i], h)
        found, lo, hi = downward_bracket(*c, on_guard=contacts[i])
        if iterations > 0:
            s = root_in_bracket(*c, lo, hi, iterations)
        else:
            s = _crossing_estimate(c, g0[i], g1[i])
        enabled = system.guard_enabled(hermite_state(x0, f0, x1, f1, h, s), mode)[i]
        hits.append(found & enabled)
    return Crossing(g0, d0, g1, d1, jnp.stack(hits), h, contacts)


def _crossing_estimate(c, g0, g1):
    """Where a guard crosses on a step, for testing its enabling conditions: the linear
    interpolation of the end values refined by one Newton step on the Hermite cubic ``c``
    (error O(h^4) of the step for a guard that ends the step below zero). For a dip inside
    the step (both ends positive) Newton starts from mid-step, so the estimate lies within
    the dip. Four times cheaper than the bracketed root (``root_in_bracket``): with it the
    vmapped compass-walker decision was 1.4x slower than with tests at the step's ends,
    with this 1.1x (issue 10, ``benchmarks/RESULTS.md``)."""
    denom = jnp.where(g0 - g1 == 0, 1.0, g0 - g1)
    s = jnp.where(g1 < 0, g0 / denom, 0.5)
    slope = hermite_slope(*c, s)
    return jnp.clip(s - hermite_value(*c, s) / jnp.where(slope == 0, 1.0, slope), 0.0, 1.0)


def _first_event(c: Crossing, iterations: int):
    """First event on a step: (found, event index, fraction s of the step), its root found
    with ``iterations`` Newton steps. Guards are handled one by one (k is small and static),
    with scalar arithmetic."""
    best_found = jnp.asarray(False)
    best_event = jnp.asarray(0, jnp.int32)
    best_s = jnp.asarray(jnp.inf, c.g0.dtype)
    for i in range(c.g0.shape[0]):
        _, s = first_downward_root(c.g0[i], c.d0[i], c.g1[i], c.d1[i], c.h, iterations,
                                   on_guard=c.contacts[i])
        ok = c.hit[i] & (s < best_s)
        best_found = best_found | ok
        best_event = jnp.where(ok, i, best_event)
        best_s = jnp.where(ok, s, best_s)
    return best_found, best_event, jnp.where(best_found, best_s, 0.0)


def locate_event(system, mode, u, x0, f0, event, tau, settings: IntegratorSettings):
    """State and time at an event found at ``tau`` after ``x0``: RK4 re-integration of the
    partial step, then one Newton correction of the guard along the flow. Returns (xe, tau)."""
    return _locate(system, mode, u, x0, f0, event, tau, settings)[:2]


def _locate(system, mode, u, x0, f0, event, tau, settings: IntegratorSettings):
    """``locate_event`` plus the terminal status of the re-integrated state before the
    Newton correction, whose vector field (and so the walker's cos(θ - γ)) is already
    computed there: the terminal sets are resolved at the step's scale, and the correction
    moves the state by O(h^5)."""

    def f(x):
        return system.vector_field(x, u, mode)

    if settings.locate == "off":
        return x0, tau, system.terminal(x0, mode)
    xe = rk4_step(f, x0, tau, k1=f0)
    fe = f(xe)
    ge, de = jax.jvp(lambda x: system.guards(x, mode)[event], (xe,), (fe,))
    dt = -ge / jnp.where(de == 0, 1.0, de)
    dt = jnp.where(jnp.isfinite(dt), dt, 0.0)
    return xe + dt * fe, tau + dt, system.terminal(xe, mode)


def reset_unless_terminal(system, xe, mode, event, before=None):
    """The jump at an event located at ``xe``: the system's reset, unless ``xe`` already lies
    in a terminal set, which the trajectory then reached first (it was outside at the step's
    start). The compass walker's stance foot that lifts off just before a heel strike has a
    negative normal force at the strike: that trajectory fails, it does not step (issue 10).
    Returns (x, mode, status) with int32 mode and status."""
    x_plus, mode_plus, status_plus = system.reset(xe, mode, event)
    if before is None:
        before = system.terminal(xe, mode)
    before = jnp.asarray(before, jnp.int32)
    first = before != RUNNING
    return (jnp.where(first, xe, x_plus),
            jnp.where(first, mode, jnp.asarray(mode_plus, jnp.int32)).astype(jnp.int32),
            jnp.where(first, before, jnp.asarray(status_plus, jnp.int32)))


def _freeze_where(defer, state: SimState, f0, out_state: SimState, out_f):
    """Where ``defer``: the state frozen at the step's start with status ``PENDING`` (its
    terminal event is located once, in ``_finalize``) and its vector field ``f0``; else
    (``out_state``, ``out_f``)."""
    frozen = SimState(state.x, state.mode, jnp.asarray(PENDING, jnp.int32), state.t,
                      state.events)
    out_state = jax.tree.map(lambda a, b: jnp.where(defer, a, b), frozen, out_state)
    return out_state, jnp.where(defer, f0, out_f)


def _segment(system, state: SimState, f0, u, r, settings: IntegratorSettings, pred):
    """For systems with non-terminal events: integrate the remaining ``r`` of a step from
    ``state`` with one RK4 step, find its first event, and apply it if non-terminal (then the
    caller continues the rest of the step) or defer it if terminal. The detection and the
    jump are each compiled apart (``jaxbasin.core.fusion.apart``, on the unbatched runtime
    predicate ``pred``) from the outputs that select between them.

    Returns (state, f at the new state, time still to integrate in this step, pending
    (event index or -1, tau))."""
    mode = state.mode

    def f(x):
        return system.vector_field(x, u, mode)

    def detect(x0, f0, r):
        x1 = rk4_step(f, x0, r, k1=f0)
        f1 = f(x1)
        iterations = settings.root_iterations
        found, event, s = _first_event(_crossing(system, mode, x0, f0, x1, f1, r, iterations),
                                       iterations)
        return x1, system.terminal(x1, mode), f1, found, event, s

    x1, end_status, f1, has_event, event, s = apart(pred, detect, state.x, f0, r)
    tau = s * r
    if settings.locate == "off":  # contrast: act as if the event happened at the step's end
        tau = r
    terminal_kind = jnp.asarray(system.terminal_events)[event]

    # No event: accept the step and test the terminal sets at its end.
    out_state = SimState(x1, mode, end_status, state.t + r, state.events)
    out_f, remaining = f1, jnp.zeros_like(r)

    # A terminal event: freeze at the start of the segment, locate at the decision's end.
    defer = has_event & terminal_kind
    out_state, out_f = _freeze_where(defer, state, f0, out_state, out_f)
    pending = (jnp.where(defer, event, -1), jnp.where(defer, tau, 0.0))

    # A non-terminal event: locate it, apply the reset, continue the rest of the step.
    apply = has_event & ~terminal_kind
    def jump(x0, f0, x1, event, tau):
        xe, tau_e = locate_event(system, mode, u, x0, f0, event, tau, settings)
        if settings.locate == "off":
            xe = x1
        x_plus, mode_plus, status_plus = reset_unless_terminal(system, xe, mode, event)
        return (x_plus, mode_plus, status_plus, system.vector_field(x_plus, u, mode_plus),
                tau_e)

    x_plus, mode_plus, status_plus, f_plus, tau_e = apart(pred, jump, state.x, f0, x1, event,
                                                           tau)
    jumped = SimState(x_plus, mode_plus, status_plus, state.t + tau_e, state.events + 1)
    out_state = jax.tree.map(lambda a, b: jnp.where(apply, a, b), jumped, out_state)
    out_f = jnp.where(apply, f_plus, out_f)
    remaining = jnp.where(apply, jnp.maximum(r - tau_e, 0.0), remaining)
    return out_state, out_f, remaining, pending


def _terminal_step(system, state: SimState, f0, u, h, settings: IntegratorSettings):
    """One step for systems whose events all end the trajectory (or that have none).

    The step's guards are tested for an enabled crossing (``_crossing`` with the cheap
    crossing estimate): on an event the state is frozen at the step's start and the step's
    ``Crossing`` is returned, for ``_finalize`` to locate the event once per decision (RK4
    re-integration and a Newton correction, the expensive part).

    Returns (state, f at the new state, the step's crossing or None without guards)."""
    mode = state.mode

    def f(x):
        return system.vector_field(x, u, mode)

    x1 = rk4_step(f, state.x, h, k1=f0)
    if not system.terminal_events:  # no guards: a plain RK4 step
        f1 = f(x1)
        return SimState(x1, mode, system.terminal(x1, mode), state.t + h, state.events), f1, None

    def tests(x0, f0, x1, f1):
        return system.terminal(x1, mode), _crossing(system, mode, x0, f0, x1, f1, h, 0)

    # The step-end vector field is compiled apart from the tests too: inside them XLA
    # computed it twice, once for this output and once for the crossing's Hermite state.
    f1 = apart(h > 0, f, x1)
    end_status, crossing = apart(h > 0, tests, state.x, f0, x1, f1)
    out_state = SimState(x1, mode, end_status, state.t + h, state.events)
    out_state, out_f = _freeze_where(jnp.any(crossing.hit), state, f0, out_state, f1)
    return out_state, out_f, crossing


def _no_pending(system, x):
    """The pending-event record of a step without a deferred event (see ``hybrid_step``)."""
    if all(system.terminal_events):
        if not system.terminal_events:
            return None
        k = len(system.terminal_events)
        zeros = jnp.zeros((k,), x.dtype)
        return Crossing(zeros, zeros, zeros, zeros, jnp.zeros((k,), bool),
                        jnp.zeros((), x.dtype), contact_guards(system, k))
    return jnp.asarray(-1, jnp.int32), jnp.zeros((), x.dtype)


def hybrid_step(system, state: SimState, f0, u, h, settings: IntegratorSettings):
    """One fixed step of size ``h`` with events located inside it.

    Returns (state, f at the new state, pending): where the state's status is ``PENDING``,
    ``pending`` tells ``_finalize`` where its terminal event lies — the step's ``Crossing``
    for systems whose events are all terminal, (event index, tau after the frozen state)
    for the others. A state whose status is not RUNNING is returned unchanged."""
    alive = state.status == RUNNING
    if all(system.terminal_events):
        new, f_new, pending = _terminal_step(system, state, f0, u, h, settings)
    else:
        def cond(c):
            st, _, rem, _, n = c
            return (rem > 0) & (st.status == RUNNING) & (n <= settings.max_events)

        def body(c):
            st, fx, rem, _, n = c
            st, fx, rem, pend = _segment(system, st, fx, u, rem, settings, h > 0)
            return st, fx, rem, pend, n + 1

        init = (state, f0, jnp.asarray(h, state.t.dtype), _no_pending(system, state.x),
                jnp.asarray(0, jnp.int32))
        new, f_new, rem, pending, n = jax.lax.while_loop(cond, body, init)
        zeno = (rem > 0) & (new.status == RUNNING) & (n > settings.max_events)
        new = SimState(new.x, new.mode, jnp.where(zeno, ZENO, new.status), new.t, new.events)
    keep = lambda a, b: jnp.where(alive, a, b)  # noqa: E731
    new = jax.tree.map(keep, new, state)
    return new, keep(f_new, f0), pending


def _check_start(system, state: SimState) -> SimState:
    """Test the terminal sets on the starting state too: a trajectory that starts inside one
    (e.g. a walker whose stance foot unloads at once) must not escape it within the first
    step, as a check at step ends alone would let it."""
    status = jnp.where(state.status == RUNNING, system.terminal(state.x, state.mode),
                       state.status).astype(jnp.int32)
    return SimState(state.x, state.mode, status, state.t, state.events)


def _pending_root(pending, settings):
    """(event index, tau after the frozen state) of a deferred terminal event."""
    if isinstance(pending, Crossing):
        _, event, s = _first_event(pending, settings.root_iterations)
        return event, pending.h if settings.locate == "off" else s * pending.h
    return pending


def _finalize(system, state: SimState, f0, u, root, settings):
    """Locate and apply a deferred terminal event at ``root`` = (event index, tau) (once per
    call of ``integrate``); ``f0`` is the vector field at the (frozen) state."""
    if not any(system.terminal_events):
        return state
    event, tau = root
    is_pending = state.status == PENDING
    event = jnp.maximum(event, 0)
    if settings.locate == "off":
        f = lambda x: system.vector_field(x, u, state.mode)  # noqa: E731
        xe = rk4_step(f, state.x, tau, k1=f0)
        before = None
    else:
        xe, tau, before = _locate(system, state.mode, u, state.x, f0, event, tau, settings)
    x_plus, mode_plus, status_plus = reset_unless_terminal(system, xe, state.mode, event,
                                                           before)
    done = SimState(x_plus, mode_plus, status_plus, state.t + tau, state.events + 1)
    return jax.tree.map(lambda a, b: jnp.where(is_pending, a, b), done, state)


def integrate(system, state: SimState, u, duration, steps: int,
              settings: IntegratorSettings | None = None) -> SimState:
    """Integrate ``state`` for ``duration`` with ``steps`` fixed RK4 steps under control ``u``.

    Stops early (state frozen) when a terminal set or terminal event is reached. Works under
    ``jit``/``vmap``; ``steps`` is static. Example::

        ball = BouncingBall(restitution=0.9)
        s = integrate(ball, initial_state([1.0, 0.0]), 0.0, 2.0, 200)
    """
    settings = settings or IntegratorSettings()
    state = _check_start(system, state)
    u = jnp.asarray(u, state.x.dtype)
    h = jnp.asarray(duration, state.x.dtype) / steps
    f0 = system.vector_field(state.x, u, state.mode)

    def body(i, c):
        st, fx, pending, root = c
        st2, fx2, pending2 = hybrid_step(system, st, fx, u, h, settings)
        fresh = st.status == RUNNING  # the step that froze a state keeps its record
        pending = jax.tree.map(lambda a, b: jnp.where(fresh, a, b), pending2, pending)
        if isinstance(pending, Crossing):
            # The root is found in the last step, in a branch on the unbatched loop index
            # (it stays a branch under vmap). Computed after the loop instead, XLA fused the
            # root's Newton chain into every use in the location and the vmapped decision
            # became 3x slower (measured 36 vs 11 ms at B = 65536).
            root = jax.lax.cond(i == steps - 1, lambda p, r: _pending_root(p, settings),
                                lambda p, r: r, pending, root)
        return st2, fx2, pending, root

    pending0 = _no_pending(system, state.x)
    root0 = (jnp.asarray(0, jnp.int32), jnp.zeros((), state.x.dtype))
    st, fx, pending, root = jax.lax.fori_loop(0, steps, body, (state, f0, pending0, root0))
    if not isinstance(pending, Crossing):
        root = _pending_root(pending, settings)
    return _finalize(system, st, fx, u, root, settings)


def integrate_until_stop(system, state: SimState, u, h, max_steps: int,
                         settings: IntegratorSettings | None = None) -> SimState:
    """Step with size ``h`` until the status leaves RUNNING or ``max_steps`` steps were taken
    (then the state is returned RUNNING at time ``max_steps * h``). For references and gait
    analysis; forward-mode differentiable (``jax.jacfwd``)."""
    settings = settings or IntegratorSettings()
    state = _check_start(system, state)
    u = jnp.asarray(u, state.x.dtype)
    h = jnp.asarray(h, state.x.dtype)

    def cond(c):
        st, _, _, n = c
        return (st.status == RUNNING) & (n < max_steps)

    def body(c):
        st, fx, _, n = c
        st, fx, pending = hybrid_step(system, st, fx, u, h, settings)
        return st, fx, pending, n + 1

    f0 = system.vector_field(state.x, u, state.mode)
    init = (state, f0, _no_pending(system, state.x), jnp.asarray(0, jnp.int32))
    st, fx, pending, _ = jax.lax.while_loop(cond, body, init)
    return _finalize(system, st, fx, u, _pending_root(pending, settings), settings)
