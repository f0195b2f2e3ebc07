"""PPO on a gymnax environment with discrete actions, in the style of PureJaxRL: rollouts,
advantages and updates in one ``jit`` (Schulman et al. 2017, "Proximal policy optimization
algorithms"; Lu et al. 2022, PureJaxRL).

Why not a library: rejax 0.1.3 (the JAX RL library that takes gymnax environments) unpacks
five values from gymnax's ``step``, and gymnax 1.1 returns six (``terminated`` and
``truncated`` apart), so it fails on gymnax's own CartPole; it also imports in ~17 s here
and pulls distrax. This file is the algorithm alone (200 lines with its docstrings) on optax.

``PPO(env, env_params, PPOConfig(...))``: ``init(key)`` gives the training state;
``train(state, updates)`` runs that many updates (each ``num_envs × num_steps``
environment steps) in one compiled call and returns the new state and per-update metrics;
``greedy(net, obs)`` is the trained policy's action (the most probable one), ``net`` =
``state.actor``. Truncated episodes bootstrap from the value of their last observation
(``info["final_observation"]``); terminated ones do not.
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
class PPOConfig:
    """PPO settings (PureJaxRL's defaults for classic control unless stated).

    num_envs, num_steps: environments stepped in parallel and steps per rollout;
    epochs, minibatches: passes over each rollout and minibatches per pass; lr: Adam's
    step (linearly annealed to 0 over ``total_updates`` when given); gamma, gae_lambda:
    discount and GAE; clip: the ratio clip; ent_coef, vf_coef: entropy and value loss
    weights; max_grad_norm: gradient clipping; hidden: hidden layer widths."""

    num_envs: int = 64
    num_steps: int = 32
    epochs: int = 4
    minibatches: int = 4
    lr: float = 2.5e-4
    total_updates: int | None = None
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip: float = 0.2
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    hidden: tuple[int, ...] = (64, 64)

    def __post_init__(self):
        for name in ("num_envs", "num_steps", "epochs", "minibatches"):
            check_count(name, getattr(self, name))
        if (self.num_envs * self.num_steps) % self.minibatches:
            raise ValueError(f"minibatches ({self.minibatches}) must divide num_envs × "
                             f"num_steps ({self.num_envs * self.num_steps})")
        if not 0 < self.lr < 1:
            raise ValueError(f"lr must be in (0, 1), got {self.lr}")

    @property
    def steps_per_update(self) -> int:
        return self.num_envs * self.num_steps


class PPOState(NamedTuple):
    actor: Any
    critic: Any
    opt_state: Any
    env_state: Any
    obs: jax.Array
    key: jax.Array
    updates: jax.Array


class PPO:
    """PPO on ``env`` (a gymnax environment with a ``Discrete`` action space) with
    ``env_params`` (module docstring)."""

    def __init__(self, env, env_params, config: PPOConfig = PPOConfig()):
        self.env, self.env_params, self.cfg = env, env_params, config
        self.n_obs, self.n_actions = discrete_sizes(env, env_params)
        cfg = config
        if cfg.total_updates:
            frac = lambda count: 1.0 - jnp.minimum(  # noqa: E731
                count // (cfg.minibatches * cfg.epochs), cfg.total_updates) / cfg.total_updates
            lr = lambda count: cfg.lr * frac(count)  # noqa: E731
        else:
            lr = cfg.lr
        self.tx = optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm),
                              optax.adam(lr, eps=1e-5))
        self._train = jax.jit(self._train_impl, static_argnums=(1,))

    #: The policy's most probable action at ``obs`` (n,) -> () int32,
    #: ``greedy(state.actor, obs)``.
    greedy = staticmethod(mlp_argmax)

    def init(self, key) -> PPOState:
        k_actor, k_critic, k_env, key = jax.random.split(key, 4)
        hidden = tuple(self.cfg.hidden)
        actor = mlp_init(k_actor, (self.n_obs, *hidden, self.n_actions), 0.01)
        critic = mlp_init(k_critic, (self.n_obs, *hidden, 1), 1.0)
        obs, env_state = jax.vmap(self.env.reset, in_axes=(0, None))(
            jax.random.split(k_env, self.cfg.num_envs), self.env_params)
        return PPOState(actor, critic, self.tx.init((actor, critic)), env_state, obs, key,
                        jnp.asarray(0, jnp.int32))

    def train(self, state: PPOState, updates: int):
        """``updates`` PPO updates from ``state``; returns (state, metrics): per update the
        mean reward per step, episodes finished and episodes that reached the goal."""
        check_count("updates", updates)
        return self._train(state, updates)

    def _train_impl(self, state: PPOState, updates: int):
        cfg, env, params = self.cfg, self.env, self.env_params
        step = jax.vmap(env.step, in_axes=(0, 0, 0, None))
        value = lambda critic, obs: mlp_apply(critic, obs)[..., 0]  # noqa: E731

        def rollout_step(carry, _):
            actor, critic, env_state, obs, key = carry
            key, k_act, k_env = jax.random.split(key, 3)
            logits = mlp_apply(actor, obs)
            action = jax.random.categorical(k_act, logits)
            logp = jax.nn.log_softmax(logits)[jnp.arange(cfg.num_envs), action]
            v = value(critic, obs)
            obs2, env_state, reward, term, trunc, info = step(
                jax.random.split(k_env, cfg.num_envs), env_state, action, params)
            # a truncated episode's return goes on past the cut: bootstrap from its end
            v_end = value(critic, info["final_observation"])
            reward_b = reward + cfg.gamma * jnp.where(trunc & ~term, v_end, 0.0)
            done = term | trunc
            out = (obs, action, logp, v, reward_b, done, reward, term & (reward > 0))
            return (actor, critic, env_state, obs2, key), out

        def update(state: PPOState, _):
            (actor, critic, env_state, obs, key), traj = jax.lax.scan(
                rollout_step, (state.actor, state.critic, state.env_state, state.obs,
                               state.key), None, cfg.num_steps)
            t_obs, t_act, t_logp, t_v, t_rew, t_done, raw_reward, goals = traj
            last_v = value(critic, obs)

            def gae(carry, x):
                adv, next_v = carry
                v, r, d = x
                delta = r + cfg.gamma * next_v * (1 - d) - v
                adv = delta + cfg.gamma * cfg.gae_lambda * (1 - d) * adv
                return (adv, v), adv

            _, adv = jax.lax.scan(gae, (jnp.zeros_like(last_v), last_v),
                                  (t_v, t_rew, t_done.astype(jnp.float32)), reverse=True)
            targets = adv + t_v
            flat = lambda x: x.reshape((cfg.steps_per_update,) + x.shape[2:])  # noqa: E731
            batch = tuple(map(flat, (t_obs, t_act, t_logp, adv, targets)))

            def loss_fn(nets, mb):
                a_net, c_net = nets
                b_obs, b_act, b_logp, b_adv, b_target = mb
                logits = mlp_apply(a_net, b_obs)
                logp_all = jax.nn.log_softmax(logits)
                logp = jnp.take_along_axis(logp_all, b_act[:, None], 1)[:, 0]
                ratio = jnp.exp(logp - b_logp)
                b_adv = (b_adv - b_adv.mean()) / (b_adv.std() + 1e-8)
                pg = -jnp.minimum(ratio * b_adv,
                                  jnp.clip(ratio, 1 - cfg.clip, 1 + cfg.clip) * b_adv).mean()
                v_loss = 0.5 * ((value(c_net, b_obs) - b_target) ** 2).mean()
                entropy = -(jnp.exp(logp_all) * logp_all).sum(-1).mean()
                return pg + cfg.vf_coef * v_loss - cfg.ent_coef * entropy

            def epoch(carry, _):
                nets, opt_state, key = carry
                key, k_perm = jax.random.split(key)
                perm = jax.random.permutation(k_perm, cfg.steps_per_update)
                mbs = jax.tree.map(lambda x: x[perm].reshape((cfg.minibatches, -1)
                                                             + x.shape[1:]), batch)

                def minibatch(carry, mb):
                    nets, opt_state = carry
                    grads = jax.grad(loss_fn)(nets, mb)
                    upd, opt_state = self.tx.update(grads, opt_state, nets)
                    return (optax.apply_updates(nets, upd), opt_state), None

                (nets, opt_state), _ = jax.lax.scan(minibatch, (nets, opt_state), mbs)
                return (nets, opt_state, key), None

            ((actor, critic), opt_state, key), _ = jax.lax.scan(
                epoch, ((actor, critic), state.opt_state, key), None, cfg.epochs)
            metrics = {"reward_per_step": raw_reward.mean(),
                       "episodes": t_done.sum(), "goals": goals.sum()}
            return PPOState(actor, critic, opt_state, env_state, obs, key,
                            state.updates + 1), metrics

        return jax.lax.scan(update, state, None, updates)
