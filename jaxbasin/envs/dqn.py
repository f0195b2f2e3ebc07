"""DQN on a gymnax environment with discrete actions, in the style of PureJaxRL: vmapped
environments, a replay buffer of arrays, epsilon-greedy exploration and a target network,
all in one ``jit`` (Mnih et al. 2015, "Human-level control through deep reinforcement
learning"; Lu et al. 2022, PureJaxRL). Why not a library: ``jaxbasin.envs.ppo``.

``DQN(env, env_params, DQNConfig(...))``: ``init(key)``; ``train(state, iterations)`` runs
that many iterations (each steps all ``num_envs`` environments once and, once
``learning_starts`` transitions are stored, takes one gradient step on a minibatch of the
buffer); ``greedy(net, obs)`` is the learned policy (argmax Q), ``net`` = ``state.q``.
Terminated transitions do not bootstrap; truncated ones do, from the last observation
(``info["final_observation"]``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax

from jaxbasin.envs.environment import check_count
from jaxbasin.envs.networks import discrete_sizes, mlp_apply, mlp_argmax, mlp_init


@dataclass(frozen=True)
class DQNConfig:
    """DQN settings: num_envs (environments stepped per iteration), buffer (transitions
    kept), batch (minibatch), lr (Adam), gamma (discount), eps_start, eps_end,
    eps_iterations (linear decay of the exploration rate over that many iterations),
    learning_starts (transitions stored before the first update), target_every
    (iterations between target-network copies), hidden (hidden widths)."""

    num_envs: int = 32
    buffer: int = 50_000
    batch: int = 128
    lr: float = 5e-4
    gamma: float = 0.99
    eps_start: float = 1.0
    eps_end: float = 0.05
    eps_iterations: int = 2_000
    learning_starts: int = 2_000
    target_every: int = 100
    hidden: tuple[int, ...] = (64, 64)

    def __post_init__(self):
        for name in ("num_envs", "buffer", "batch", "eps_iterations", "target_every"):
            check_count(name, getattr(self, name))
        if self.buffer < self.num_envs:
            raise ValueError(f"buffer ({self.buffer}) must hold at least num_envs "
                             f"({self.num_envs}) transitions")
        if not 0 <= self.eps_end <= self.eps_start <= 1:
            raise ValueError(f"need 0 <= eps_end <= eps_start <= 1, got {self.eps_end}, "
                             f"{self.eps_start}")

    @property
    def steps_per_iteration(self) -> int:
        return self.num_envs


class DQNState(NamedTuple):
    q: Any
    target: Any
    opt_state: Any
    env_state: Any
    obs: jax.Array
    buffer: Any  # (obs, action, reward, next_obs, terminated), each (buffer, ...)
    size: jax.Array
    pos: jax.Array
    key: jax.Array
    iterations: jax.Array


class DQN:
    """DQN on ``env`` (a gymnax environment with a ``Discrete`` action space) with
    ``env_params`` (module docstring)."""

    def __init__(self, env, env_params, config: DQNConfig = DQNConfig()):
        self.env, self.env_params, self.cfg = env, env_params, config
        self.n_obs, self.n_actions = discrete_sizes(env, env_params)
        self.tx = optax.adam(config.lr)
        self._train = jax.jit(self._train_impl, static_argnums=(1,))

    #: The greedy action argmax_a Q(obs, a) -> () int32, ``greedy(state.q, obs)``.
    greedy = staticmethod(mlp_argmax)

    def init(self, key) -> DQNState:
        cfg = self.cfg
        k_net, k_env, key = jax.random.split(key, 3)
        q = mlp_init(k_net, (self.n_obs, *cfg.hidden, self.n_actions), 1.0)
        obs, env_state = jax.vmap(self.env.reset, in_axes=(0, None))(
            jax.random.split(k_env, cfg.num_envs), self.env_params)
        n = cfg.buffer
        buffer = (jnp.zeros((n, self.n_obs), jnp.float32), jnp.zeros((n,), jnp.int32),
                  jnp.zeros((n,), jnp.float32), jnp.zeros((n, self.n_obs), jnp.float32),
                  jnp.zeros((n,), jnp.float32))
        zero = jnp.asarray(0, jnp.int32)
        return DQNState(q, q, self.tx.init(q), env_state, obs, buffer, zero, zero, key, zero)

    def train(self, state: DQNState, iterations: int):
        """``iterations`` DQN iterations from ``state``; returns (state, metrics): per
        iteration the mean reward, episodes finished and goals reached."""
        check_count("iterations", iterations)
        return self._train(state, iterations)

    def _train_impl(self, state: DQNState, iterations: int):
        cfg, env, params = self.cfg, self.env, self.env_params
        step = jax.vmap(env.step, in_axes=(0, 0, 0, None))
        n = cfg.buffer

        def loss_fn(q, target, mb):
            obs, act, rew, nxt, term = mb
            q_sa = jnp.take_along_axis(mlp_apply(q, obs), act[:, None], 1)[:, 0]
            y = rew + cfg.gamma * (1.0 - term) * mlp_apply(target, nxt).max(-1)
            return optax.huber_loss(q_sa, jax.lax.stop_gradient(y)).mean()

        def iteration(st: DQNState, _):
            key, k_eps, k_rand, k_env, k_mb = jax.random.split(st.key, 5)
            frac = jnp.minimum(st.iterations / cfg.eps_iterations, 1.0)
            eps = cfg.eps_start + frac * (cfg.eps_end - cfg.eps_start)
            greedy = jnp.argmax(mlp_apply(st.q, st.obs), -1)
            random = jax.random.randint(k_rand, (cfg.num_envs,), 0, self.n_actions)
            explore = jax.random.uniform(k_eps, (cfg.num_envs,)) < eps
            action = jnp.where(explore, random, greedy).astype(jnp.int32)
            obs2, env_state, reward, term, trunc, info = step(
                jax.random.split(k_env, cfg.num_envs), st.env_state, action, params)
            idx = (st.pos + jnp.arange(cfg.num_envs)) % n
            new = (st.obs, action, reward, info["final_observation"],
                   term.astype(jnp.float32))
            buffer = tuple(b.at[idx].set(v) for b, v in zip(st.buffer, new, strict=True))
            size = jnp.minimum(st.size + cfg.num_envs, n)
            pick = jax.random.randint(k_mb, (cfg.batch,), 0, jnp.maximum(size, 1))
            mb = tuple(b[pick] for b in buffer)
            grads = jax.grad(loss_fn)(st.q, st.target, mb)
            upd, opt_state = self.tx.update(grads, st.opt_state, st.q)
            learn = size >= cfg.learning_starts
            q = jax.tree.map(lambda new_, old: jnp.where(learn, new_, old),
                             optax.apply_updates(st.q, upd), st.q)
            opt_state = jax.tree.map(lambda new_, old: jnp.where(learn, new_, old),
                                     opt_state, st.opt_state)
            its = st.iterations + 1
            target = jax.tree.map(lambda t, q_: jnp.where(its % cfg.target_every == 0, q_, t),
                                  st.target, q)
            metrics = {"reward_per_step": reward.mean(), "episodes": (term | trunc).sum(),
                       "goals": (term & (reward > 0)).sum()}
            return DQNState(q, target, opt_state, env_state, obs2, buffer, size,
                            (st.pos + cfg.num_envs) % n, key, its), metrics

        return jax.lax.scan(iteration, state, None, iterations)
