"""The decision-task contract: everything the learning engines know about a problem.

A decision task (docs/tasks.md) is a pytree (so it can be passed to ``jit``) with

===================  =====================================================================
``n_actions``        int, A: the actions are 0 .. A-1
``n_cells``          int, S: rows of the tables; ``cell`` maps into 0 .. S-1
``n_uniforms``       int: uniforms in [0, 1) that ``start`` consumes
``start(u)``         u (n_uniforms,) float32 -> state: an episode's first state. ``state`` is
                     any pytree of arrays (the engines add a leading batch axis)
``step(state, a)``   state, a () int32 -> the state after decision ``a`` (a fixed interval,
                     an event, a move: the adapter decides)
``status(state)``    -> () int32: RUNNING, or the code that ended the episode (GOAL is
                     rewarded; ``jaxbasin.core.system`` lists the codes)
``cell(state)``      -> () int32 in [0, n_cells): any map (a grid over some components, a
                     Poincaré section, reduced coordinates)
``allowed``          None (every action, always) or ``allowed(state) -> (A,) bool``; a state
                     with no allowed action ends its episode without an update
===================  =====================================================================

and, for the read-outs and the M engine,

===================  =====================================================================
``n_goal``           int: goal cells of an M-table (``jaxbasin.learn.mtable``)
``goal_cell(state)`` -> () int32 in [0, n_goal): the goal cell of a state whose status is
                     GOAL
``at(point)``        point (n,) -> state: the state at a point of a read-out slice
``seed_action``      optional, None or ``seed_action(state) -> () int32``: a heuristic
                     policy for the first episodes (``QConfig.seed_episodes``)
===================  =====================================================================

All functions are pure and traced (jit/vmap): they see one state, never a batch. The
adapters of this package build tasks from systems: ``HybridTask`` (an ODE with guards and
resets through the event-located RK4, decisions at a fixed interval or at an event),
``DiscreteTask`` (a transition function) and ``TimeSteppedTask`` (Moreau time-stepping).
``check_task`` tests a task against the contract at the boundary, with errors that name
what is wrong.
"""

from __future__ import annotations

from typing import Any, Protocol

import jax
import jax.numpy as jnp
import numpy as np


class DecisionTask(Protocol):
    """The contract (module docstring); ``State`` is any pytree of arrays."""

    n_actions: int
    n_cells: int
    n_uniforms: int
    allowed: Any

    def start(self, u) -> Any: ...

    def step(self, state, a) -> Any: ...

    def status(self, state) -> jax.Array: ...

    def cell(self, state) -> jax.Array: ...


class GridTask:
    """What the adapters share: cells and goal cells are the cells of ``self.grid``, starts
    consume ``self.sampler``'s uniforms, and ``seed_action`` follows ``self.seed_policy(x)``
    on the state's vector ``x`` (None without one)."""

    @property
    def n_cells(self) -> int:
        return self.grid.n_cells

    @property
    def n_goal(self) -> int:
        return self.grid.n_cells

    @property
    def n_uniforms(self) -> int:
        return int(self.sampler.n_uniforms)

    @property
    def seed_action(self):
        policy = getattr(self, "seed_policy", None)
        if policy is None:
            return None
        return lambda state: policy(state.x)

    def goal_cell(self, state):
        return self.cell(state)


def _count(task, name: str, low: int) -> int:
    v = getattr(task, name, None)
    if isinstance(v, bool) or not isinstance(v, int | np.integer) or int(v) < low:
        raise ValueError(f"task.{name} must be an integer >= {low}, got {v!r} "
                         f"({type(task).__name__})")
    return int(v)


def _signature(task, m_engine: bool):
    """What the contract's verdict depends on: the task's tree structure (static fields
    included) and its leaves' shapes and dtypes; None where a leaf has neither."""
    leaves, treedef = jax.tree.flatten(task)
    try:
        shapes = tuple((np.shape(x), x.dtype if hasattr(x, "dtype") else np.result_type(x))
                       for x in leaves)
        return (treedef, m_engine, shapes)
    except TypeError:
        return None


_CHECKED: set = set()  # signatures of tasks that met the contract in this process


def check_task(task, *, m_engine: bool = False) -> None:
    """Raise ``ValueError`` unless ``task`` meets the contract: counts, methods, and the
    shapes and dtypes its functions return on one state (traced abstractly, nothing runs).
    ``m_engine``: also check ``n_goal`` and ``goal_cell``. A task of the same structure,
    shapes and dtypes as one already checked is not traced again (the engines call this on
    every run)."""
    try:
        key = _signature(task, m_engine)
        hash(key)
    except TypeError:
        key = None
    if key is not None and key in _CHECKED:
        return
    _check_task(task, m_engine)
    if key is not None:
        _CHECKED.add(key)


def _check_task(task, m_engine: bool) -> None:
    name = type(task).__name__
    n_actions = _count(task, "n_actions", 1)
    _count(task, "n_cells", 1)
    n_uniforms = _count(task, "n_uniforms", 0)
    methods = ("start", "step", "status", "cell") + (("goal_cell",) if m_engine else ())
    for method in methods:
        if not callable(getattr(task, method, None)):
            raise ValueError(f"task {name} lacks the method {method}(...) of the decision-task "
                             "contract (jaxbasin.tasks.contract)")
    if not hasattr(task, "allowed"):
        raise ValueError(f"task {name} lacks 'allowed': None (every action) or a function "
                         "allowed(state) -> (n_actions,) bool")
    if m_engine:
        _count(task, "n_goal", 1)
    state = jax.eval_shape(task.start, jax.ShapeDtypeStruct((n_uniforms,), jnp.float32))
    after = jax.eval_shape(task.step, state, jax.ShapeDtypeStruct((), jnp.int32))
    if jax.tree.structure(after) != jax.tree.structure(state):
        raise ValueError(f"task {name}: step(state, a) must return a state of the same "
                         f"structure as start(u): {jax.tree.structure(state)} became "
                         f"{jax.tree.structure(after)}")
    for label, fn in (("status", task.status), ("cell", task.cell)) + (
            (("goal_cell", task.goal_cell),) if m_engine else ()):
        out = jax.eval_shape(fn, state)
        if out.shape != () or not jnp.issubdtype(out.dtype, jnp.integer):
            raise ValueError(f"task {name}: {label}(state) must return a scalar integer, got "
                             f"shape {out.shape} dtype {out.dtype}")
    if task.allowed is not None:
        out = jax.eval_shape(task.allowed, state)
        if out.shape != (n_actions,) or out.dtype != jnp.bool_:
            raise ValueError(f"task {name}: allowed(state) must return ({n_actions},) bool, "
                             f"got shape {out.shape} dtype {out.dtype}")
