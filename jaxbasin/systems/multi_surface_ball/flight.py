"""The ball's flight from one apex to the next (thesis §6.2.2): restitution laws, the
hybrid integrator's event-located RK4 over the ball's surfaces (``flight``) and a ballistic
RK4 that takes the integrator's event steps only where an event may lie (``apex_flight``,
equal to ``flight`` to float32 rounding), with the step budget a flight needs."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from jaxbasin.core.fusion import apart
from jaxbasin.core.system import FAIL, HALT, RUNNING, ZENO
from jaxbasin.simulate.hybrid import IntegratorSettings, initial_state, integrate_until_stop

from .dynamics import MultiSurfaceBall

LAWS = ("velocity", "height")


def height_ratio(eps: float, law: str) -> float:
    """Apex-height factor of one bounce: ε² (velocity law) or ε (height law)."""
    if law not in LAWS:
        raise ValueError(f"restitution_law must be one of {LAWS}, got {law!r}")
    return eps * eps if law == "velocity" else eps


def effective_ball(restitutions, levels, law: str, gravity: float = 9.81) -> MultiSurfaceBall:
    """The ball the integrator runs: restitutions ε (velocity law) or sqrt(ε) (height law)."""
    height_ratio(1.0, law)
    eps = tuple(float(e) for e in restitutions)
    if law == "height":
        eps = tuple(math.sqrt(e) for e in eps)
    return MultiSurfaceBall(restitutions=eps, levels=tuple(float(v) for v in levels),
                            gravity=gravity)


def flight(ball: MultiSurfaceBall, x, surface, dt, max_steps: int):
    """Next apex height from state ``x = (x, x')`` over ``surface`` (0-based), by the hybrid
    integrator (``integrate_until_stop``); +inf if no apex was reached within ``max_steps``
    steps of ``dt``. The reference of ``apex_flight``, which computes the same by the same
    method, faster."""
    st = integrate_until_stop(ball, initial_state(jnp.asarray(x), mode=surface), 0.0, dt,
                              max_steps)
    return jnp.where(st.status == HALT, st.x[0], jnp.inf)


@jax.jit
def flight_batch(ball: MultiSurfaceBall, x, surface, dt, max_steps):
    """``flight`` vmapped over states (P, 2) and surfaces (P,) (``dt`` and ``max_steps``
    are traced: one compilation per ball)."""
    return jax.vmap(lambda p, s: flight(ball, p, s, dt, max_steps))(x, surface)


def _ballistic_rk4(x, v, h, ng):
    """``hybrid.rk4_step`` on x'' = -g (``ng`` = -g) with k1 = (v, -g), component by
    component, in its operation order."""
    half = 0.5 * h
    k2 = v + half * ng
    k3 = v + half * ng
    k4 = v + h * ng
    sixth = h / 6.0
    return x + sixth * (v + 2.0 * (k2 + k3) + k4), v + sixth * (ng + 2.0 * (ng + ng) + ng)


def _may_cross(g0, d0, g1, d1, h, contact: bool):
    """False only where ``hybrid.downward_bracket`` finds no crossing of a guard over a step
    (values g, time derivatives d at both ends, step h): a superset of the integrator's
    detection, from bounds on its Hermite cubic p(s) = L(s) + s(1-s)((1-s) a + s b) (L the
    chord, a = h d0 - Δ, b = Δ - h d1, Δ = g1 - g0), so min(g0, g1) + min(a, b, 0)/4 <= p <=
    max(g0, g1) + max(a, b, 0)/4, widened by 1e-5 of the cubic's scale (its float32 rounding
    is below 4e-6). A crossing needs a value > 0 followed by one <= 0 (or, on a contact, a
    start on the guard). Where |c2| + |c3| <= |c1| / 2 the computed cubic has the sign of c1
    beyond s = 0 exactly, so it cannot cross when rising from >= 0, nor when falling from
    < 0 (or from 0, on a guard that is not a contact)."""
    c0, c1, c2, c3 = _hermite(g0, d0, g1, d1, h)
    hd1 = h * d1
    delta = g1 - g0
    a, b = c1 - delta, delta - hd1
    err = 1e-5 * (jnp.abs(g0) + jnp.abs(g1) + jnp.abs(c1) + jnp.abs(hd1))
    lower = jnp.minimum(g0, g1) + 0.25 * jnp.minimum(jnp.minimum(a, b), 0.0)
    upper = jnp.maximum(g0, g1) + 0.25 * jnp.maximum(jnp.maximum(a, b), 0.0)
    mono = jnp.abs(c2) + jnp.abs(c3) <= 0.5 * jnp.abs(c1)
    falling_out = (c0 < 0) if contact else (c0 <= 0)
    never = mono & (((c1 > 0) & (c0 >= 0)) | ((c1 < 0) & falling_out))
    return (lower <= err) & (upper > -err) & ~never


def _hermite(g0, d0, g1, d1, h):
    from jaxbasin.simulate.hybrid import hermite_coefficients

    return hermite_coefficients(g0, d0, g1, d1, h)


def _locate_ballistic(x0, v0, tau, ng, event: int):
    """``hybrid.locate_event`` for guard ``event`` (0: x, the impact; 1: x', the apex): an
    RK4 step to ``tau``, then one Newton correction of the guard along the flow."""
    xe, ve = _ballistic_rk4(x0, v0, tau, ng)
    ge, de = (xe, ve) if event == 0 else (ve, ng)
    dt = -ge / jnp.where(de == 0, 1.0, de)
    dt = jnp.where(jnp.isfinite(dt), dt, 0.0)
    return xe + dt * ve, ve + dt * ng, tau + dt


def _event_segment(x, v, r, eps, ng, h, settings: IntegratorSettings):
    """One segment of ``hybrid.hybrid_step`` (its ``_segment``) for the multi-surface ball
    at (x, x') = (x, v) over a surface of restitution ``eps``, with ``r`` of the step left:
    an RK4 step over ``r``, the first event of both guards (Hermite bracket and Newton root,
    as ``hybrid._first_event``), then the impact located and reset (x'+ = -ε x'-, FAIL if
    not upwards; the rest of the step is left to the next segment) or the apex (terminal)
    deferred. Returns (x, v, status, time left in the step, tau of a deferred apex)."""
    from jaxbasin.simulate.hybrid import PENDING, downward_bracket, first_downward_root

    iterations = settings.root_iterations

    def detect(x0, v0, r):
        x1, v1 = _ballistic_rk4(x0, v0, r, ng)
        found = jnp.asarray(False)
        event = jnp.asarray(0, jnp.int32)
        best = jnp.full_like(x0, jnp.inf)
        for i, (g0, d0, g1, d1, contact) in enumerate(((x0, v0, x1, v1, True),
                                                       (v0, ng, v1, ng, False))):
            hit, _, _ = downward_bracket(*_hermite(g0, d0, g1, d1, r), on_guard=contact)
            _, s = first_downward_root(g0, d0, g1, d1, r, iterations, on_guard=contact)
            ok = hit & (s < best)
            found = found | ok
            event = jnp.where(ok, i, event)
            best = jnp.where(ok, s, best)
        return x1, v1, found, event, jnp.where(found, best, 0.0) * r

    x1, v1, found, event, tau = apart(h > 0, detect, x, v, r)
    _, ve, tau_e = apart(h > 0, lambda *a: _locate_ballistic(*a, 0), x, v, tau, ng)
    defer = found & (event == 1)
    bounce = found & (event == 0)
    vp = -eps * ve
    x_new = jnp.where(bounce, jnp.zeros_like(x), jnp.where(defer, x, x1))
    v_new = jnp.where(bounce, vp, jnp.where(defer, v, v1))
    status = jnp.where(bounce, jnp.where(vp <= 0, FAIL, RUNNING),
                       jnp.where(defer, PENDING, RUNNING)).astype(jnp.int32)
    rem = jnp.where(bounce, jnp.maximum(r - tau_e, 0.0), jnp.zeros_like(r))
    return x_new, v_new, status, rem, jnp.where(defer, tau, 0.0)


def apex_flight(ball: MultiSurfaceBall, x, v, surface, dt, max_steps: int,
                settings: IntegratorSettings | None = None):
    """Next apex height of the ball at height ``x``, velocity ``v`` over ``surface``
    (0-based), by the hybrid integrator's event-located RK4 with step ``dt`` (as ``flight``,
    to float32 rounding); +inf if no apex came within ``max_steps`` steps (or the ball
    stuck). One ball, scalars (vmap it); the rounds are described above ``_ballistic_rk4``.

    The carry holds the time ``r`` left in the current step (``dt``, or what a bounce left
    of it: the integrator's next segment, taken by the next plain or event segment
    without counting a new step), the segments taken in the step (its Zeno bound) and the
    steps taken."""
    from jaxbasin.simulate.hybrid import PENDING

    settings = settings or IntegratorSettings()
    x = jnp.asarray(x, jnp.float32)
    v = jnp.asarray(v, x.dtype)
    ng = -jnp.asarray(ball.gravity, x.dtype)
    eps = jnp.asarray(ball.restitutions, x.dtype)[surface]
    h = jnp.asarray(dt, x.dtype)
    zero = jnp.asarray(0, jnp.int32)

    def trial(x, v, r):
        x1, v1 = _ballistic_rk4(x, v, r, ng)
        flag = _may_cross(x, v, x1, v1, r, True) | _may_cross(v, ng, v1, ng, r, False)
        return x1, v1, flag

    def may_go(status, n, seg):  # a new step, or the next segment of this one
        return (status == RUNNING) & jnp.where(seg == 0, n < max_steps,
                                               seg <= settings.max_events)

    def plain_cond(c):
        _, _, r, status, n, seg, flag, _ = c
        return may_go(status, n, seg) & ~flag

    def plain(c):  # an RK4 step (or the rest of one) that no guard can cross
        x, v, r, status, n, seg, _, tau = c
        x1, v1, flag = apart(h > 0, trial, x, v, r)
        go = ~flag
        return (jnp.where(go, x1, x), jnp.where(go, v1, v), jnp.where(go, h, r), status,
                n + (go & (seg == 0)).astype(jnp.int32), jnp.where(go, 0, seg), flag, tau)

    def event_cond(c):
        _, _, _, status, n, seg, flag, _ = c
        return may_go(status, n, seg) & flag

    def event(c):  # the integrator's segment, while the next one may hold an event
        x, v, r, _, n, seg, _, _ = c
        x, v, status, rem, tau = _event_segment(x, v, r, eps, ng, h, settings)
        n = n + (seg == 0).astype(jnp.int32)
        more = rem > 0
        zeno = more & (status == RUNNING) & (seg + 1 > settings.max_events)
        status = jnp.where(zeno, ZENO, status).astype(jnp.int32)
        r, seg = jnp.where(more, rem, h), jnp.where(more, seg + 1, 0)
        _, _, flag = apart(h > 0, trial, x, v, r)
        return x, v, r, status, n, seg, flag, tau

    def round_cond(c):
        _, _, _, status, n, seg, _, _ = c
        return may_go(status, n, seg)

    def one_round(c):
        c = jax.lax.while_loop(plain_cond, plain, c)
        return jax.lax.while_loop(event_cond, event, c)

    init = (x, v, h, jnp.asarray(RUNNING, jnp.int32), zero, zero, jnp.asarray(False),
            jnp.zeros_like(x))
    x, v, _, status, _, _, _, tau = jax.lax.while_loop(round_cond, one_round, init)
    apex, _, _ = _locate_ballistic(x, v, tau, ng, 1)
    return jnp.where(status == PENDING, apex, jnp.inf)


@jax.jit
def apex_flight_batch(ball: MultiSurfaceBall, x, surface, dt, max_steps):
    """``apex_flight`` vmapped over states (P, 2) and surfaces (P,) (``flight_batch``'s
    signature)."""
    return jax.vmap(lambda p, s: apex_flight(ball, p[0], p[1], s, dt, max_steps))(x, surface)


def max_flight_steps(ball: MultiSurfaceBall, h_max: float, dt: float, dx_max: float = 0.0):
    """Steps that cover a fall from h_max (at speed up to dx_max) and the rise after the
    bounce on the bounciest surface, with a margin of 4 steps."""
    g = ball.gravity
    v = math.sqrt(dx_max ** 2 + 2 * g * h_max)
    t = (dx_max + v) / g + max(ball.restitutions) * v / g
    return int(math.ceil(t / dt)) + 4
