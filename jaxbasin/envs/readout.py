"""The verified basin of a policy: the read-out of ``jaxbasin.basins.verified`` with any
policy of the observation in place of a table's greedy one.

The rule is the tabular read-out's (issue 10, ``verified_basin``): from a slice point ``x``
try every first action ``a``, then follow the policy for the rest of the horizon in direct
simulation with the task's own decisions; ``x`` is in the basin if some first action
reaches the goal. A table's greedy policy run through ``policy_basin`` gives
``verified_basin``'s answer exactly (tests/test_envs.py), so a deep policy's basin and a
table's are read by the same rule and compared point for point. Every point in has a
witness trajectory, so the basin read lies inside the true basin of the task as posed.

With ``first="policy"`` the first action is the policy's too: the basin of the policy
itself, without the free first choice.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.system import GOAL, RUNNING
from jaxbasin.envs.environment import task_observation


def _rollouts(task, policy, net, x0, first, use_first, horizon: int):
    def one(x, a_first):
        st0 = task.at(x)
        a0 = jnp.where(use_first, a_first, policy(net, task_observation(task, st0)))
        st = task.step(st0, a0.astype(jnp.int32))

        def body(_, st):
            nxt = task.step(st, policy(net, task_observation(task, st)).astype(jnp.int32))
            return jax.tree.map(lambda n, o: jnp.where(task.status(st) == RUNNING, n, o), nxt,
                                st)

        return task.status(jax.lax.fori_loop(0, horizon - 1, body, st))

    return jax.vmap(one)(x0, first)


_rollouts_jit = jax.jit(_rollouts, static_argnums=(1, 6))


def policy_basin(task, policy: Callable, net, points, horizon: int, first: str = "any",
                 chunk: int = 1 << 15) -> np.ndarray:
    """Verified basin membership (P,) bool of ``points`` (P, n) under ``policy``.

    Args:
      task: the decision task (``env.task_for(env_params)``, or a setup's task).
      policy: ``policy(net, obs) -> () int`` action index, pure (a static argument of the
        compiled rollout: pass the same function object between calls).
      net: the policy's parameters (any pytree; traced, so new parameters do not recompile).
      points: slice points (P, n), read with ``task.at``.
      horizon: decisions in all, the first included (the tabular read-out's horizon).
      first: "any" (some first action, then the policy: the rule of ``verified_basin``)
        or "policy" (the policy from the start).
      chunk: rollouts per compiled call (the last chunk is padded to this size).
    """
    if isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1:
        raise ValueError(f"horizon must be a positive integer, got {horizon!r}")
    if first not in ("any", "policy"):
        raise ValueError(f"first must be 'any' or 'policy', got {first!r}")
    points = np.asarray(points, np.float32)
    n_points = points.shape[0]
    n_first = int(task.n_actions) if first == "any" else 1
    x0 = np.repeat(points, n_first, axis=0)
    acts = np.tile(np.arange(n_first, dtype=np.int32), n_points)
    status = np.empty(x0.shape[0], np.int32)
    chunk = min(chunk, x0.shape[0])
    for lo in range(0, x0.shape[0], chunk):
        hi = min(lo + chunk, x0.shape[0])
        pad = chunk - (hi - lo)
        xs = np.concatenate([x0[lo:hi], np.repeat(x0[:1], pad, 0)])
        fs = np.concatenate([acts[lo:hi], np.zeros(pad, np.int32)])
        out = _rollouts_jit(task, policy, net, jnp.asarray(xs), jnp.asarray(fs),
                            jnp.asarray(first == "any"), horizon)
        status[lo:hi] = np.asarray(out)[: hi - lo]
    reached = status.reshape(n_points, n_first) == GOAL
    if task.allowed is not None and first == "any":
        reached &= np.asarray(jax.jit(jax.vmap(lambda x: task.allowed(task.at(x))))(
            jnp.asarray(points)))
    return reached.any(axis=1)
