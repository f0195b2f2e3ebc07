"""A decision task as a gymnax environment (``gymnax.environments.environment.Environment``).

The environment is the decision task the tabular engine learns (``jaxbasin.tasks``,
docs/tasks.md), seen from outside: one environment step is one decision (``task.step``),
so the states an agent visits are exactly the states the Q engine's episodes visit
(tests/test_envs.py runs a fixed action sequence through both).

===================  =====================================================================
observation          the task state's vector: ``x`` of a ``SimState`` (hybrid and discrete
                     tasks), the stepper's features (q, v) of a time-stepped task, or
                     ``task.observe(state)`` where a task defines one; float32, shape (n,)
action              discrete: the task's action index 0 .. A-1 (``task.n_actions``); with
                     ``continuous=True`` a ``Box`` over the range of the system's scalar
                     input levels (``system.actions``, shape (A,)), held for one decision
reward               1 when the decision reaches the goal (status GOAL), 0 otherwise: the
                     thesis's reward (§5.1, Def. 5.1). ``reward="shaped"`` also gives -1 on
                     any other terminal status (a fall): a shaped reward, not the thesis's
terminated           the task's status is not RUNNING after the decision (goal or failure)
truncated            ``state.time >= params.max_steps_in_episode`` (default: the learning
                     horizon, ``QConfig.horizon``)
reset                an episode's first state ``task.start(u)`` from ``task.n_uniforms``
                     uniforms drawn with the key (the task's sampler: the region the
                     tabular engine starts its episodes in)
``EnvParams``        ``system``: the system's parameter pytree (slope, interval, ...: its
                     leaves may be traced, vmapped, swept) and ``max_steps_in_episode``
===================  =====================================================================

``step`` (gymnax's) auto-resets a finished episode in the same call and returns the last
observation of the finished one as ``info["final_observation"]``; ``info["status"]`` is
the task's status code after the decision (``jaxbasin.core.system``: RUNNING, GOAL, FAIL,
...). A task with ``allowed`` (some actions not allowed in some states): an action it does
not allow ends the episode (terminated, reward 0, status unchanged), as the engines end an
episode that has no allowed action.
"""

from __future__ import annotations

import dataclasses
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct
from gymnax.environments import environment, spaces

from jaxbasin.core.system import GOAL, RUNNING


def check_count(name: str, value) -> None:
    """ValueError naming ``name`` unless ``value`` is a Python int >= 1 (not a bool): the
    counts of the environments and agents (horizon, num_envs, updates, ...)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")


#: The reward schemes (module docstring).
REWARDS = ("goal", "shaped")


@struct.dataclass
class EnvState(environment.EnvState):
    """An episode's state: ``task_state`` (the decision task's state pytree) and ``time``
    (decisions taken in this episode)."""

    task_state: Any
    time: int


@struct.dataclass
class EnvParams(environment.EnvParams):
    """``system``: the task's system (a pytree of parameters; its static fields must equal
    the default's); ``max_steps_in_episode``: decisions before truncation."""

    system: Any = None
    max_steps_in_episode: int = 10


def task_observation(task, state) -> jax.Array:
    """The observation of a task state (module docstring): float32, shape (n,)."""
    observe = getattr(task, "observe", None)
    if callable(observe):
        obs = observe(state)
    elif hasattr(state, "x"):
        obs = state.x
    elif hasattr(task, "stepper"):
        obs = task.stepper.features(task.system, state)
    else:
        raise ValueError(f"task {type(task).__name__}: no observation of its state (give the "
                         "task an observe(state) -> (n,) method)")
    return jnp.asarray(obs, jnp.float32)


class _HeldInput:
    """``system`` whose only action is the continuous input ``u`` (shape (1,) levels)."""

    def __init__(self, system, u):
        self._system = system
        self.actions = jnp.reshape(u, (1,))

    def __getattr__(self, name):
        return getattr(self._system, name)


def input_range(task) -> tuple[float, float] | None:
    """(lowest, highest) level of a continuous system's scalar input (``system.actions``
    of shape (A,) on a system with a ``vector_field``), or None where the task has none."""
    system = getattr(task, "system", None)
    if system is None or not hasattr(system, "vector_field") or hasattr(task, "controls"):
        return None
    levels = jnp.asarray(system.actions)
    if levels.ndim != 1:
        return None
    return float(levels.min()), float(levels.max())


class TaskEnv(environment.Environment[EnvState, EnvParams]):
    """A decision task as a gymnax environment (module docstring).

    Args:
      task: the decision task (``jaxbasin.tasks``), e.g. ``Setup.task`` of a problem.
      horizon: decisions before truncation (``EnvParams.max_steps_in_episode``), >= 1.
      name: the environment's name (``make`` gives the problem's).
      continuous: actions are the input value (``Box``) instead of the level index.
      reward: "goal" (the thesis's) or "shaped" (module docstring).

    Example::

        env, params = jaxbasin.envs.make("compass-walker")
        obs, state = env.reset(jax.random.key(0), params)
        obs, state, reward, terminated, truncated, info = env.step(
            jax.random.key(1), state, 9, params)        # torque level 9 of 19 (0.0)
    """

    def __init__(self, task, horizon: int, name: str = "task", continuous: bool = False,
                 reward: str = "goal"):
        super().__init__()
        check_count("horizon", horizon)
        if reward not in REWARDS:
            raise ValueError(f"reward must be one of {REWARDS}, got {reward!r}")
        if not dataclasses.is_dataclass(task) or not hasattr(task, "system"):
            raise ValueError(f"task must be a decision-task dataclass with a 'system' field, "
                             f"got {type(task).__name__}")
        self.task = task
        self.horizon = horizon
        self._name = name
        self.continuous = bool(continuous)
        self.reward_scheme = reward
        self.input_range = input_range(task)
        if self.continuous and self.input_range is None:
            raise ValueError(f"continuous=True: {name} has no continuous scalar input (its "
                             "actions are not levels of one input of a continuous system)")
        probe = jax.eval_shape(task.start, jax.ShapeDtypeStruct((task.n_uniforms,),
                                                                jnp.float32))
        self.obs_shape = jax.eval_shape(lambda s: task_observation(task, s), probe).shape

    # -- gymnax ----------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self._name

    @property
    def default_params(self) -> EnvParams:
        return EnvParams(system=self.task.system, max_steps_in_episode=self.horizon)

    @property
    def num_actions(self) -> int:
        return 1 if self.continuous else int(self.task.n_actions)

    def task_for(self, params: EnvParams):
        """The task with ``params.system`` in place of its own."""
        return dataclasses.replace(self.task, system=params.system)

    def reset_env(self, key, params: EnvParams):
        task = self.task_for(params)
        u = jax.random.uniform(key, (task.n_uniforms,), jnp.float32)
        state = EnvState(task_state=task.start(u), time=jnp.asarray(0, jnp.int32))
        return task_observation(task, state.task_state), state

    def step_env(self, key, state: EnvState, action, params: EnvParams):
        del key  # the dynamics are deterministic; the reset's key is gymnax's own
        task = self.task_for(params)
        before = state.task_state
        if self.continuous:
            lo, hi = self.input_range
            u = jnp.clip(jnp.reshape(jnp.asarray(action, jnp.float32), ()), lo, hi)
            held = dataclasses.replace(task, system=_HeldInput(params.system, u))
            after = held.step(before, jnp.asarray(0, jnp.int32))
            ok = jnp.asarray(True)
        else:
            a = jnp.asarray(action, jnp.int32)
            after = task.step(before, a)
            ok = (jnp.asarray(True) if task.allowed is None
                  else task.allowed(before)[jnp.clip(a, 0, task.n_actions - 1)])
            after = jax.tree.map(lambda n, o: jnp.where(ok, n, o), after, before)
        status = task.status(after)
        terminated = (status != RUNNING) | ~ok
        reward = jnp.where(status == GOAL, 1.0, 0.0)
        if self.reward_scheme == "shaped":
            reward = jnp.where(terminated & (status != GOAL), -1.0, reward)
        new = EnvState(task_state=after, time=state.time + 1)
        return (task_observation(task, after), new, reward.astype(jnp.float32), terminated,
                {"status": status})

    def observe(self, key, state: EnvState, action, params: EnvParams):
        return task_observation(self.task_for(params), state.task_state)

    def is_terminated(self, state: EnvState, params: EnvParams):
        return self.task_for(params).status(state.task_state) != RUNNING

    def action_space(self, params: EnvParams | None = None):
        if self.continuous:
            lo, hi = self.input_range
            return spaces.Box(lo, hi, (1,), jnp.float32)
        return spaces.Discrete(int(self.task.n_actions))

    def observation_space(self, params: EnvParams | None = None):
        return spaces.Box(-jnp.inf, jnp.inf, self.obs_shape, jnp.float32)


@partial(jax.jit, static_argnums=0)
def batch_reset(env, keys, params):
    """``env.reset`` vmapped over ``keys`` (B,) with shared ``params``: (obs (B, n),
    states). Compiled once per environment object and batch size (``make`` returns the
    same object for the same options), so tests, vector envs and benchmarks share it."""
    return jax.vmap(env.reset, in_axes=(0, None))(keys, params)


@partial(jax.jit, static_argnums=0)
def batch_step(env, keys, states, actions, params):
    """``env.step`` (with auto-reset) vmapped over a batch of keys (B,), states and
    actions (B,) with shared ``params``: (obs, states, reward, terminated, truncated,
    info), each with a leading batch axis."""
    return jax.vmap(env.step, in_axes=(0, 0, 0, None))(keys, states, actions, params)
