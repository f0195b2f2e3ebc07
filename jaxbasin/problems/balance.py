"""Balance as contact modes (thesis §6.3; docs/balance.md) for any system whose ``Problem``
declares a ``BalancePlan`` (``balance=...``): its subtask task, its named configuration
sequences, learning defaults and the §6.3.1 demonstration (a designer's trajectory and a
push). ``run_balance(problem, ...)`` is what ``jaxbasin balance SYSTEM`` does, callable
from Python: learn the subtasks, answer the sequences with evidence, run the
demonstrations, draw the figures and write ``balance.json``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from jaxbasin.balance.evidence import Search
from jaxbasin.core.jsonio import write_json

#: The evidence's default search: every action sequence of the first ``DEFAULT_DEPTH``
#: decisions, each followed by each of ``DEFAULT_CONTINUATIONS``.
DEFAULT_DEPTH = 3
DEFAULT_CONTINUATIONS = ("hold", "guided")


@dataclass(frozen=True)
class BalancePlan:
    """How ``jaxbasin balance`` runs a system (the system's name and description are its
    ``Problem``'s).

    Args:
      make_task: ``make_task(counts) -> ModeTask``; ``counts`` None: the default cells.
      sequences: named configuration sequences (labels), answered by default.
      episodes, horizon, batch: learning defaults (episodes over all subtasks together).
      demo_config: the configuration the §6.3.1 rollouts start in.
      demo_start: ``demo_start(task) -> state``: the designer trajectory's first state.
      demo_action: the designer's action (held every decision); ``demo_decisions``.
      push: ``push(state) -> state``: the disturbance; ``bound``: the tracking-error bound.
      axis_labels, axes: which base-grid axes the basin figure shows, and their names.
      q_episodes: default Q-learning episodes (0: no Q-tables, eq. 6.10 skipped).
    """

    make_task: Callable
    sequences: dict
    episodes: int
    horizon: int
    demo_config: str
    demo_start: Callable
    demo_action: int
    push: Callable
    bound: float
    batch: int = 1024
    demo_decisions: int = 12
    axes: tuple = (0, 1)
    axis_labels: tuple = ("x0", "x1")
    q_episodes: int = 0
    extra: dict = field(default_factory=dict)


def parse_counts(text: str) -> tuple[int, ...]:
    """Cells per axis from ``--grid`` text such as ``8,6,6,6`` (ValueError otherwise)."""
    try:
        vals = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"--grid must be comma-separated cell counts, got {text!r}") from None
    if any(v < 1 for v in vals):
        raise ValueError(f"--grid counts must be positive, got {text!r}")
    return vals


def evidence_search(kind: str = "exhaustive", depth: int = DEFAULT_DEPTH,
                    continuations: str | Sequence = DEFAULT_CONTINUATIONS,
                    tries: int = 16) -> Search:
    """The evidence's search family (``jaxbasin.balance.evidence.Search``): ``kind``
    "exhaustive" (every action sequence of the first ``depth`` decisions, each followed by
    each of ``continuations``: "hold", "guided", "random" or action indices, a sequence or
    comma-separated text) or "random" (``tries`` random / table-guided sequences)."""
    if kind == "random":
        return Search.randomized(tries)
    if kind != "exhaustive":
        raise ValueError(f"search must be 'exhaustive' or 'random', got {kind!r}")
    if isinstance(continuations, str):
        continuations = continuations.split(",")
    conts = tuple(c if isinstance(c, int) else int(c) if c.strip().isdigit() else c.strip()
                  for c in continuations if isinstance(c, int) or c.strip())
    return Search.exhaustive(depth, conts)


def run_balance(problem, *, sequence: str | None = None, episodes: int | None = None,
                q_episodes: int | None = None, horizon: int | None = None,
                grid: Sequence[int] | None = None, states: int = 64,
                search: str = "exhaustive", depth: int = DEFAULT_DEPTH,
                continuations: str | Sequence = DEFAULT_CONTINUATIONS, tries: int = 16,
                seed: int = 0, out=None, figures: bool = True, demos: bool = True,
                log: Callable[[str], None] | None = None) -> dict:
    """``jaxbasin balance SYSTEM`` for ``problem`` (a ``Problem`` with a ``BalancePlan``):
    learn the M-tables of all subtasks in one batched run, answer ``sequence`` (labels such
    as ``xxo,oxo,xxo``; None: the plan's named sequences) with Algorithm 6.1 and check each
    answer by direct simulation from ``states`` sampled states (``evidence_search``), run
    the §6.3.1 demonstrations (``demos``), draw the figures (``figures``) and write
    ``balance.json`` into ``out`` (default ``runs/balance-<name>``).

    ``episodes``, ``q_episodes``, ``horizon``, ``grid`` (cells per axis of the subtasks'
    grid): None for the plan's defaults. ``log(text)`` is told what runs. Returns the JSON
    as a dict (with ``figures``, the PNG paths, and ``json``, the file's path)."""
    plan = problem.balance
    if plan is None:
        raise ValueError(f"{problem.name} has no balance plan (Problem.balance is not set)")
    counts = tuple(int(c) for c in grid) if grid is not None else None
    task = plan.make_task(counts)
    if counts is not None and len(counts) != task.base_grid.ndim:
        raise ValueError(f"--grid needs {task.base_grid.ndim} counts for {problem.name}, got "
                         f"{len(counts)}")
    if sequence:
        task.space.parse_sequence(sequence)  # ValueError before anything is learned
        sequences = {"requested": sequence}
    else:
        sequences = plan.sequences
    family = evidence_search(search, depth, continuations, tries)
    episodes = episodes or plan.episodes
    horizon = horizon or plan.horizon
    q_episodes = plan.q_episodes if q_episodes is None else q_episodes
    say = log or (lambda s: None)
    say(f"learning {task.n_subtasks} subtasks of {problem.name} ({task.n_base} cells each, "
        f"{episodes} M episodes, {q_episodes} Q episodes, horizon {horizon}) ...")
    tables, data = _learn_and_answer(task, sequences, episodes, horizon, plan.batch,
                                     q_episodes, states, tries, seed, family)
    result = _result(problem.name, task, data)
    if demos:
        say("§6.3.1 demonstrations ...")
        result.update(_demonstrations(plan, task, tables, seed))
    out_dir = Path(out or f"runs/balance-{problem.name}")
    out_dir.mkdir(parents=True, exist_ok=True)
    result["figures"] = _figures(problem.name, plan, task, tables, data, result, out_dir) \
        if figures else []
    write_json(out_dir / "balance.json", result)
    result["json"] = str(out_dir / "balance.json")
    return result


def _learn_and_answer(task, sequences, episodes, horizon, batch, q_episodes, states, tries,
                      seed, family):
    from jaxbasin.balance.run import learn_and_answer

    return learn_and_answer(task, sequences, episodes, horizon, batch=batch,
                            q_episodes=q_episodes, n_states=states, tries=tries, seed=seed,
                            search=family)


def _result(name: str, task, data: dict) -> dict:
    """The JSON's head: the system, how labels read, the fall configurations, the grid's
    edges, ``data`` (``learn_and_answer``'s), and the first sequence's answer on top."""
    import numpy as np

    space = task.space
    out = {"system": name, "labels": "x closed, o open; contacts in the order "
           + ", ".join(space.names[k] for k in space.order)
           if space.names else "x closed, o open",
           "fall_configurations": [space.label(b) for b in space.falls],
           "grid_edges": [np.asarray(e).round(6).tolist() for e in task.base_grid.edges],
           **data}
    first = data["sequences"][0]
    out.update({"sequence": first["sequence"], "possible": first["possible"],
                "cells": first["cells"], "cell_centres": first["cell_centres"],
                "evidence": first["evidence"]})
    return out


def _demonstrations(plan: BalancePlan, task, tables, seed: int) -> dict:
    """§6.3.1: ``uses`` (fall rates of eq. 6.9 / 6.10 from the plan's ``demo_config``) and
    ``trajectory`` (the designer's trajectory verified, then tracked after the push)."""
    import numpy as np

    from jaxbasin.balance import run as br

    uses = br.uses_demo(tables, task.space.parse(plan.demo_config), seed=seed)
    trajectory = br.trajectory_demo(
        tables, plan.demo_start(task), np.full(plan.demo_decisions, plan.demo_action),
        plan.push, plan.bound)
    return {"uses": uses, "trajectory": trajectory}


def _figures(name: str, plan: BalancePlan, task, tables, data: dict, result: dict,
             out_dir: Path) -> list[str]:
    """graph.png, basins.png (on the plan's ``axes``), evidence.png and, with the
    demonstrations, uses.png; returns their paths."""
    from jaxbasin.balance import run as br
    from jaxbasin.plots import balance as pb
    from jaxbasin.plots.figures import save_figure

    edges = task.base_grid.edges
    a, b = plan.axes
    extent = (float(edges[a][0]), float(edges[a][-1]), float(edges[b][0]),
              float(edges[b][-1]))
    proj = br.basin_projections(tables, plan.axes)
    figs = [(pb.plot_configuration_graph(data["subtasks"], f"{name}: subtasks, "
                                         "basin cells / start cells"), "graph.png"),
            (pb.plot_subtask_basins(proj, data["subtasks"], extent, plan.axis_labels),
             "basins.png"),
            (pb.plot_evidence(data["sequences"]), "evidence.png")]
    if "uses" in result:
        figs.append((pb.plot_uses(result["uses"], result["trajectory"]), "uses.png"))
    return [save_figure(f, out_dir, fname) for f, fname in figs]


__all__ = ["DEFAULT_CONTINUATIONS", "DEFAULT_DEPTH", "BalancePlan", "evidence_search",
           "parse_counts", "run_balance"]
