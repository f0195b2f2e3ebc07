"""Small multilayer perceptrons in plain JAX for the deep-RL agents (``jaxbasin.envs.ppo``,
``jaxbasin.envs.dqn``): parameters are a list of ``(W, b)`` pairs, a pytree, so optax
updates them and ``jit``/``vmap`` see arrays only (no network library needed)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


def mlp_init(key, sizes: tuple[int, ...], last_scale: float = 1.0) -> list:
    """Parameters of an MLP with layer widths ``sizes`` (input first, output last):
    orthogonal weights (gain sqrt 2 inside, ``last_scale`` on the output layer, as in
    PureJaxRL's PPO) and zero biases."""
    if len(sizes) < 2 or min(sizes) < 1:
        raise ValueError(f"sizes must be >= 2 positive widths, got {sizes}")
    keys = jax.random.split(key, len(sizes) - 1)
    layers = []
    for i, (k, n_in, n_out) in enumerate(zip(keys, sizes[:-1], sizes[1:], strict=True)):
        gain = last_scale if i == len(sizes) - 2 else jnp.sqrt(2.0)
        w = jax.nn.initializers.orthogonal(gain)(k, (n_in, n_out), jnp.float32)
        layers.append((w, jnp.zeros((n_out,), jnp.float32)))
    return layers


def discrete_sizes(env, env_params) -> tuple[int, int]:
    """(observation size, number of actions) of a gymnax ``env`` with a ``Discrete`` action
    space: the input and output widths of the agents' networks."""
    return (int(np.prod(env.observation_space(env_params).shape)),
            int(env.action_space(env_params).n))


def mlp_argmax(layers: list, obs) -> jax.Array:
    """The index of the MLP's largest output at ``obs`` (n_in,) -> () int32: the greedy
    action of a Q network, the most probable one of a policy's logits."""
    return jnp.argmax(mlp_apply(layers, obs)).astype(jnp.int32)


def mlp_apply(layers: list, x) -> jax.Array:
    """The MLP on ``x`` (..., n_in) -> (..., n_out): tanh between layers, linear output."""
    for w, b in layers[:-1]:
        x = jnp.tanh(x @ w + b)
    w, b = layers[-1]
    return x @ w + b
