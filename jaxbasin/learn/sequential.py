"""Plain sequential Q-learning in NumPy: the test oracle for the batched engine.

One episode at a time, one decision at a time, one table update at a time — Algorithm 4.1
of the thesis written as directly as possible. It shares with the batched engine only what
defines the problem: the task's ``start``, ``step``, ``status``, ``cell`` and ``allowed``
(called per state, not vmapped) and the per-episode random numbers
(``jaxbasin.learn.rng``). The learning arithmetic (epsilon-greedy, TD target, update) and
the choice among allowed actions are NumPy float32 and plain Python.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.core.system import RUNNING
from jaxbasin.learn.config import QConfig
from jaxbasin.learn.qlearning import init_tables
from jaxbasin.learn.rng import run_keys, stream_uniform


def sequential_q_learning(task, cfg: QConfig, episodes: int, seed: int = 0) -> np.ndarray:
    """Tables (n_tables, n_cells, n_actions) after ``episodes`` sequential episodes, with the
    same seed semantics as ``jaxbasin.learn.learn`` (so batch = 1 must agree exactly)."""
    key_init, seed32 = run_keys(seed)
    n_actions = task.n_actions
    q = np.array(init_tables(key_init, cfg, task.n_cells, n_actions), np.float32)
    step = jax.jit(task.step)
    cell = jax.jit(task.cell)
    status_of = jax.jit(task.status)
    start = jax.jit(task.start)
    allowed = jax.jit(task.allowed) if task.allowed is not None else None
    seed_action = getattr(task, "seed_action", None)
    seed_action = jax.jit(seed_action) if seed_action is not None else None
    h = cfg.horizon
    streams = np.arange(2 * h + task.n_uniforms)
    draw = jax.jit(lambda i: stream_uniform(seed32, i, streams))
    alpha, gamma = np.float32(cfg.alpha), np.float32(cfg.gamma)
    schemes = [set(s) for s in cfg.reward_schemes]
    for e in range(episodes):
        u = np.asarray(draw(e))  # streams: t explore, h + t action, 2h + i start
        st = start(jnp.asarray(u[2 * h:]))
        for t in range(h):
            if int(status_of(st)) != RUNNING:
                break
            mask = [True] * n_actions if allowed is None else np.asarray(allowed(st))
            ok = [b for b in range(n_actions) if mask[b]]
            if not ok:
                break
            s = int(cell(st))
            if e < cfg.seed_episodes and seed_action is not None:
                a = int(seed_action(st))
            elif u[t] < cfg.explore:
                a = ok[min(int(u[h + t] * np.float32(len(ok))), len(ok) - 1)]
            else:
                a = max(ok, key=lambda b: (q[0, s, b], -b))  # first maximum, as argmax
            st = step(st, jnp.asarray(a, jnp.int32))
            s2 = int(cell(st))
            status = int(status_of(st))
            for k, scheme in enumerate(schemes):
                r = np.float32(cfg.reward) if status in scheme else np.float32(0.0)
                future = np.float32(0.0) if status != RUNNING else q[k, s2].max()
                target = r + gamma * future
                q[k, s, a] = q[k, s, a] + alpha * (target - q[k, s, a])
    return q
