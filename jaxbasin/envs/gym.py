"""The environments of ``jaxbasin.envs.make`` as Gymnasium environments (docs/envs.md).

``GymnasiumEnv`` is a ``gymnasium.Env`` over one gymnax environment (NumPy observations,
Python rewards; it does not reset itself: call ``reset`` after ``terminated`` or
``truncated``, as Gymnasium expects). ``GymnasiumVectorEnv`` is a
``gymnasium.vector.VectorEnv`` stepping ``num_envs`` environments in one vmapped, jitted
call; it resets finished environments in the same step (``AutoresetMode.SAME_STEP``) and
returns their last observations as ``info["final_obs"]`` (mask ``info["_final_obs"]``).

Importing this module registers every environment as ``jaxbasin/<CamelName>-v0`` (the
problem's name in CamelCase: ``jaxbasin/CompassWalker-v0``), with both entry points::

    import gymnasium, jaxbasin.envs.gym
    env = gymnasium.make("jaxbasin/CompassWalker-v0")
    envs = gymnasium.make_vec("jaxbasin/CompassWalker-v0", num_envs=64,
                              vectorization_mode="vector_entry_point")

``make`` options (``continuous``, ``reward``, ``horizon``, ``grid``, ``passive``) pass
through ``gymnasium.make(id, **options)``.
"""

from __future__ import annotations

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from jaxbasin.envs.environment import batch_reset, batch_step, check_count
from jaxbasin.envs.make import make, names

#: The namespace of the registered ids.
NAMESPACE = "jaxbasin"


def camel_name(name: str) -> str:
    """A problem name in CamelCase: words split at '-' and '_' (``two-carts`` ->
    ``TwoCarts``)."""
    return "".join(w[:1].upper() + w[1:] for w in name.replace("_", "-").split("-") if w)


def env_id(name: str) -> str:
    """The Gymnasium id of problem ``name``'s environment: ``jaxbasin/<CamelName>-v0``."""
    return f"{NAMESPACE}/{camel_name(name)}-v0"


def _spaces(env):
    obs = spaces.Box(-np.inf, np.inf, env.obs_shape, np.float32)
    if env.continuous:
        lo, hi = env.input_range
        act = spaces.Box(np.float32(lo), np.float32(hi), (1,), np.float32)
    else:
        act = spaces.Discrete(env.num_actions)
    return obs, act


def _seed_key(rng: np.random.Generator) -> jax.Array:
    return jax.random.key(int(rng.integers(0, 2 ** 31 - 1)))


class GymnasiumEnv(gymnasium.Env):
    """One environment of ``jaxbasin.envs.make(name, **options)`` as a ``gymnasium.Env``
    (module docstring). Observations (n,) float32; ``info["status"]`` the task's status
    code (``jaxbasin.core.system``)."""

    metadata = {"render_modes": []}

    def __init__(self, name: str, render_mode=None, **options):
        if render_mode is not None:
            raise ValueError(f"render_mode must be None (no rendering), got {render_mode!r}")
        self.env, self.params = make(name, **options)
        self.observation_space, self.action_space = _spaces(self.env)
        self._state = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, self._state = self.env.reset(_seed_key(self.np_random), self.params)
        return np.asarray(obs), {}

    def step(self, action):
        if self._state is None:
            raise ValueError("no episode running: call reset() first (after reset, and "
                             "after the step that terminates or truncates an episode)")
        action = np.asarray(action, np.float32 if self.env.continuous else np.int32)
        # gymnax's step without its auto-reset: a Gymnasium user resets
        obs, self._state, reward, terminated, truncated, info = self.env.step(
            _seed_key(self.np_random), self._state, jnp.asarray(action), self.params)
        obs = info["final_observation"]
        if bool(terminated) or bool(truncated):
            self._state = None
        return (np.asarray(obs), float(reward), bool(terminated), bool(truncated),
                {"status": int(info["status"])})


class GymnasiumVectorEnv(VectorEnv):
    """``num_envs`` environments of ``make(name, **options)`` stepped in one vmapped call
    (module docstring)."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, name: str, num_envs: int = 1, render_mode=None, **options):
        check_count("num_envs", num_envs)
        if render_mode is not None:
            raise ValueError(f"render_mode must be None (no rendering), got {render_mode!r}")
        self.env, self.params = make(name, **options)
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = _spaces(self.env)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._state = None
        self._rng = np.random.default_rng()

    def _keys(self):
        return jax.random.split(_seed_key(self._rng), self.num_envs)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        obs, self._state = batch_reset(self.env, self._keys(), self.params)
        return np.asarray(obs), {}

    def step(self, actions):
        if self._state is None:
            raise ValueError("step before reset: call reset() first")
        actions = np.asarray(actions, np.float32 if self.env.continuous else np.int32)
        obs, self._state, reward, terminated, truncated, info = batch_step(
            self.env, self._keys(), self._state, jnp.asarray(actions), self.params)
        done = np.asarray(terminated | truncated)
        return (np.asarray(obs), np.asarray(reward), np.asarray(terminated),
                np.asarray(truncated),
                {"status": np.asarray(info["status"]),
                 "final_obs": np.asarray(info["final_observation"]), "_final_obs": done})


def register_all() -> list[str]:
    """Register every environment with Gymnasium (ids ``env_id(name)``; done on import);
    returns the ids."""
    ids = []
    for name in names():
        ident = env_id(name)
        if ident not in gymnasium.registry:
            gymnasium.register(
                id=ident,
                entry_point=lambda name=name, **kw: GymnasiumEnv(name, **kw),
                vector_entry_point=lambda name=name, **kw: GymnasiumVectorEnv(name, **kw),
                disable_env_checker=True)
        ids.append(ident)
    return ids


IDS = register_all()
