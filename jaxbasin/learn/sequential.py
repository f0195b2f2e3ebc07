"""Plain sequential Q-learning in NumPy: the test oracle for the batched engine.

One episode at a time, one decision at a time, one table update at a time — Algorithm 4.1
of the thesis written as directly as possible. It shares with the batched engine only what
defines the problem: the system's ``decision_step`` (called per state, not vmapped), the
grid, the sampler and the per-episode random numbers (``episode_randomness``). The learning
arithmetic (epsilon-greedy, TD target, update) is NumPy float32.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.learn.qlearning import QConfig, Task, episode_randomness, init_tables, run_keys
from jaxbasin.simulate.decision import decision_step
from jaxbasin.simulate.hybrid import initial_state
from jaxbasin.systems.base import RUNNING


def sequential_q_learning(task: Task, cfg: QConfig, episodes: int, seed: int = 0) -> np.ndarray:
    """Tables (n_tables, n_cells, n_actions) after ``episodes`` sequential episodes, with the
    same seed semantics as ``jaxbasin.learn.learn`` (so batch = 1 must agree exactly)."""
    key_init, seed32 = run_keys(seed)
    n_actions = task.n_actions
    q = np.array(init_tables(key_init, cfg, task.grid.n_cells, n_actions), np.float32)
    step = jax.jit(lambda st, a: decision_step(task.system, st, a, task.settings))
    cell = jax.jit(task.grid.cell_index)
    start = jax.jit(lambda u: initial_state(task.sampler.sample(u)))
    draw = jax.jit(lambda i: episode_randomness(seed32, i, task.sampler.n_uniforms,
                                                cfg.horizon, n_actions))
    alpha, gamma = np.float32(cfg.alpha), np.float32(cfg.gamma)
    schemes = [set(s) for s in cfg.reward_schemes]
    for e in range(episodes):
        u0, u_explore, a_random = (np.asarray(v) for v in draw(e))
        st = start(jnp.asarray(u0))
        for t in range(cfg.horizon):
            if int(st.status) != RUNNING:
                break
            s = int(cell(st.x))
            if e < cfg.seed_episodes and task.seed_policy is not None:
                a = int(task.seed_policy(st.x))
            elif u_explore[t] < cfg.explore:
                a = int(a_random[t])
            else:
                a = int(np.argmax(q[0, s]))
            st = step(st, jnp.asarray(a, jnp.int32))
            s2 = int(cell(st.x))
            status = int(st.status)
            for k, scheme in enumerate(schemes):
                r = np.float32(cfg.reward) if status in scheme else np.float32(0.0)
                future = np.float32(0.0) if status != RUNNING else q[k, s2].max()
                target = r + gamma * future
                q[k, s, a] = q[k, s, a] + alpha * (target - q[k, s, a])
    return q
