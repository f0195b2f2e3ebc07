"""The multi-surface bouncing ball as M-table learning tasks (thesis §6.2, Fig. 6.5–6.13;
docs/multi_surface_ball.md), and the data of its figures.

States. A subtask's state is taken at an apex, *just after* the decision there (the
"switch instant"): apex height h on a grid of ``n_cells`` uniform cells on [0, h_max],
the surface S beneath the ball (0-based), and the number k of apexes already waited in
this subtask (k < horizon): cell index ``(k · n_surfaces + S) · n_cells + cell(h)``. The
task follows the decision-task contract (``jaxbasin.tasks.contract``) with the M engine's
``n_goal`` and ``goal_cell``; its state (``SwitchState``) also carries the next apex height
(the flight is simulated when the state is entered, since the allowed shifts depend on it)
and the status.

Transitions. From (h, S, k) the ball falls, bounces on S and rises to the next apex h'
(simulated by the hybrid integrator's event-located RK4: ``apex_flight``, which takes the
integrator's event steps only where an event may lie and agrees with
``integrate_until_stop`` to float32 rounding, ``flight``; the closed form
``next_apex_height`` only checks it in the tests). There the action, a
shift u in -2..2, is applied if ``allowed_shifts(h', S)`` permits it (L1/L2 rule):

- S + u = target: the goal is reached; its **goal cell** is cell(h') on the target surface
  (the post-switch state at the switch instant);
- else, if k + 1 < horizon: the state (h', S + u, k + 1) (the subtask waits an apex);
- else: failure (it had to have switched within ``horizon`` apexes).

Apexes at or above h_max (outside the window) end the episode without an update. The
verdict of ``connect`` is on the unbounded height axis: "possible", "impossible" or
"undecided" where heights above the window decide it (``_decide``; derivation in
``docs/multi_surface_ball.md``, "Verdicts beyond the window").
``horizon = 1`` (default) is the thesis's figures: switch at the next apex.

Goal-cell map (docs/mtables.md, "Connecting subtasks"): the post-switch state at height
cell c on surface j is the entry state (k = 0, S = j, cell c) of the next subtask, on the
same height grid.

Restitution law. ``"velocity"`` (thesis §6.2.2, the dynamics as written): x'+ = -ε x'-, so one
bounce scales the apex height by ε². ``"height"``: the apex height scales by ε, i.e. the
post-impact speed is sqrt(ε) times the impact speed; the integrator then runs the ball with
restitutions sqrt(ε). The thesis's printed minimum switch heights of the connected cycle
2 -> 3 -> 1 -> 2, 4.8 / 6.0 / 4.8 (Fig. 6.9), follow from the height law (6 / 1.25 = 4.8,
0.8 · 6 = 4.8); velocity restitution gives 6 / 1.25² = 3.84, 6.0 and 3.84
(``docs/multi_surface_ball.md``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.basins.connectivity import ConnectivityResult, Subtask, check, check_one_round
from jaxbasin.core.fusion import apart
from jaxbasin.core.grid import cell_centres, uniform_grid
from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import FAIL, GOAL, HALT, RUNNING, ZENO, check_range
from jaxbasin.learn import bitset
from jaxbasin.learn.mtable import MConfig, MResult, learn_mtable
from jaxbasin.problems.problem import BenchPlan, Problem
from jaxbasin.problems.registry import register
from jaxbasin.simulate.hybrid import IntegratorSettings, initial_state, integrate_until_stop
from jaxbasin.systems.bouncing_ball.dynamics import BouncingBall, MultiSurfaceBall

LAWS = ("velocity", "height")
TRANSITIONS = ("integrator", "closed_form")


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


# ---- the flight by the event-located RK4, events taken out of the step loop ---------------
#
# ``integrate_until_stop`` runs, in every step, the full event search of
# ``hybrid.hybrid_step`` (a while loop over segments, the Hermite bracket and Newton root of
# both guards, the location, the reset); under ``vmap`` every ball pays it at every step,
# although a ball meets two events per flight (the bounce and the apex). ``apex_flight``
# computes the same trajectory with the same method, in rounds: plain RK4 steps with a cheap
# test that is a *superset* of the integrator's event detection (``_may_cross``), until every
# ball's next step may hold an event; then that step by the integrator's own segments
# (``_event_segment``: the bracket, root, location and reset of ``hybrid._segment`` on the
# ballistic field), for every ball at once. A step the test lets through has no event for
# the integrator either, so it is the integrator's plain step; a step it flags (falsely, at
# worst) is taken by the integrator's own segments. The flight therefore agrees with
# ``flight`` to float32 rounding (XLA rounds the two programs' arithmetic slightly
# differently: 95 % bit for bit, at most 8 ulp, tests/test_multi_surface.py), at two event
# segments per flight instead of the full event search in every step. A bounce leaves the
# rest of its step to the next segment (plain or event), without counting a new step.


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
    """False only where ``hybrid._downward_bracket`` finds no crossing of a guard over a step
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
    from jaxbasin.simulate.hybrid import _hermite_coefficients

    return _hermite_coefficients(g0, d0, g1, d1, h)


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
    from jaxbasin.simulate.hybrid import _PENDING, _downward_bracket, first_downward_root

    iterations = settings.root_iterations

    def detect(x0, v0, r):
        x1, v1 = _ballistic_rk4(x0, v0, r, ng)
        found = jnp.asarray(False)
        event = jnp.asarray(0, jnp.int32)
        best = jnp.full_like(x0, jnp.inf)
        for i, (g0, d0, g1, d1, contact) in enumerate(((x0, v0, x1, v1, True),
                                                       (v0, ng, v1, ng, False))):
            hit, _, _ = _downward_bracket(*_hermite(g0, d0, g1, d1, r), on_guard=contact)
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
                       jnp.where(defer, _PENDING, RUNNING)).astype(jnp.int32)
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
    from jaxbasin.simulate.hybrid import _PENDING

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
    return jnp.where(status == _PENDING, apex, jnp.inf)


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


@pytree_dataclass
class SwitchState:
    """A subtask's state at the switch instant (module docstring): apex height ``h`` (its
    cell's height), ``surface`` beneath the ball (int32, 0-based), apexes waited ``k``
    (int32), the next apex height ``h_next`` over that surface (+inf: none within the
    integrator's steps) and ``status`` (RUNNING, GOAL or FAIL)."""

    h: jax.Array
    surface: jax.Array
    k: jax.Array
    h_next: jax.Array
    status: jax.Array


@pytree_dataclass
class SwitchTask:
    """Subtask M_{origin -> target} (0-based surfaces) as a decision task for the M engine
    (``jaxbasin.tasks.contract``, with ``n_goal`` and ``goal_cell``; module docstring).

    ``origin`` is the surface the subtask starts on (named so because ``start(u)`` is the
    contract's start sampler); the state is a ``SwitchState``."""

    ball: MultiSurfaceBall
    edges: jnp.ndarray
    h_max: float
    dt: float
    origin: int = 1
    target: int = 2
    horizon: int = static_field(1)
    max_steps: int = static_field(100)
    transition: str = static_field("integrator")
    n_uniforms: int = static_field(1)

    def __post_init__(self):
        if self.transition not in TRANSITIONS:
            raise ValueError(f"transition must be one of {TRANSITIONS}, got "
                             f"{self.transition!r}")

    @property
    def n_heights(self) -> int:
        return int(np.shape(self.edges)[0]) - 1

    @property
    def n_surfaces(self) -> int:
        return self.ball.n_surfaces

    @property
    def n_cells(self) -> int:
        return self.horizon * self.n_surfaces * self.n_heights

    @property
    def n_actions(self) -> int:
        return 2 * self.ball.max_shift + 1

    @property
    def n_goal(self) -> int:
        return self.n_heights

    def height_cell(self, h):
        """The cell of height ``h``: the number of interior edges <= h (a binary search;
        comparing with all 255 edges cost the M engine a quarter of its step)."""
        inner = jnp.asarray(self.edges)[1:-1].astype(jnp.asarray(h).dtype)
        return jnp.searchsorted(inner, h, side="right").astype(jnp.int32)

    def _flight(self, h, surface):
        if self.transition == "closed_form":  # the oracle, for fast tests only
            return self.ball.next_apex_height(h, surface)
        return apex_flight(self.ball, h, jnp.zeros_like(h), surface, self.dt, self.max_steps)

    def start(self, u) -> SwitchState:
        h = jnp.maximum(u[0] * self.h_max, 1e-6 * self.h_max)
        s = jnp.asarray(self.origin, jnp.int32)
        return SwitchState(h, s, jnp.asarray(0, jnp.int32), self._flight(h, s),
                           jnp.asarray(RUNNING, jnp.int32))

    def status(self, state: SwitchState):
        return state.status

    def cell(self, state: SwitchState):
        k = jnp.minimum(state.k, self.horizon - 1)  # a FAIL after the last wait: k = horizon
        return (k * self.n_surfaces + state.surface) * self.n_heights + \
            self.height_cell(state.h)

    def goal_cell(self, state: SwitchState):
        """The post-switch apex's height cell (on the target surface)."""
        return self.height_cell(state.h)

    def allowed(self, state: SwitchState):
        h_next = state.h_next
        inside = jnp.isfinite(h_next) & (h_next < self.h_max)
        return self.ball.allowed_shifts(h_next, state.surface) & inside

    def step(self, state: SwitchState, a) -> SwitchState:
        """Shift by action ``a`` at the next apex: the goal, a wait (the state there, with
        the flight after it), or FAIL; a finished state is not moved."""
        s2 = (state.surface + a - self.ball.max_shift).astype(jnp.int32)
        goal = s2 == self.target
        wait = (~goal) & (state.k + 1 < self.horizon)
        if self.horizon > 1:
            h_after = self._flight(state.h_next, s2)
        else:  # nothing follows the only decision: skip the flight
            h_after = jnp.full_like(state.h_next, jnp.inf)
        status = jnp.where(goal, GOAL, jnp.where(wait, RUNNING, FAIL)).astype(jnp.int32)
        moved = SwitchState(state.h_next, s2, (state.k + 1).astype(jnp.int32), h_after,
                            status)
        alive = state.status == RUNNING
        return jax.tree.map(lambda a_, b_: jnp.where(alive, a_, b_), moved, state)

    def entry_cells(self) -> np.ndarray:
        """Bool mask (n_cells,): the subtask's start states (k = 0, S = origin)."""
        mask = np.zeros(self.n_cells, bool)
        s = int(self.origin)
        mask[s * self.n_heights:(s + 1) * self.n_heights] = True
        return mask

    def goal_map_to(self, nxt: SwitchTask) -> np.ndarray:
        """Goal cell c (post-switch, height cell c on ``target``) -> entry cell of ``nxt``
        (k = 0, S = target, cell c); requires nxt.origin == target and the same grid."""
        if int(nxt.origin) != int(self.target) or nxt.n_heights != self.n_heights:
            raise ValueError("the next subtask must start on this subtask's target surface, "
                             "on the same height grid")
        return int(self.target) * self.n_heights + np.arange(self.n_heights)


@dataclass(frozen=True)
class MultiSurfaceSetup:
    """Everything that fixes the learned tables (the cache key of ``jaxbasin connect``).

    Defaults: the thesis's ε = (0.8, 1, 1/0.8), L = (3, 6); ours: window h_max = 10 (the
    range of the thesis's figures), 256 height cells, g = 9.81, integrator step 0.05 s
    (ballistic flight is a quadratic, which RK4 and the event location reproduce exactly, so
    a large step loses nothing), 16384 episodes per subtask in batches of 4096."""

    restitutions: tuple[float, ...] = (0.8, 1.0, 1.25)
    levels: tuple[float, float] = (3.0, 6.0)
    law: str = "velocity"
    n_cells: int = 256
    h_max: float = 10.0
    horizon: int = 1
    episodes: int = 16384
    batch: int = 4096
    seed: int = 0
    dt: float = 0.05
    gravity: float = 9.81
    transition: str = "integrator"

    def __post_init__(self):
        height_ratio(1.0, self.law)
        if self.transition not in TRANSITIONS:
            raise ValueError(f"transition must be one of {TRANSITIONS}, got "
                             f"{self.transition!r}")
        if len(self.restitutions) != 3:
            raise ValueError(f"the multi-surface ball has 3 surfaces: give 3 restitutions, got "
                             f"{len(self.restitutions)}")
        for e in self.restitutions:
            check_range("restitution", e, 0.0, 10.0, low_open=True)
        if len(self.levels) != 2 or not 0 < self.levels[0] <= self.levels[1]:
            raise ValueError(f"levels must be L1,L2 with 0 < L1 <= L2, got {self.levels}")
        check_range("h_max", self.h_max, 0.0, 1e6, low_open=True)
        if self.levels[1] >= self.h_max:
            raise ValueError(f"L2 = {self.levels[1]} must lie below the window h_max = "
                             f"{self.h_max}")
        for name in ("n_cells", "horizon", "episodes", "batch"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        check_range("dt", self.dt, 0.0, 1.0, low_open=True)

    def as_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v
                for k, v in dataclasses.asdict(self).items()}

    @property
    def ball(self) -> MultiSurfaceBall:
        return effective_ball(self.restitutions, self.levels, self.law, self.gravity)

    @property
    def edges(self) -> np.ndarray:
        return np.asarray(uniform_grid([0.0], [self.h_max], [self.n_cells]).edges[0])

    def task(self, start: int, target: int) -> SwitchTask:
        """Subtask M_{start+1 -> target+1} (arguments 0-based)."""
        ball = self.ball
        return SwitchTask(ball, jnp.asarray(self.edges, jnp.float32), float(self.h_max),
                          float(self.dt), origin=jnp.asarray(start, jnp.int32),
                          target=jnp.asarray(target, jnp.int32),
                          horizon=self.horizon, transition=self.transition,
                          # static; the closed form takes no steps (one compilation for
                          # every window)
                          max_steps=(max_flight_steps(ball, self.h_max, self.dt)
                                     if self.transition == "integrator" else 1))

    def mconfig(self) -> MConfig:
        return MConfig(horizon=self.horizon, batch=min(self.batch, self.episodes))


def parse_sequence(sequence, cyclic: bool) -> list[tuple[int, int]]:
    """Surfaces 1..3 (1-based, as in the thesis) -> 0-based subtasks (i, j). A cyclic
    sequence must end where it starts (2,3,1,2)."""
    seq = [int(s) for s in sequence]
    if len(seq) < 2:
        raise ValueError(f"a sequence needs at least two surfaces, got {seq}")
    bad = [s for s in seq if not 1 <= s <= 3]
    if bad:
        raise ValueError(f"surfaces are numbered 1..3, got {bad} in {seq}")
    if cyclic and seq[0] != seq[-1]:
        raise ValueError(f"a cyclic sequence must end on the surface it starts from (e.g. "
                         f"2,3,1,2), got {seq}")
    return [(a - 1, b - 1) for a, b in zip(seq[:-1], seq[1:], strict=True)]


def learn_subtask(setup: MultiSurfaceSetup, start: int, target: int) -> MResult:
    """M-table of M_{start -> target} (0-based) by batched simulation; seed per subtask."""
    seed = setup.seed * 9 + start * 3 + target
    return learn_mtable(setup.task(start, target), setup.mconfig(), setup.episodes, seed=seed)


def round_height_ratios(setup: MultiSurfaceSetup, pairs) -> tuple[float, float]:
    """Bounds (R_min, R_max) on the factor by which one round of the cycle ``pairs``
    (0-based) multiplies the apex height, whatever the actions: subtask a -> b bounces first
    on a (ratio r_a = ε_a² or ε_a, ``height_ratio``) and then up to horizon - 1 times more on
    any surface, so R = Π r_a · Π (extra bounces) lies in
    [Π r_a · min(1, r_min)^(N (H-1)), Π r_a · max(1, r_max)^(N (H-1))]. Horizon 1:
    R_min = R_max = Π r_a, the per-cycle height ratio."""
    r = [height_ratio(float(e), setup.law) for e in setup.restitutions]
    base = math.prod(r[a] for a, _ in pairs)
    extra = len(pairs) * (setup.horizon - 1)
    return base * min(1.0, min(r)) ** extra, base * max(1.0, max(r)) ** extra


def _decide(setup: MultiSurfaceSetup, pairs, subs, maps, cyclic: bool):
    """The verdict on the unbounded height axis from the tables of the window [0, h_max)
    (``docs/multi_surface_ball.md``, "Verdicts beyond the window"). Returns
    (ConnectivityResult, verdict, reason, method)."""
    res: ConnectivityResult = check(subs, maps, cyclic=cyclic)
    window = f"the window [0, {setup.h_max:g})"
    above = (f"the answer depends on heights above h_max = {setup.h_max:g}; rerun with a "
             f"larger --h-max")
    if cyclic:
        r_min, r_max = round_height_ratios(setup, pairs)
        if r_max < 1.0 and any(a != b for a, b in pairs):
            # Decided without the window; the tables' cells can suggest a cycle where R is
            # within a few cell widths of 1 (rounding), which this overrides.
            none = [np.zeros_like(g) for g in res.goal]
            lost = dataclasses.replace(res, possible=False, goal_red=none,
                                       basin_red=[np.zeros_like(b) for b in res.basin])
            return lost, "impossible", (
                f"height-losing cycle (height ratio per round <= {r_max:.4g}): every round "
                f"lowers the apex by that factor at least, from any height, so a shift's "
                f"threshold is missed after finitely many rounds"), "height-ratio"
    if res.possible is True:
        return res, "possible", None, "alg-6.2" if cyclic else "alg-6.1"
    if not cyclic:
        # Every subtask succeeds from a high enough apex and heights scale linearly, so a
        # start above the window may do what none inside it can.
        k = res.empty_at
        return res, "undecided", (
            f"no start height in {window} gets through (the reduced goal of "
            f"M{pairs[k][0] + 1}->{pairs[k][1] + 1} is empty there), but a higher apex "
            f"unlocks every shift: {above}"), "alg-6.1"
    if r_min >= 1.0:
        once = check_one_round(subs, maps)
        if once.possible:
            return once, "possible", (
                f"height-gaining cycle (height ratio per round >= {r_min:.4g}): one round "
                f"made from {window} can be repeated forever, since heights never fall "
                f"round the cycle and the shift thresholds are monotone in height (later "
                f"rounds run above the window)"), "one-round"
        return once, "undecided", (
            f"height-gaining cycle (height ratio per round >= {r_min:.4g}) but no round "
            f"fits in {window}: {above}"), "one-round"
    if res.possible is None:
        return res, "undecided", (f"Algorithm 6.2 stopped at its bound of {res.passes} "
                                  "passes without a verdict"), "alg-6.2"
    return res, "undecided", (
        f"no cycle within {window}, but with waiting a round may gain height (ratio per "
        f"round between {r_min:.4g} and {r_max:.4g}): {above}"), "alg-6.2"


def connect(setup: MultiSurfaceSetup, pairs, tables: dict, cyclic: bool) -> dict:
    """Connectivity of the subtasks ``pairs`` [(i, j)] (0-based) from learned tables
    (dict (i, j) -> (n_cells, A, W) uint32), on the unbounded height axis.

    Returns ``verdict`` ("possible", "impossible" or "undecided"), ``reason`` (why, where
    the verdict is not Algorithm 6.1/6.2 within the window alone; None otherwise),
    ``method`` ("alg-6.1", "alg-6.2", "one-round" or "height-ratio"), ``possible``
    (True / False / None for undecided), and per subtask the minimum switch heights
    (lower edge of the lowest goal cell; None if empty in the window) of G (the
    disconnected case) and G^red (connected; the one-round sets for a height-gaining
    cycle), and the basin sizes over the entry cells. A verdict is never drawn from the
    window where heights above it could change it (``_decide``)."""
    tasks = [setup.task(i, j) for i, j in pairs]
    subs = [Subtask(np.asarray(tables[p], np.uint32), t.n_goal, name=f"M{p[0]+1}->{p[1]+1}")
            for p, t in zip(pairs, tasks, strict=True)]
    n = len(pairs)
    maps = [tasks[k].goal_map_to(tasks[(k + 1) % n]) for k in range(n if cyclic else n - 1)]
    res, verdict, reason, method = _decide(setup, pairs, subs, maps, cyclic)
    edges = setup.edges
    rows = []
    for k, (i, j) in enumerate(pairs):
        entry = tasks[k].entry_cells()
        g, gr = res.goal[k], res.goal_red[k]
        rows.append({
            "from": i + 1, "to": j + 1,
            "min_switch_height": float(edges[np.flatnonzero(gr)[0]]) if gr.any() else None,
            "min_switch_height_disconnected":
                float(edges[np.flatnonzero(g)[0]]) if g.any() else None,
            "goal_cells": int(g.sum()), "reduced_goal_cells": int(gr.sum()),
            "basin_cells": int((res.basin[k] & entry).sum()),
            "reduced_basin_cells": int((res.basin_red[k] & entry).sum()),
        })
    possible = {"possible": True, "impossible": False, "undecided": None}[verdict]
    return {"possible": possible, "verdict": verdict, "reason": reason, "method": method,
            "passes": res.passes, "simple": res.simple, "cyclic": bool(cyclic),
            "subtasks": rows, "result": res, "tasks": tasks}


def mtable_bytes(n_cells_per_axis: int = 256, horizon: int = 1, n_surfaces: int = 3,
                 n_actions: int = 5) -> int:
    """Bytes of one subtask's M-table: (horizon · surfaces · n) cells × actions ×
    ceil(n / 32) words × 4 bytes, for n height cells (the goal cells)."""
    n = n_cells_per_axis
    return bitset.nbytes(horizon * n_surfaces * n, n_actions, n)


# ---- analytic oracle (tests and drawn boundaries only; never the implementation) ----------


def analytic_switch_intervals(restitutions, levels, pairs, cyclic: bool, law: str,
                              h_max: float, max_passes: int = 10_000) -> dict:
    """Exact sets of switch heights for ``horizon = 1`` (0-based pairs), as intervals [lo, hi).

    Subtask n from surface a to b: a start apex h in (0, h_max) on a flies to r_a h
    (r = ε² or ε), where the switch needs r_a h >= L(|b - a|) (L(0) = 0, L(1) = L1,
    L(2) = L2) and r_a h < h_max (window): G_n = [L_n, min(1, r_a) h_max). Handing over at
    height h' on b, the next subtask switches at r_b h', so
    G^red_n = G_n ∩ G^red_{n+1} / r_b: lo_n = max(lo_n, lo_{n+1} / r_b),
    hi_n = min(hi_n, hi_{n+1} / r_b); backward once (acyclic) or round the cycle to a fixed
    point. Returns {"goal": [(lo, hi)], "reduced": [(lo, hi) or None], "possible": bool,
    "ratios": [r_a]}."""
    lv = (0.0, float(levels[0]), float(levels[1]))
    r = [height_ratio(float(e), law) for e in restitutions]
    goal = [(lv[abs(b - a)], min(1.0, r[a]) * h_max) for a, b in pairs]
    n = len(pairs)
    impossible = {"goal": goal, "reduced": [None] * n, "possible": False, "ratios": r}
    if any(not lo < hi for lo, hi in goal):
        return impossible
    red = list(goal)
    for _ in range(max_passes if cyclic else 1):
        before = list(red)
        for k in range(n - 1 if cyclic else n - 2, -1, -1):
            nxt, rb = red[(k + 1) % n], r[pairs[k][1]]
            lo, hi = max(red[k][0], nxt[0] / rb), min(red[k][1], nxt[1] / rb)
            if not lo < hi:
                return impossible
            red[k] = (lo, hi)
        if red == before:
            break
    return {"goal": goal, "reduced": red, "possible": True, "ratios": r}


# ---- figure data ---------------------------------------------------------------------------


def _switch_boundary(interval, ratio: float, xs, dxs, gravity: float) -> list:
    """The edges of a switch-height interval [lo, hi) over (x, x') of the start surface:
    the next apex is E = x + x'^2 / 2g rising (x' > 0) and ratio · E after the bounce
    (x' <= 0); a list of (x, x') curves inside the raster (empty for no interval)."""
    if interval is None:
        return []
    v = np.linspace(dxs[0], dxs[-1], 400)
    curves = []
    for level in interval:
        for sel, scale in ((v > 0, 1.0), (v <= 0, ratio)):
            curves.append(energy_curve(level / scale, v[sel], gravity, xs[0], xs[-1]))
    return curves


def bouncing_ball_basins(eps_values=(0.8, 1.0, 1.25), goal_speed: float = 8.0,
                         x_range=(0.0, 10.0), dx_range=(-15.0, 10.0), n=(80, 100),
                         dt: float = 0.02, gravity: float = 9.81) -> dict:
    """Fig. 6.5: B and G of the single bouncing ball for ε < 1, = 1, > 1.

    G = {x = 0, x' > c} (c = ``goal_speed``; ours, the thesis gives none). B (by simulation,
    ``BouncingBall`` + ``integrate_until_stop``): the states whose *next* impact rebounds
    faster than c (status GOAL after exactly one event), so that for ε < 1 part of G lies
    outside B (the thesis's point). Analytic boundary: energy height
    E = x + x'² / (2g) > c² / (2 g ε²)."""
    xs = cell_centres(*x_range, n[0])  # cell centres: x > 0, no state on the floor
    dxs = cell_centres(*dx_range, n[1])
    X, DX = np.meshgrid(xs, dxs, indexing="ij")
    pts = jnp.asarray(np.stack([X.ravel(), DX.ravel()], -1), jnp.float32)
    steps = int(math.ceil((abs(dx_range[0]) + abs(dx_range[1]) + math.sqrt(
        2 * gravity * x_range[1])) / gravity / dt)) + 4
    out = {"x": xs, "dx": dxs, "goal_speed": goal_speed, "eps": list(eps_values),
           "basin": [], "energy_threshold": []}

    def one(ball, p):
        st = integrate_until_stop(ball, initial_state(p), 0.0, dt, steps)
        return (st.status == GOAL) & (st.events == 1)

    run = jax.jit(jax.vmap(one, in_axes=(None, 0)))  # ε is a leaf: one compilation
    v = np.linspace(dxs[0], dxs[-1], 400)
    out["boundary"] = []
    for eps in eps_values:
        ball = BouncingBall(restitution=eps, goal_speed=goal_speed, gravity=gravity)
        out["basin"].append(np.asarray(run(ball, pts)).reshape(X.shape))
        e_star = goal_speed ** 2 / (2 * gravity * eps ** 2)
        out["energy_threshold"].append(e_star)
        out["boundary"].append(energy_curve(e_star, v, gravity, 0.0, np.inf))
    return out


def energy_curve(level: float, v, gravity: float, x_lo: float, x_hi: float):
    """The curve x + x'^2 / (2 g) = level over velocities ``v``, as (x, x') arrays, kept
    where x lies in [x_lo, x_hi] (the analytic boundaries of Fig. 6.5, 6.12, 6.13)."""
    x = level - np.asarray(v) ** 2 / (2 * gravity)
    ok = (x >= x_lo) & (x <= x_hi)
    return x[ok], np.asarray(v)[ok]


def switch_basins_xdx(setup: MultiSurfaceSetup, connected: dict, n=(80, 100),
                      dx_range=(-15.0, 15.0)) -> dict:
    """Fig. 6.12 / 6.13: per subtask, the (x, x') states over the start surface from which the
    switch at the next apex succeeds, disconnected (goal G) and connected (G^red).

    Learned: a state is in the basin if its next apex (integrator) falls in a goal cell of
    the learned G (resp. G^red); analytic (horizon 1): the next apex is E = x + x'² / (2g)
    when rising and r_S E after the bounce when falling, inside the oracle's interval.
    ``connected`` is the output of ``connect``."""
    ball = setup.ball
    xs = cell_centres(0.0, setup.h_max, n[0])
    dxs = cell_centres(*dx_range, n[1])
    X, DX = np.meshgrid(xs, dxs, indexing="ij")
    pts = jnp.asarray(np.stack([X.ravel(), DX.ravel()], -1), jnp.float32)
    steps = max_flight_steps(ball, setup.h_max, setup.dt, dx_max=max(map(abs, dx_range)))
    res = connected["result"]
    pairs = [(r["from"] - 1, r["to"] - 1) for r in connected["subtasks"]]
    oracle = analytic_switch_intervals(setup.restitutions, setup.levels, pairs,
                                       connected["cyclic"], setup.law, setup.h_max)
    edges = setup.edges
    rows = []
    for k, (i, j) in enumerate(pairs):
        surf = jnp.full((pts.shape[0],), i, jnp.int32)
        apex = np.asarray(flight_batch(ball, pts, surf, setup.dt, steps)).reshape(X.shape)
        inside = np.isfinite(apex) & (apex < setup.h_max)
        cell = np.clip(np.searchsorted(edges, np.where(inside, apex, 0.0), side="right") - 1,
                       0, setup.n_cells - 1)
        learned = [inside & res.goal[k][cell], inside & res.goal_red[k][cell]]
        r_i = height_ratio(setup.restitutions[i], setup.law)
        energy = X + DX ** 2 / (2 * setup.gravity)
        next_apex = np.where(DX > 0, energy, r_i * energy)
        analytic = []
        for iv in (oracle["goal"][k], oracle["reduced"][k]):
            analytic.append(np.zeros_like(X, bool) if iv is None else
                            (next_apex >= iv[0]) & (next_apex < iv[1]))
        intervals = [oracle["goal"][k], oracle["reduced"][k]]
        rows.append({"from": i + 1, "to": j + 1, "learned": learned, "analytic": analytic,
                     "intervals": intervals, "ratio": r_i,
                     "boundaries": [_switch_boundary(iv, r_i, xs, dxs, setup.gravity)
                                    for iv in intervals]})
    return {"x": xs, "dx": dxs, "subtasks": rows, "gravity": setup.gravity, "law": setup.law}


__all__ = [
    "LAWS", "MultiSurfaceSetup", "SwitchState", "SwitchTask", "analytic_switch_intervals",
    "apex_flight", "apex_flight_batch", "bouncing_ball_basins", "connect", "effective_ball",
    "energy_curve", "flight", "flight_batch", "height_ratio",
    "learn_subtask", "mtable_bytes", "parse_sequence", "round_height_ratios",
    "switch_basins_xdx",
]


def _bench(batches, devices, repeats, **kw):
    from jaxbasin.problems.bench import bench_mtable

    return bench_mtable(batches, devices, repeats, **kw)


PROBLEM = register(Problem(
    name="multi-surface-ball",
    order=50,
    description="ball over 3 switchable surfaces, shifts at apexes (§6.2.2; jaxbasin connect)",
    system=MultiSurfaceBall,
    engine="m",
    bench=BenchPlan(runner=_bench, batches=(4096,), episodes=16384, options=("flight",)),
))
