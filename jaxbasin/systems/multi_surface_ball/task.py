"""A switch subtask of the multi-surface ball as an M-table decision task (thesis §6.2;
the states, transitions and goal cells of ``jaxbasin.systems.multi_surface_ball.problem``'s
docstring): ``SwitchState`` and ``SwitchTask``.

The multi-surface bouncing ball as M-table learning tasks (thesis §6.2, Fig. 6.5–6.13;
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

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import FAIL, GOAL, RUNNING

from .dynamics import MultiSurfaceBall
from .flight import apex_flight

#: How a flight from apex to apex is computed: the hybrid integrator, or the exact apex map
#: (the test oracle); the one spelling of the API, the records and the command line.
TRANSITIONS = ("integrator", "closed_form")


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
