"""All balance subtasks of a contact system as ONE decision task, learned in one batched run
(thesis §6.3, Fig. 6.15; docs/balance.md).

The subtasks are the transitions i -> j between non-fall configurations
(``jaxbasin.balance.modes.ModeSpace.transitions``). Subtask k = (i, j):

- start region: states in configuration i (``ContactModes.sample(u, i)``);
- j != i: the episode ends in GOAL at the first time step whose configuration is j (the
  goal is "the first states of configuration j"), in FAIL at the first step whose
  configuration is neither i nor j (a fall, or another non-fall configuration: the
  subtask is one transition);
- j == i ("keep i"): GOAL after ``keep_decisions`` decisions spent in i throughout, FAIL
  at the first step that leaves i;
- a time step the system's own solver marks (``UNSOLVED``) ends the episode with it.

The configuration is tested after every time step, not only at decisions, so a transition
inside a decision is never missed; the decision then ends at that step.

Batching. The subtask index is an extra (first) coordinate of the cell, so one M-table (or
Q-table) holds all K subtasks: subtask k owns blocks of ``n_base`` rows, one block for a
transition and ``keep_decisions`` blocks for a keep, one per decision already kept (the
count must be part of the cell: without it a state that has kept i for three decisions and
one that has just started would share a cell, and the M update would pass the first one's
goal to the second, which is not Markov). ``rows(k)`` are the rows where subtask k's
episodes start (no decision kept yet): its table for basins and connectivity. The subtasks
are independent (no transition crosses from one subtask's rows to another's), so one
batched run of ``jaxbasin.learn.mtable.learn_mtable`` or
``jaxbasin.learn.qlearning.learn`` learns them all at once, and the slot split across
devices that those engines have shards them. The goal cells are the base grid's cells
(``n_goal = n_base``): the goal cell of a goal state of subtask (i, j) *is* its state cell
in any subtask (j, l), so the goal-cell maps of a configuration sequence are the identity
(``jaxbasin.balance.queries``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.balance.modes import ModeSpace
from jaxbasin.core.grid import Grid
from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import FAIL, GOAL, RUNNING, check_positive_int


@pytree_dataclass
class ContactModes:
    """What the balance machinery asks of a contact system (all static callables, pure,
    one state at a time; the state is any pytree, e.g. a ``TimeStepState``).

    Args:
      advance: ``advance(state, a) -> state``: one time step under action ``a`` (() int32).
      config: ``config(state) -> () int32``: the closed-contact bitmask of the state (for a
        time-stepper: ``state.closed``, the contacts closed at the last step's midpoint).
      features: ``features(state) -> (d,)`` float32: the coordinates the cells are read on.
      sample: ``sample(u, config) -> state``: a state in configuration ``config`` (() int32)
        from ``u`` (n_uniforms,) uniforms in [0, 1) (the subtasks' start regions).
      n_uniforms: uniforms ``sample`` consumes.
      n_actions: A.
      solver_status: optional ``solver_status(state) -> () int32``: RUNNING, or a terminal
        status of the integrator (``UNSOLVED``); default ``state.status``.
    """

    advance: Callable = static_field()
    config: Callable = static_field()
    features: Callable = static_field()
    sample: Callable = static_field()
    n_uniforms: int = static_field()
    n_actions: int = static_field()
    solver_status: Callable | None = static_field(None)

    def status_of(self, state):
        if self.solver_status is None:
            return jnp.asarray(state.status, jnp.int32)
        return jnp.asarray(self.solver_status(state), jnp.int32)


@pytree_dataclass
class ModeState:
    """State of a subtask episode: ``inner`` (the system's state), ``k`` () int32 the
    subtask, ``kept`` () int32 decisions taken so far, ``status`` () int32."""

    inner: object
    k: jax.Array
    kept: jax.Array
    status: jax.Array


def _row_grid(n_rows: int) -> Grid:
    """A 1-D grid with one cell per table row (the engines read ``grid.n_cells``)."""
    return Grid((np.arange(n_rows + 1, dtype=np.float64) - 0.5,))


@pytree_dataclass
class ModeTask:
    """The K balance subtasks as one decision task (module docstring; docs/tasks.md).

    Args:
      modes: the system (``ContactModes``).
      base_grid: the cells of one subtask, over ``modes.features(state)``.
      space: the configurations (``ModeSpace``, static).
      pairs: the subtasks, a tuple of (i, j) bitmask pairs (static; default
        ``space.transitions``).
      steps: time steps per decision (static), >= 1.
      keep_decisions: decisions a keep subtask must stay in its configuration (static).

    Example::

        task = ModeTask(modes, uniform_grid([...], [...], [...]), ModeSpace(2, fall=(1,)))
        result = learn_mtable(task, MConfig(horizon=12, batch=1024), 50_000)
        m_k = result.m[task.rows(k)]      # subtask k's table
    """

    modes: ContactModes
    base_grid: Grid
    space: ModeSpace = static_field()
    pairs: tuple | None = static_field(None)
    steps: int = static_field(1)
    keep_decisions: int = static_field(1)

    def __post_init__(self):
        check_positive_int("steps", self.steps)
        check_positive_int("keep_decisions", self.keep_decisions)
        pairs = self.space.transitions if self.pairs is None else tuple(
            (int(i), int(j)) for i, j in self.pairs)
        for i, j in pairs:
            if self.space.is_fall(i) or self.space.is_fall(j) or not (
                    0 <= i < self.space.n_configs and 0 <= j < self.space.n_configs):
                raise ValueError(f"pairs must join non-fall configurations "
                                 f"{self.space.non_fall}, got ({i}, {j})")
        if not pairs:
            raise ValueError("pairs must name at least one subtask")
        object.__setattr__(self, "pairs", pairs)

    # -- counts -------------------------------------------------------------------------
    @property
    def n_subtasks(self) -> int:
        return len(self.pairs)

    @property
    def n_base(self) -> int:
        return self.base_grid.n_cells

    @property
    def blocks(self) -> tuple:
        """Per subtask, ``(first block, number of blocks)``: 1 block for a transition,
        ``keep_decisions`` for a keep (module docstring)."""
        out, start = [], 0
        for i, j in self.pairs:
            n = self.keep_decisions if i == j else 1
            out.append((start, n))
            start += n
        return tuple(out)

    @property
    def n_blocks(self) -> int:
        first, n = self.blocks[-1]
        return first + n

    @property
    def grid(self) -> Grid:
        """One cell per table row (the engines read ``grid.n_cells``)."""
        return _row_grid(self.n_cells)

    @property
    def n_cells(self) -> int:
        return self.n_blocks * self.n_base

    @property
    def n_goal(self) -> int:
        return self.n_base

    @property
    def n_actions(self) -> int:
        return self.modes.n_actions

    @property
    def n_uniforms(self) -> int:
        return 1 + self.modes.n_uniforms

    allowed = None
    seed_action = None

    def rows(self, k: int) -> slice:
        """Rows of subtask k where its episodes start, in the stacked tables."""
        first = self.blocks[k][0]
        return slice(first * self.n_base, (first + 1) * self.n_base)

    def start_rows(self, table):
        """(K, n_base, ...) the start rows of every subtask of a stacked table (NumPy or
        jax array of leading size ``n_cells``)."""
        first = np.asarray([b for b, _ in self.blocks])
        shaped = table.reshape((self.n_blocks, self.n_base) + tuple(table.shape[1:]))
        return shaped[first]

    def _pair(self, k):
        table = jnp.asarray(np.asarray(self.pairs, np.int32))
        return table[k, 0], table[k, 1]

    # -- the contract -------------------------------------------------------------------
    def begin(self, inner, k) -> ModeState:
        """A running episode of subtask ``k`` from the system state ``inner``."""
        i, _ = self._pair(k)
        ok = self.modes.config(inner) == i
        status = jnp.where(ok, self.modes.status_of(inner), FAIL).astype(jnp.int32)
        return ModeState(inner, jnp.asarray(k, jnp.int32), jnp.zeros((), jnp.int32), status)

    def start(self, u) -> ModeState:
        k = jnp.minimum((u[0] * self.n_subtasks).astype(jnp.int32), self.n_subtasks - 1)
        i, _ = self._pair(k)
        return self.begin(self.modes.sample(u[1:], i), k)

    def step_status(self, k, inner):
        """Status after one time step of subtask ``k`` ending in ``inner`` (module
        docstring; the keep subtask's GOAL is decided per decision, in ``step``)."""
        i, j = self._pair(k)
        c = self.modes.config(inner)
        solver = self.modes.status_of(inner)
        status = jnp.where(c == i, RUNNING, jnp.where((c == j) & (i != j), GOAL, FAIL))
        return jnp.where(solver == RUNNING, status, solver).astype(jnp.int32)

    def step(self, state: ModeState, a) -> ModeState:
        def body(_, carry):
            inner, status = carry
            nxt = self.modes.advance(inner, a)
            st = self.step_status(state.k, nxt)
            go = status == RUNNING
            inner = jax.tree.map(lambda n_, o_: jnp.where(go, n_, o_), nxt, inner)
            return inner, jnp.where(go, st, status)

        inner, status = jax.lax.fori_loop(0, self.steps, body, (state.inner, state.status))
        kept = state.kept + (state.status == RUNNING).astype(jnp.int32)
        i, j = self._pair(state.k)
        kept_long = (i == j) & (status == RUNNING) & (kept >= self.keep_decisions)
        status = jnp.where(kept_long, GOAL, status).astype(jnp.int32)
        return ModeState(inner, state.k, kept, status)

    def status(self, state: ModeState):
        return state.status

    def base_cell(self, state: ModeState):
        return self.base_grid.cell_index(self.modes.features(state.inner))

    def cell(self, state: ModeState):
        table = jnp.asarray(np.asarray(self.blocks, np.int32))
        first, n = table[state.k, 0], table[state.k, 1]
        block = first + jnp.minimum(state.kept, n - 1)
        return block * self.n_base + self.base_cell(state)

    def goal_cell(self, state: ModeState):
        return self.base_cell(state)


@dataclass
class SubtaskTables:
    """The learned tables of all subtasks (NumPy): ``m`` (K · n_base, A, W) uint32 and, if
    learned, ``q`` (K · n_base, A) float32 with its basin threshold ``eps``; the task, and
    timings (``m_seconds``, ``q_seconds``: the compiled learning loops alone;
    ``m_compile_seconds``: the M loop's compilation)."""

    task: ModeTask
    m: np.ndarray
    q: np.ndarray | None = None
    eps: float = 0.0
    m_episodes: int = 0
    q_episodes: int = 0
    m_seconds: float = 0.0
    q_seconds: float = 0.0
    m_compile_seconds: float = 0.0

    def m_of(self, k: int) -> np.ndarray:
        return self.m[self.task.rows(k)]

    def q_of(self, k: int) -> np.ndarray:
        if self.q is None:
            raise ValueError("no Q-tables were learned (learn_subtasks(q_episodes=0))")
        return self.q[self.task.rows(k)]


def learn_subtasks(task: ModeTask, episodes: int, horizon: int, batch: int = 2048,
                   seed: int = 0, q_episodes: int = 0, q_config=None,
                   devices: int = 1) -> SubtaskTables:
    """Learn every subtask's M-table in one batched run (``learn_mtable`` on the stacked
    task), and with ``q_episodes > 0`` their Q-tables in one run of the Q engine (reward on
    GOAL, table 0; ``q_config`` defaults to ``QConfig(horizon=horizon, batch=batch)``).

    Episodes are spread uniformly over the subtasks (the first uniform of a start picks the
    subtask). Returns ``SubtaskTables``."""
    from jaxbasin.learn.config import QConfig
    from jaxbasin.learn.mtable import MConfig, learn_mtable
    from jaxbasin.learn.qlearning import learn

    res = learn_mtable(task, MConfig(horizon=horizon, batch=min(batch, episodes)), episodes,
                       seed=seed, devices=devices)
    out = SubtaskTables(task, res.m, m_episodes=res.episodes, m_seconds=res.seconds,
                        m_compile_seconds=res.compile_seconds)
    if q_episodes:
        cfg = q_config or QConfig(horizon=horizon, batch=min(batch, q_episodes))
        qr = learn(task, cfg, q_episodes, seed=seed, devices=devices)
        out.q, out.eps, out.q_episodes, out.q_seconds = (qr.q[0], float(cfg.eps),
                                                         qr.episodes, qr.seconds)
    return out
