"""Viability kernels of the registered problems: the generic part of
``jaxbasin viability SYSTEM`` (docs/viability.md).

A system offers the command with a ``ViabilityPlan`` on its ``Problem`` (``viability=``):
its one-step map ``transition(s, a) -> (s_next, failed)`` (a pure JAX function of one state
point and one action point), its grids (``grids(n_states, n_actions)``, None: the defaults,
vibly's demo grids for vibly's models) and the kernel conventions it is read with
(``jaxbasin.transitions.viability.Conventions``). ``run_viability`` evaluates the map on
every grid pair in one batch, computes the viable set, the kernel and the measure, and
``write_viability`` writes

    kernel.npz     vibly's names: s_grid_0.., a_grid_0.., Q_map, Q_F, s_next (the raw
                   successor), Q_V, kernel (S_V), S_M, Q_on_grid
    summary.json   settings (grids, conventions, precision), sizes, compile_s, map_s and
                   transitions_per_s (compilation excluded), the kernel's size, the load
    viability.png  the viable set over state x action, the kernel and the measure beside it
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from jaxbasin.problems.checks import positive_int
from jaxbasin.problems.problem import CommandPlan, Option
from jaxbasin.transitions.viability import (
    BIN_RULES,
    OUTSIDE_RULES,
    VIBLY,
    Conventions,
    GridMap,
    ViabilityKernel,
    grid_map,
    iou,
    viability_kernel,
)

KERNEL_FILE = "kernel.npz"
SUMMARY_FILE = "summary.json"
FIGURE_FILE = "viability.png"


@dataclass(frozen=True)
class ViabilityRun:
    """One kernel computation: the grid map, the kernel, vibly's arrays (``arrays``, as
    ``kernel.npz`` holds them) and the summary (``summary.json``)."""

    gmap: GridMap
    kernel: ViabilityKernel
    arrays: dict
    summary: dict


def run_viability_command(problem, args) -> int:
    """``jaxbasin viability SYSTEM``: the kernel on ``--states``/``--actions`` grid points
    with the plan's conventions (``--outside``, ``--bins`` override them), written to
    ``--out``; one line, or the summary as JSON with ``--json``."""
    plan = problem.plan("viability")
    conventions = Conventions(bins=args.bins or plan.conventions.bins,
                              outside=args.outside or plan.conventions.outside,
                              exact_hit=plan.conventions.exact_hit,
                              start=plan.conventions.start)
    out = Path(args.out or f"runs/viability-{problem.name}")
    run = run_viability(problem, args.states, args.actions, conventions)
    write_viability(run, out, plan.labels)
    s = run.summary
    if args.json:
        print(json.dumps(s))
    else:
        print(f"{problem.name}: {s['pairs']:,} pairs in {s['map_s']:.2f} s "
              f"({s['transitions_per_s']:,.0f} transitions/s, compiled in "
              f"{s['compile_s']:.1f} s); kernel {s['kernel_states']} of {s['states_total']} "
              f"states, {s['viable_pairs']:,} viable pairs, {s['failed_pairs']:,} failed "
              f"-> {out}")
    return 0


@dataclass(frozen=True)
class ViabilityPlan(CommandPlan):
    """How ``jaxbasin viability`` runs a problem (module docstring). ``transition(s, a)
    -> (s_next (d,), failed ())``: the one-step map, pure JAX; ``grids(n_states,
    n_actions) -> (states, actions)``: tuples of 1-D grid axes (None arguments: the
    defaults); ``conventions``: the kernel's (``Conventions``); ``float64``: evaluate the
    map in double precision; ``labels``: (state axis, action axis) for figures;
    ``reference``: where the defaults come from. Build one with ``viability_plan``."""

    run: Callable = run_viability_command
    transition: Callable | None = None
    grids: Callable | None = None
    conventions: Conventions = VIBLY
    float64: bool = True
    labels: tuple[str, str] = ("state", "action")
    reference: str = ""
    settings: dict = field(default_factory=dict)


def viability_plan(transition: Callable, grids: Callable, *,
                   conventions: Conventions = VIBLY, float64: bool = True,
                   labels: tuple[str, str] = ("state", "action"), reference: str = "",
                   settings: dict | None = None, help: str = "",
                   summary: str = "") -> ViabilityPlan:
    """A ``ViabilityPlan`` with the options ``--states N`` and ``--actions M`` (grid points
    of the state and action axis; defaults: the plan's grids)."""
    states, actions = grids(None, None)
    n_s = "x".join(str(g.size) for g in states)
    n_a = "x".join(str(g.size) for g in actions)
    options = (
        Option(("--states",), {"type": positive_int, "default": None, "metavar": "N",
                               "help": f"grid points of the state axis (default {n_s})"}),
        Option(("--actions",), {"type": positive_int, "default": None, "metavar": "M",
                                "help": f"grid points of the action axis (default {n_a})"}),
    )
    return ViabilityPlan(transition=transition, grids=grids, conventions=conventions,
                         float64=float64, labels=labels, reference=reference,
                         settings=dict(settings or {}), help=help, summary=summary,
                         options=options)


def run_viability(problem, n_states: int | None = None, n_actions: int | None = None,
                  conventions: Conventions | None = None, chunk: int = 1 << 16
                  ) -> ViabilityRun:
    """The kernel of ``problem`` (a ``Problem`` with a viability plan, or a registered
    problem's name) on its grids with ``n_states`` / ``n_actions`` points (None: the plan's
    defaults) under ``conventions`` (None: the plan's). Nothing is written."""
    from jaxbasin.problems import registry

    if isinstance(problem, str):
        problem = registry.get_with_plan(problem, "viability")
    plan = problem.plan("viability")
    conventions = plan.conventions if conventions is None else conventions
    states, actions = plan.grids(n_states, n_actions)
    gmap = grid_map(plan.transition, states, actions, float64=plan.float64, chunk=chunk)
    kernel = viability_kernel(gmap, conventions)
    arrays = {**{f"s_grid_{k}": g for k, g in enumerate(gmap.states)},
              **{f"a_grid_{k}": g for k, g in enumerate(gmap.actions)},
              "Q_map": kernel.Q_map, "Q_F": kernel.Q_F, "s_next": gmap.s_next,
              "Q_V": kernel.Q_V, "kernel": kernel.kernel, "S_M": kernel.measure,
              "Q_on_grid": kernel.Q_on_grid}
    summary = {
        "system": problem.name, "reference": plan.reference,
        "states": [{"points": int(g.size), "low": float(g[0]), "high": float(g[-1])}
                   for g in gmap.states],
        "actions": [{"points": int(g.size), "low": float(g[0]), "high": float(g[-1])}
                    for g in gmap.actions],
        "conventions": conventions.as_dict(), "float64": plan.float64,
        "settings": plan.settings, "pairs": gmap.pairs,
        "states_total": int(np.prod(gmap.s_shape)),
        "compile_s": gmap.compile_s, "map_s": gmap.map_s,
        "transitions_per_s": gmap.transitions_per_s, "kernel_s": kernel.seconds,
        "iterations": kernel.iterations, "kernel_states": int(kernel.kernel.sum()),
        "viable_pairs": int(kernel.Q_V.sum()), "failed_pairs": int(kernel.Q_F.sum()),
        "load": list(os.getloadavg()), "chunk": gmap.info.get("chunk"),
    }
    return ViabilityRun(gmap, kernel, arrays, summary)


def write_viability(run: ViabilityRun, out, labels: tuple[str, str] = ("state", "action")
                    ) -> dict:
    """Write ``kernel.npz``, ``summary.json`` and (for one state and one action axis)
    ``viability.png`` into ``out``; returns the summary with the paths written."""
    from jaxbasin.core.jsonio import write_json

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out / KERNEL_FILE, **run.arrays)
    summary = dict(run.summary)
    summary["npz"] = str(out / KERNEL_FILE)
    if len(run.gmap.states) == 1 and len(run.gmap.actions) == 1:
        from jaxbasin.plots.transitions import save_figure_to
        from jaxbasin.plots.viability import plot_viability

        fig = plot_viability(run.arrays, labels, title=f"{summary['system']}: viable set, "
                             f"kernel ({summary['kernel_states']} of "
                             f"{summary['states_total']} states) and measure")
        summary["figure"] = str(save_figure_to(fig, out / FIGURE_FILE))
    write_json(out / SUMMARY_FILE, summary)
    return summary


def compare_kernels(ours: dict, theirs: dict) -> dict:
    """Two runs' arrays (``kernel.npz`` names; ``theirs`` may name the kernel ``S_V``, as
    vibly does) on the same grids: IoU of the kernels and of the viable sets, the share of
    pairs with equal failure flags and, among the pairs neither failed, with equal
    successor bins, and the largest successor difference there."""
    k_ours = np.asarray(ours["kernel"] if "kernel" in ours else ours["S_V"], bool)
    k_theirs = np.asarray(theirs["kernel"] if "kernel" in theirs else theirs["S_V"], bool)
    if k_ours.shape != k_theirs.shape or ours["Q_V"].shape != theirs["Q_V"].shape:
        raise ValueError(f"the runs' grids differ: kernels {k_ours.shape} and "
                         f"{k_theirs.shape}, viable sets {ours['Q_V'].shape} and "
                         f"{theirs['Q_V'].shape}")
    both = ~ours["Q_F"] & ~theirs["Q_F"]
    ds = np.abs(np.asarray(ours["s_next"]) - np.asarray(theirs["s_next"]).reshape(
        np.shape(ours["s_next"])))
    ds = ds.reshape(both.shape + (-1,)).max(axis=-1)
    return {
        "kernel_iou": iou(k_ours, k_theirs), "kernel_equal": bool(np.array_equal(k_ours,
                                                                                   k_theirs)),
        "kernel_states": [int(k_ours.sum()), int(k_theirs.sum())],
        "viable_iou": iou(ours["Q_V"], theirs["Q_V"]),
        "viable_pairs": [int(np.sum(ours["Q_V"])), int(np.sum(theirs["Q_V"]))],
        "failure_agreement": float(np.mean(ours["Q_F"] == theirs["Q_F"])),
        "failure_differs": int(np.sum(ours["Q_F"] != theirs["Q_F"])),
        "bin_agreement": float(np.mean(ours["Q_map"][both] == theirs["Q_map"][both]))
        if both.any() else 1.0,
        "bin_differs": int(np.sum(ours["Q_map"][both] != theirs["Q_map"][both])),
        "max_successor_difference": float(ds[both].max()) if both.any() else 0.0,
        "measure_max_difference": float(np.max(np.abs(ours["S_M"] - theirs["S_M"]))),
    }


#: Where the repository keeps frozen results of other tools (``docs/results``; absent in
#: an installed copy without the repository).
RESULTS_DIR = Path(__file__).resolve().parents[2] / "docs" / "results"


def load_frozen(name: str, folder=None) -> tuple[dict, dict] | None:
    """The arrays (``NAME.npz``) and the record of how they were made (``NAME.json``) of a
    frozen result in ``folder`` (default ``RESULTS_DIR``), or None if it is not there."""
    folder = RESULTS_DIR if folder is None else Path(folder)
    path = folder / f"{name}.npz"
    if not path.is_file():
        return None
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    record = folder / f"{name}.json"
    return arrays, (json.loads(record.read_text()) if record.is_file() else {})


def frozen_checks(comparison: dict, label: str) -> list:
    """The agreement criteria of issue 24 as ``Check``s of ``jaxbasin reproduce``: IoU of the
    kernels and of the viable sets >= 0.99, equal failure flags on >= 99.9 % of pairs."""
    from jaxbasin.problems.reproduce import at_least

    return [at_least(f"{label}: IoU of the kernels", comparison["kernel_iou"], 0.99),
            at_least(f"{label}: IoU of the viable sets", comparison["viable_iou"], 0.99),
            at_least(f"{label}: share of pairs with equal failure flags",
                     comparison["failure_agreement"], 0.999)]


def frozen_comparison(run: ViabilityRun, name: str, label: str = "vs vibly"):
    """``run``'s arrays against the frozen result ``name`` (``load_frozen``), for a
    ``jaxbasin reproduce`` entry: (checks, comparison, record, no_reference) —
    ``frozen_checks`` of ``compare_kernels`` and the file's record, or, where the file is not
    there (an installed copy), ``([], None, None, a sentence saying so)``."""
    frozen = load_frozen(name)
    if frozen is None:
        return [], None, None, f"docs/results/{name}.npz is not there (an installed copy)"
    comparison = compare_kernels(run.arrays, frozen[0])
    return frozen_checks(comparison, label), comparison, frozen[1], None


__all__ = ["BIN_RULES", "OUTSIDE_RULES", "RESULTS_DIR", "ViabilityPlan", "ViabilityRun",
           "compare_kernels", "frozen_checks", "frozen_comparison", "load_frozen",
           "run_viability", "viability_plan", "write_viability"]
