"""The systems as reinforcement-learning environments (docs/envs.md).

``env, env_params = jaxbasin.envs.make(name)`` gives a gymnax environment for every problem
with a learn plan; ``jaxbasin.envs.gym`` wraps it as a Gymnasium ``Env`` and vector env
(registered as ``jaxbasin/<CamelName>-v0``); ``jaxbasin.envs.ppo`` and ``jaxbasin.envs.dqn``
train deep policies end to end in one ``jit``; ``jaxbasin.envs.readout`` reads a policy's
basin with the verified rule of ``jaxbasin.basins.verified``. Needs the ``rl`` extra
(``pip install jaxbasin[rl]``: gymnax, gymnasium, optax).
"""

try:
    import gymnax  # noqa: F401
except ImportError as err:  # pragma: no cover - the rl extra is in dev
    raise ImportError("jaxbasin.envs needs the rl extra: pip install 'jaxbasin[rl]' "
                      "(gymnax, gymnasium, optax)") from err

from jaxbasin.envs.environment import EnvParams, EnvState, TaskEnv, task_observation
from jaxbasin.envs.make import make, names

__all__ = ["EnvParams", "EnvState", "TaskEnv", "make", "names", "task_observation"]
