"""The balance experiment as plain data (thesis §6.3; docs/balance.md): learn the subtasks,
summarise them, answer configuration sequences with evidence, and demonstrate the §6.3.1
uses. ``jaxbasin.problems.balance.run_balance`` (``jaxbasin balance``, and through it
``benchmarks/balance.py``) calls these; the figures (``jaxbasin.plots.balance``) take
their output.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.balance import evidence as ev
from jaxbasin.balance import policies
from jaxbasin.balance.queries import check_configurations, subtask_basins
from jaxbasin.balance.subtasks import ModeTask, SubtaskTables, learn_subtasks


def start_cells(tables: SubtaskTables, n: int = 4096, seed: int = 0) -> np.ndarray:
    """(n_configs, n_base) bool: cells that ``n`` sampled starts of each non-fall
    configuration fall in (the start regions as the cells see them)."""
    task = tables.task
    out = np.zeros((task.space.n_configs, task.n_base), bool)
    for c in task.space.non_fall:
        _, cells = ev.sample_states(tables, c, n, seed)
        out[c, cells] = True
    return out


def subtask_summary(tables: SubtaskTables, starts: np.ndarray | None = None) -> list:
    """One dict per subtask: ``index``, ``label`` ('xxo->oxo'), ``from``/``to`` labels,
    ``basin_cells`` (cells in its basin: start cells and cells its episodes passed through),
    ``start_cells`` (cells the sampled starts of its region fall in), ``basin_start_cells``
    (the basin's cells among those),
    and ``q_basin_cells`` (max Q > eps) where Q-tables were learned."""
    task = tables.task
    basins = subtask_basins(tables)
    starts = start_cells(tables) if starts is None else starts
    out = []
    for k, (i, j) in enumerate(task.pairs):
        row = {"index": k, "label": task.space.transition_label(k),
               "from": task.space.label(i), "to": task.space.label(j),
               "keep": i == j, "basin_cells": int(basins[k].sum()),
               "start_cells": int(starts[i].sum()),
               "basin_start_cells": int((basins[k] & starts[i]).sum())}
        if tables.q is not None:
            row["q_basin_cells"] = int((tables.q_of(k).max(axis=-1) > tables.eps).sum())
        out.append(row)
    return out


def basin_projections(tables: SubtaskTables, axes=(0, 1)) -> np.ndarray:
    """(K, n_a, n_b): per subtask, the fraction of the other axes' cells in its basin, on
    the base grid's axes ``axes`` (for drawing)."""
    task = tables.task
    shape = task.base_grid.shape
    b = subtask_basins(tables).reshape((task.n_subtasks,) + shape).astype(float)
    other = tuple(1 + a for a in range(len(shape)) if a not in axes)
    proj = b.mean(axis=other)
    if axes[0] > axes[1]:
        proj = np.swapaxes(proj, 1, 2)
    return proj


def answer_sequences(tables: SubtaskTables, sequences: dict, n_states: int = 64,
                     tries: int = 16, horizon: int = 16, seed: int = 0,
                     search: ev.Search | None = None) -> list:
    """Answer each named configuration sequence (Algorithm 6.1) and gather its evidence
    (``evidence.sequence_evidence`` with the ``search`` family, or without one the
    randomized search of ``tries`` sequences). Returns one dict per sequence: ``name``,
    ``sequence``, ``subtasks`` (labels), ``possible``, ``cells`` (base cells of the first
    configuration from which it is possible), ``cell_centres`` (their centres on the base
    grid), ``reduced_goal_cells`` per subtask, and ``evidence``."""
    centres = tables.task.base_grid.centres()
    out = []
    for name, seq in sequences.items():
        ans = check_configurations(tables, seq)
        evd = ev.sequence_evidence(tables, ans, n_states, tries, horizon, seed,
                                   search=search)
        out.append({
            "name": name, "sequence": ",".join(ans.sequence),
            "subtasks": [tables.task.space.transition_label(k) for k in ans.subtasks],
            "possible": ans.possible, "cells": [int(c) for c in ans.cells],
            "cell_centres": centres[ans.cells].round(4).tolist(),
            "reduced_goal_cells": [int(g.sum()) for g in ans.result.goal_red],
            "empty_at": ans.result.empty_at, "evidence": evd})
    return out


def uses_demo(tables: SubtaskTables, config: int, n_starts: int = 256, decisions: int = 12,
              explore: float = 0.1, seed: int = 0) -> dict:
    """§6.3.1 on sampled starts of ``config``: fall rates of epsilon-greedy on a
    balance-blind table ``Q_other`` (uniform random values), of the same table under the
    balance constraint (eq. 6.9) and, with Q-tables, of ``Q_balance + Q_other``
    (eq. 6.10)."""
    task = tables.task
    inners, _ = ev.sample_states(tables, config, n_starts, seed)
    q_other = np.asarray(jax.random.uniform(jax.random.PRNGKey(seed + 7),
                                            (task.n_base, task.n_actions)))
    rules = ["other", "eq6.9"] + (["eq6.10"] if tables.q is not None else [])
    out = {"config": task.space.label(config), "starts": n_starts, "decisions": decisions,
           "explore": explore}
    for rule in rules:
        r = policies.policy_rollouts(tables, inners, q_other, rule, explore, decisions, seed)
        out[rule] = {"fall_rate": float(r["fell"].mean()),
                     "balanced_choice": float(r["balanced_choice"].mean())}
    return out


def trajectory_demo(tables: SubtaskTables, inner, ref_actions, push, bound: float) -> dict:
    """A designer's trajectory: the decisions of ``ref_actions`` from ``inner``, verified
    (``verify_trajectory``); then the same references tracked from ``inner`` with the
    features' velocity pushed by ``push`` (added to the system state by the caller's
    ``push(inner)``), once without switching (bound = inf) and once switching to the
    balance table above ``bound`` (``recovery_rollout``)."""
    task = tables.task
    acts = jnp.asarray(ref_actions, jnp.int32)

    def body(s, a):
        s2 = jax.lax.fori_loop(0, task.steps, lambda _, x: task.modes.advance(x, a), s)
        return s2, s2

    _, traj = jax.jit(lambda s: jax.lax.scan(body, s, acts))(inner)
    traj = jax.tree.map(lambda a, b: jnp.concatenate([a[None], b]), inner, traj)
    ver = policies.verify_trajectory(tables, traj)
    feats = np.asarray(jax.jit(jax.vmap(task.modes.features))(traj))
    pushed = push(inner)
    plain = policies.recovery_rollout(tables, pushed, feats[:-1], acts, np.inf)
    rec = policies.recovery_rollout(tables, pushed, feats[:-1], acts, bound)
    return {"verify": {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                       for k, v in ver.items()},
            "reference_features": feats.tolist(), "bound": bound,
            "tracking": {k: v.tolist() for k, v in plain.items()},
            "recovery": {k: v.tolist() for k, v in rec.items()}}


def learn_and_answer(task: ModeTask, sequences: dict, episodes: int, horizon: int,
                     batch: int = 1024, q_episodes: int = 0, n_states: int = 64,
                     tries: int = 16, seed: int = 0, search: ev.Search | None = None
                     ) -> tuple[SubtaskTables, dict]:
    """Learn, summarise and answer (``jaxbasin balance``'s JSON without the demos): returns
    the tables and a dict with ``subtasks``, ``sequences``, ``timings``, ``sizes``."""
    t0 = time.perf_counter()
    tables = learn_subtasks(task, episodes, horizon, batch=batch, seed=seed,
                            q_episodes=q_episodes)
    t1 = time.perf_counter()
    summary = subtask_summary(tables)
    answers = answer_sequences(tables, sequences, n_states, tries, horizon, seed, search)
    t2 = time.perf_counter()
    data = {"subtasks": summary, "sequences": answers,
            "sizes": {"subtasks": task.n_subtasks, "base_cells": task.n_base,
                      "actions": task.n_actions, "m_episodes": tables.m_episodes,
                      "q_episodes": tables.q_episodes, "horizon": horizon,
                      "m_table_bytes": int(tables.m.nbytes)},
            "timings": {"learn_s": t1 - t0, "m_loop_s": tables.m_seconds,
                        "m_compile_s": tables.m_compile_seconds,
                        "q_loop_s": tables.q_seconds, "answers_s": t2 - t1}}
    return tables, data
