"""Using the balance tables in a larger controller (thesis §6.3.1; docs/balance.md).

- ``constrained_epsilon_greedy`` (eq. 6.9): epsilon-greedy on any Q-table, whose greedy
  choice is restricted to the actions with a non-empty balance M entry when there is one;
- ``compound_q`` (eq. 6.10): ``Q_tot = Q_balance + Q_other``;
- ``balance_mask`` / ``balance_q``: the balance M / Q of a state in configuration i: an
  action is balanced when some subtask i -> j (j non-fall, j = i included) has a non-empty
  entry; ``Q_balance`` is the largest subtask value;
- ``verify_trajectory``: a designer's trajectory is balanced when each next state is
  reached from the previous one by some action (simulated, compared by cell) and every state
  lies in the balance basin (the union of the basins of the subtasks out of its
  configuration);
- ``recovery_rollout``: track a reference action sequence and switch to the greedy
  balance policy while the tracking error exceeds a bound.

Each has a plain sequential (NumPy / Python loop) twin, ``*_np``, that the tests compare
with.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.balance.subtasks import SubtaskTables


def constrained_epsilon_greedy(q, nonempty, p, explore, u):
    """Eq. 6.9 for a batch: actions (B,) int32.

    Args:
      q: (B, A) values of any Q-table at the states' cells.
      nonempty: (B, A) bool, M(s, a) ≠ ∅ of the balance tables (``balance_mask``).
      p: (B,) uniforms in [0, 1); the greedy branch is taken when p > explore.
      explore: ε in [0, 1].
      u: (B,) uniforms in [0, 1) for the random action (uniform over all A actions).
    """
    q = jnp.asarray(q)
    nonempty = jnp.asarray(nonempty, bool)
    n_actions = q.shape[-1]
    has = jnp.any(nonempty, axis=-1)
    constrained = jnp.argmax(jnp.where(nonempty, q, -jnp.inf), axis=-1)
    plain = jnp.argmax(q, axis=-1)
    greedy = jnp.where(has, constrained, plain)
    random = jnp.minimum((jnp.asarray(u) * n_actions).astype(jnp.int32), n_actions - 1)
    return jnp.where(jnp.asarray(p) > explore, greedy, random).astype(jnp.int32)


def constrained_epsilon_greedy_np(q, nonempty, p, explore, u) -> np.ndarray:
    """Eq. 6.9 as printed, one state at a time (the test's reference)."""
    q, nonempty = np.asarray(q, np.float64), np.asarray(nonempty, bool)
    out = []
    for row, ok, pb, ub in zip(q, nonempty, np.asarray(p), np.asarray(u), strict=True):
        n = len(row)
        if pb > explore and ok.any():
            best, a = -np.inf, -1
            for k in range(n):
                if ok[k] and row[k] > best:
                    best, a = row[k], k
        elif pb > explore:
            a = int(np.argmax(row))
        else:
            a = min(int(np.float32(ub) * np.float32(n)), n - 1)
        out.append(a)
    return np.asarray(out, np.int32)


def compound_q(q_balance, q_other):
    """Eq. 6.10: ``Q_tot = Q_balance + Q_other`` (any equal shapes)."""
    return jnp.asarray(q_balance) + jnp.asarray(q_other)


def epsilon_greedy(q, p, explore, u):
    """Plain epsilon-greedy on (B, A) values (eq. 4.3): greedy where p > explore."""
    return constrained_epsilon_greedy(q, jnp.zeros(jnp.shape(q), bool), p, explore, u)


def balance_mask(tables: SubtaskTables, config, base_cell) -> jax.Array:
    """(B, A) bool: some subtask ``config[b] -> j`` has M(cell, a) ≠ ∅ (the balance M of
    eq. 6.9). ``config``, ``base_cell``: (B,) int."""
    return _mask_from(tables.task, jnp.asarray(tables.m), jnp.atleast_1d(jnp.asarray(config)),
                      jnp.atleast_1d(jnp.asarray(base_cell)))


def balance_q(tables: SubtaskTables, config, base_cell) -> jax.Array:
    """(B, A): ``Q_balance`` = the largest Q of the subtasks out of ``config[b]`` at the
    cell (-inf where there is none)."""
    return _q_from(tables.task, jnp.asarray(tables.q), jnp.atleast_1d(jnp.asarray(config)),
                   jnp.atleast_1d(jnp.asarray(base_cell)))


def balance_basin(tables: SubtaskTables) -> np.ndarray:
    """(n_configs, n_base) bool: the balance basin per configuration, the union of the
    basins of its subtasks (single-transition balance, Proposition 6.1)."""
    from jaxbasin.balance.queries import subtask_basins

    task = tables.task
    basins = subtask_basins(tables)
    out = np.zeros((task.space.n_configs, task.n_base), bool)
    for k, (i, _) in enumerate(task.pairs):
        out[i] |= basins[k]
    return out


def _decide(task, inner, a):
    """One decision of the system from ``inner`` under action ``a`` (``task.steps`` time
    steps, no subtask logic): the state after it."""
    return jax.lax.fori_loop(0, task.steps, lambda _, s: task.modes.advance(s, a), inner)


def _cell_of(task, inner):
    return task.base_grid.cell_index(task.modes.features(inner))


def verify_trajectory(tables: SubtaskTables, trajectory) -> dict:
    """Verify a designer's trajectory (§6.3.1): ``trajectory`` is a batched system state
    (leading axis T, one state per decision). Returns NumPy arrays: ``cells`` (T,),
    ``configs`` (T,), ``in_basin`` (T,) the state's cell in the balance basin of its
    configuration, ``reachable`` (T-1,) some action takes state t into the cell and
    configuration of state t+1 in one decision, ``action`` (T-1,) the lowest such action
    (-1: none), ``balanced``: all of both."""
    task = tables.task
    acts = jnp.arange(task.n_actions, dtype=jnp.int32)

    def check(traj):
        cells = jax.vmap(lambda s: _cell_of(task, s))(traj)
        configs = jax.vmap(task.modes.config)(traj)
        head = jax.tree.map(lambda x: x[:-1], traj)
        nxt = jax.vmap(lambda s: jax.vmap(lambda a: _decide(task, s, a))(acts))(head)
        nc = jax.vmap(jax.vmap(lambda s: _cell_of(task, s)))(nxt)
        ncf = jax.vmap(jax.vmap(task.modes.config))(nxt)
        hit = (nc == cells[1:, None]) & (ncf == configs[1:, None])
        return cells, configs, hit

    run = _cached(("verify", id(task)), task, lambda: jax.jit(check))
    cells, configs, hit = (np.asarray(x) for x in run(trajectory))
    basin = balance_basin(tables)
    in_basin = basin[configs, cells]
    reachable = hit.any(axis=1)
    action = np.where(reachable, np.argmax(hit, axis=1), -1)
    return {"cells": cells, "configs": configs, "in_basin": in_basin,
            "reachable": reachable, "action": action,
            "balanced": bool(in_basin.all() and reachable.all())}


def verify_trajectory_np(tables: SubtaskTables, trajectory) -> dict:
    """``verify_trajectory`` one state and one action at a time, with the balance basin
    from the packed words by NumPy (the test's reference)."""
    task = tables.task
    one = jax.jit(lambda s, a: _decide(task, s, a))
    cell = jax.jit(lambda s: _cell_of(task, s))
    n = int(jax.tree.leaves(trajectory)[0].shape[0])
    states = [jax.tree.map(lambda x, t=t: x[t], trajectory) for t in range(n)]
    cells = [int(cell(s)) for s in states]
    configs = [int(task.modes.config(s)) for s in states]
    m = np.asarray(tables.m)
    in_basin = []
    for c, cf in zip(cells, configs, strict=True):
        ok = False
        for k, (i, _) in enumerate(task.pairs):
            if i == cf and np.any(m[task.rows(k)][c] != 0):
                ok = True
        in_basin.append(ok)
    reachable, action = [], []
    for t in range(n - 1):
        found = -1
        for a in range(task.n_actions):
            s2 = one(states[t], np.int32(a))
            if int(cell(s2)) == cells[t + 1] and int(task.modes.config(s2)) == configs[t + 1]:
                found = a
                break
        reachable.append(found >= 0)
        action.append(found)
    return {"cells": np.asarray(cells), "configs": np.asarray(configs),
            "in_basin": np.asarray(in_basin), "reachable": np.asarray(reachable, bool),
            "action": np.asarray(action), "balanced": all(in_basin) and all(reachable)}


def recovery_rollout(tables: SubtaskTables, inner, reference, ref_actions, bound: float):
    """Disturbance recovery (§6.3.1): from the system state ``inner``, follow
    ``ref_actions`` (T,) while the tracking error ``|features(x_t) - reference[t]|_inf``
    is at most ``bound``; above it, take the greedy action of the balance table
    (``Q_balance`` where Q-tables were learned, else the lowest action with a non-empty
    balance M, else the reference action). ``reference``: (T, d).

    Returns dict of NumPy arrays (T,): ``action``, ``switched`` (the balance policy
    acted), ``error``, ``config`` after each decision, ``fell`` (a fall configuration was
    reached at any time step up to then)."""
    task = tables.task
    use_q = tables.q is not None

    def build():
        fall_mask = task.space.fall_mask

        def balance_action(m, q, state):
            cfg = task.modes.config(state)[None]
            c = _cell_of(task, state)[None]
            mask = _mask_from(task, m, cfg, c)[0]
            if use_q:
                vals = jnp.where(mask, _q_from(task, q, cfg, c)[0], -jnp.inf)
            else:
                vals = jnp.where(mask, 0.0, -jnp.inf) - jnp.arange(task.n_actions) * 1e-6
            return jnp.argmax(vals).astype(jnp.int32), jnp.any(mask)

        def run(m, q, inner, reference, ref_actions, bound):
            def body(carry, xs):
                state, fell = carry
                ref, a_ref = xs
                err = jnp.max(jnp.abs(task.modes.features(state) - ref))
                a_bal, ok = balance_action(m, q, state)
                switch = (err > bound) & ok
                a = jnp.where(switch, a_bal, a_ref)

                def sub(c, _):
                    s, f = c
                    s = task.modes.advance(s, a)
                    return (s, f | ((task.modes.config(s) & fall_mask) != 0)), None

                (state, fell), _ = jax.lax.scan(sub, (state, fell), None, length=task.steps)
                return (state, fell), (a, switch, err, task.modes.config(state), fell)

            return jax.lax.scan(body, (inner, jnp.zeros((), bool)),
                                (reference, ref_actions))[1]

        return jax.jit(run)

    run = _cached(("recovery", id(task), use_q), task, build)
    q = jnp.zeros((1,), jnp.float32) if not use_q else jnp.asarray(tables.q)
    a, sw, err, cfg, fell = (np.asarray(x) for x in run(
        jnp.asarray(tables.m), q, inner, jnp.asarray(reference, jnp.float32),
        jnp.asarray(ref_actions, jnp.int32), jnp.float32(bound)))
    return {"action": a, "switched": sw, "error": err, "config": cfg, "fell": fell}


def recovery_rollout_np(tables: SubtaskTables, inner, reference, ref_actions,
                        bound: float) -> dict:
    """``recovery_rollout`` as a Python loop over decisions and time steps, with the
    balance choice from the NumPy tables (the test's reference)."""
    task = tables.task
    adv = jax.jit(task.modes.advance)
    feat = jax.jit(task.modes.features)
    cell = jax.jit(lambda s: _cell_of(task, s))
    m = np.stack([np.asarray(tables.m)[task.rows(k)] for k in range(task.n_subtasks)])
    q = None if tables.q is None else np.stack([np.asarray(tables.q)[task.rows(k)]
                                                for k in range(task.n_subtasks)])
    out = {k: [] for k in ("action", "switched", "error", "config", "fell")}
    state, fell = inner, False
    for t in range(len(ref_actions)):
        err = float(np.max(np.abs(np.asarray(feat(state)) - np.asarray(reference[t]))))
        cf, c = int(task.modes.config(state)), int(cell(state))
        best, a_bal = -np.inf, -1
        for a in range(task.n_actions):
            for k, (i, _) in enumerate(task.pairs):
                if i != cf or not np.any(m[k, c, a] != 0):
                    continue
                v = q[k, c, a] if q is not None else -a * 1e-6
                if v > best:
                    best, a_bal = v, a
        switch = err > bound and a_bal >= 0
        a = a_bal if switch else int(ref_actions[t])
        for _ in range(task.steps):
            state = adv(state, np.int32(a))
            fell = fell or bool(int(task.modes.config(state)) & task.space.fall_mask)
        for k, v in (("action", a), ("switched", switch), ("error", err),
                     ("config", int(task.modes.config(state))), ("fell", fell)):
            out[k].append(v)
    return {k: np.asarray(v) for k, v in out.items()}




_ROLLOUTS: dict = {}


def _cached(key, task, build):
    """A compiled function per ``key``, kept while ``task`` is the same object."""
    if key not in _ROLLOUTS or _ROLLOUTS[key][0] is not task:
        _ROLLOUTS[key] = (task, build())
    return _ROLLOUTS[key][1]


def policy_rollouts(tables: SubtaskTables, inners, q_other, rule: str, explore: float,
                    decisions: int, seed: int = 0) -> dict:
    """Roll out a policy from the P system states ``inners`` for ``decisions`` decisions
    and record falls (a fall configuration at any time step).

    ``rule``: ``"other"`` plain epsilon-greedy on ``q_other`` (n_base, A); ``"eq6.9"`` the
    balance-constrained selection on it (``constrained_epsilon_greedy`` with
    ``balance_mask``); ``"eq6.10"`` epsilon-greedy on ``Q_balance + q_other``
    (``compound_q``; needs Q-tables, -inf entries of Q_balance count as 0). Returns NumPy
    ``fell`` (P,) bool and ``balanced_choice`` (P,) the fraction of decisions whose action
    had a non-empty balance M entry."""
    if rule not in ("other", "eq6.9", "eq6.10"):
        raise ValueError(f"rule must be 'other', 'eq6.9' or 'eq6.10', got {rule!r}")
    if rule == "eq6.10" and tables.q is None:
        raise ValueError("rule 'eq6.10' needs the subtasks' Q-tables (learn_subtasks "
                         "with q_episodes > 0)")
    task = tables.task
    key = (id(task), rule, int(decisions))
    if key not in _ROLLOUTS or _ROLLOUTS[key][0] is not task:
        fall_mask = task.space.fall_mask

        def one(m_tab, q_tab, q_oth, inner, rng, eps):
            def body(carry, t):
                state, fell, good = carry
                cfg = task.modes.config(state)[None]
                c = _cell_of(task, state)[None]
                mask = _mask_from(task, m_tab, cfg, c)
                other = q_oth[c]
                p, u = jax.random.uniform(jax.random.fold_in(rng, t), (2,))
                if rule == "other":
                    a = epsilon_greedy(other, p[None], eps, u[None])[0]
                elif rule == "eq6.9":
                    a = constrained_epsilon_greedy(other, mask, p[None], eps, u[None])[0]
                else:
                    qb = _q_from(task, q_tab, cfg, c)
                    a = epsilon_greedy(compound_q(jnp.where(jnp.isfinite(qb), qb, 0.0),
                                                  other), p[None], eps, u[None])[0]
                good = good + mask[0, a].astype(jnp.float32)

                def sub(cr, _):
                    s, f = cr
                    s = task.modes.advance(s, a)
                    return (s, f | ((task.modes.config(s) & fall_mask) != 0)), None

                (state, fell), _ = jax.lax.scan(sub, (state, fell), None, length=task.steps)
                return (state, fell, good), None

            init = (inner, jnp.zeros((), bool), jnp.zeros((), jnp.float32))
            (_, fell, good), _ = jax.lax.scan(body, init, jnp.arange(decisions))
            return fell, good / decisions

        fn = jax.jit(jax.vmap(one, in_axes=(None, None, None, 0, 0, None)))
        _ROLLOUTS[key] = (task, fn)
    fn = _ROLLOUTS[key][1]
    p = int(jax.tree.leaves(inners)[0].shape[0])
    rngs = jax.random.split(jax.random.PRNGKey(seed), p)
    q_tab = jnp.zeros((1,), jnp.float32) if tables.q is None else jnp.asarray(tables.q)
    fell, good = fn(jnp.asarray(tables.m), q_tab, jnp.asarray(q_other, jnp.float32), inners,
                    rngs, jnp.float32(explore))
    return {"fell": np.asarray(fell), "balanced_choice": np.asarray(good)}


def _mask_from(task, m, config, base_cell):
    m = task.start_rows(m)
    first = jnp.asarray(np.asarray([i for i, _ in task.pairs]))
    out_of = first[:, None] == config[None, :]
    nonempty = jnp.any(m[:, base_cell] != 0, axis=-1)
    return jnp.any(nonempty & out_of[:, :, None], axis=0)


def _q_from(task, q, config, base_cell):
    q = task.start_rows(q)
    first = jnp.asarray(np.asarray([i for i, _ in task.pairs]))
    out_of = first[:, None] == config[None, :]
    return jnp.max(jnp.where(out_of[:, :, None], q[:, base_cell], -jnp.inf), axis=0)


__all__ = ["balance_basin", "balance_mask", "balance_q", "compound_q",
           "constrained_epsilon_greedy", "constrained_epsilon_greedy_np", "epsilon_greedy",
           "policy_rollouts", "recovery_rollout", "recovery_rollout_np",
           "verify_trajectory", "verify_trajectory_np"]
