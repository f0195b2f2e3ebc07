"""Evidence for the tables' answers by direct simulation (issue item 4; docs/balance.md).

For a configuration sequence, sample states of its first configuration; the tables call a
state *possible* when its cell lies in the sequence's first reduced basin
(``queries.check_configurations``), else *impossible*. For each sampled state a
randomized search runs ``tries`` action sequences by direct simulation (vmapped over states
and tries): half of them uniformly random actions, half guided by the tables (uniform among
the actions whose M entry meets the current subtask's reduced goal, uniform among all where
none does). A try *realises* the sequence when it runs through every transition of the
sequence in order, each within ``horizon`` decisions (the subtasks' own semantics:
``ModeTask.step``; a keep lasts ``keep_decisions`` decisions). The search is a lower bound
on realisability: an impossible state that no try realises may still be realisable by a
sequence the search did not draw, and the number of tries is part of the report.

Precision of "possible": realised_possible / checked_possible; the rate at which
"impossible" states are realised anyway: realised_impossible / checked_impossible.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.balance.queries import SequenceAnswer
from jaxbasin.balance.subtasks import SubtaskTables
from jaxbasin.learn import bitset
from jaxbasin.systems.base import GOAL, RUNNING

_RUNNERS: dict = {}


#: Sequences are padded to this many subtasks, so that one compiled search serves them all.
MAX_SUBTASKS = 4


def _runner(task, length: int, tries: int, horizon: int):
    """The compiled search of ``realise`` (cached per task, padded length, tries, horizon):
    the sequence's subtasks ``ks_arr`` (length,) and their number ``n_sub`` are
    arguments."""
    key = (id(task), length, tries, horizon)
    if key in _RUNNERS and _RUNNERS[key][0] is task:
        return _RUNNERS[key][1]
    n_actions = task.n_actions

    def one(m, goals, ks_arr, n_sub, inner, key, guide):
        state = task.begin(inner, ks_arr[0])

        def body(carry, t):
            st, n, d, done = carry
            u = jax.random.uniform(jax.random.fold_in(key, t), (n_actions,))
            hits = bitset.intersects(m[task.cell(st)], goals[n])                    # (A,)
            ok = hits & guide
            a = jnp.argmax(jnp.where(jnp.any(ok), jnp.where(ok, u, -1.0), u)).astype(jnp.int32)
            live = (st.status == RUNNING) & (done == 0)
            st2 = task.step(st, a)
            st2 = jax.tree.map(lambda x, y: jnp.where(live, x, y), st2, st)
            d = d + live.astype(jnp.int32)
            goal = live & (st2.status == GOAL)
            last = n == n_sub - 1
            done = jnp.where(goal & last, 1, done)
            bad = live & (st2.status != RUNNING) & (st2.status != GOAL)
            timeout = live & (st2.status == RUNNING) & (d >= horizon)
            done = jnp.where(bad | timeout, -1, done)
            handed = task.begin(st2.inner, ks_arr[jnp.minimum(n + 1, n_sub - 1)])
            go_on = goal & ~last
            st2 = jax.tree.map(lambda x, y: jnp.where(go_on, x, y), handed, st2)
            n = jnp.where(go_on, n + 1, n)
            d = jnp.where(go_on, 0, d)
            return (st2, n, d, done), None

        init = (state, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32),
                jnp.where(state.status == RUNNING, 0, -1).astype(jnp.int32))
        (_, _, _, done), _ = jax.lax.scan(body, init, jnp.arange(length * horizon))
        return done == 1

    def run(m, goals, ks_arr, n_sub, inners, keys, guide):
        def per_state(s, kk):
            return jax.vmap(lambda k1, g: one(m, goals, ks_arr, n_sub, s, k1, g))(kk, guide)

        return jax.vmap(per_state)(inners, keys)

    fn = jax.jit(run)
    _RUNNERS[key] = (task, fn)
    return fn


def realise(tables: SubtaskTables, answer: SequenceAnswer, inners, tries: int,
            horizon: int, seed: int = 0, guided: bool = True) -> np.ndarray:
    """(P,) int: how many of ``tries`` searches realise the sequence from each of the P
    system states ``inners`` (a batched state), see the module docstring; with ``guided``
    the odd-numbered tries follow the tables, the others are uniformly random."""
    task = tables.task
    n_sub = len(answer.subtasks)
    length = max(MAX_SUBTASKS, n_sub)
    m = jnp.asarray(tables.m)
    goals = [jnp.asarray(answer.goal_red(n)) for n in range(n_sub)]
    goals = jnp.stack(goals + [goals[-1]] * (length - n_sub))                  # (L, W)
    ks = list(answer.subtasks) + [answer.subtasks[-1]] * (length - n_sub)
    p = int(jax.tree.leaves(inners)[0].shape[0])
    keys = jax.random.split(jax.random.PRNGKey(seed), p * tries).reshape(p, tries, -1)
    guide = (jnp.arange(tries) % 2 == 1) if guided else jnp.zeros((tries,), bool)
    fn = _runner(task, length, int(tries), int(horizon))
    return np.asarray(fn(m, goals, jnp.asarray(ks, jnp.int32), jnp.asarray(n_sub, jnp.int32),
                         inners, keys, guide)).sum(axis=1)


_SAMPLERS: dict = {}


def sample_states(tables: SubtaskTables, config: int, n: int, seed: int = 0):
    """``n`` system states of configuration ``config`` from the subtasks' start sampler,
    and their base cells (n,) (NumPy)."""
    task = tables.task
    if id(task) not in _SAMPLERS or _SAMPLERS[id(task)][0] is not task:
        def draw(u, config):
            inners = jax.vmap(lambda uu: task.modes.sample(uu, config))(u)
            cells = jax.vmap(lambda s: task.base_grid.cell_index(task.modes.features(s)))(
                inners)
            return inners, cells

        _SAMPLERS[id(task)] = (task, jax.jit(draw))
    u = jax.random.uniform(jax.random.PRNGKey(seed), (n, task.modes.n_uniforms))
    inners, cells = _SAMPLERS[id(task)][1](u, jnp.int32(config))
    return inners, np.asarray(cells)


def sequence_evidence(tables: SubtaskTables, answer: SequenceAnswer, n_states: int,
                      tries: int, horizon: int, seed: int = 0, pool: int | None = None
                      ) -> dict:
    """Sample up to ``n_states`` states the tables call possible and as many they call
    impossible (from ``pool`` draws of the first configuration, default 8 × n_states),
    search each by ``realise``; returns the issue's ``evidence`` dict: ``checked_possible``,
    ``realised_possible``, ``checked_impossible``, ``realised_impossible``, the rates, and
    the search budget (``tries``, ``horizon``)."""
    space = tables.task.space
    first = space.parse(answer.sequence[0])
    pool = 8 * n_states if pool is None else pool
    inners, cells = sample_states(tables, first, pool, seed)
    possible_cell = np.zeros(tables.task.n_base, bool)
    possible_cell[answer.cells] = True
    says = possible_cell[cells]
    out = {"tries": int(tries), "horizon": int(horizon), "pool": int(pool)}
    for name, sel in (("possible", says), ("impossible", ~says)):
        idx = np.flatnonzero(sel)[:n_states]
        if idx.size:
            chosen = jax.tree.map(lambda x, i=idx: x[jnp.asarray(i)], inners)
            hits = realise(tables, answer, chosen, tries, horizon, seed + 1)
            realised = int(np.sum(hits > 0))
        else:
            realised = 0
        out[f"checked_{name}"] = int(idx.size)
        out[f"realised_{name}"] = realised
        out[f"rate_{name}"] = realised / idx.size if idx.size else None
    return out
