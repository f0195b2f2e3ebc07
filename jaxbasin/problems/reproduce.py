"""``jaxbasin reproduce``: every experiment of the thesis the library implements, as a list
of entries, and the runner that runs them and returns plain data (``jaxbasin.problems.report``
writes ``report.md``, ``report.html`` and ``reproduce.json`` from it).

An entry (``Reproduction``) names the thesis's figures and section, quotes or paraphrases
the thesis's claim, gives the command that reruns it at full size, and has a function
``run(quick, out) -> Outcome``: it computes at the embedded defaults (thesis sizes, or the
smaller ``quick`` sizes it documents), writes its PNGs into the folder ``out`` and returns
our numbers, the comparisons with a ground truth (``Check``: analytic formula, exact or
simulated reference) or the reason none exists, the figures and the settings.

Adding an experiment is one ``register(Reproduction(...))`` call, here or in a problem
file (``jaxbasin/experiments/<system>.py``, or a ``--problems`` file: the runner loads the
problem registry first, so entries registered there are found). Entries run in registration
order; ``reproduce(out, only=[keys])`` runs a subset.

The entries call the functions the other commands call (``Problem.make_setup``,
``run_experiment``, ``write_outputs``, ``sweep``, ``run_connect``, the two carts'
``thesis_figures_data`` and ``convergence_study``, ``build_problem_table`` and
``point_basins``, ``map_convergence`` and ``find_contact_gait``, ``learn_push_basin``,
``run_balance_cli``), never copies of them.

An entry may be left out of a run: ``full_only`` (a reason) leaves it out at ``--quick``,
``opt_in`` out of every run unless ``--only`` names it (``balance``, longer than the rest of
a full run together); the report lists each left-out entry under "Not reproduced" with the
reason and the command that runs it.
"""

from __future__ import annotations

import math
import shutil
import time
import traceback
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from jaxbasin.core.machine import machine
from jaxbasin.problems.registry import add_unique


@dataclass(frozen=True)
class Check:
    """One comparison of our number with a ground truth.

    what: the quantity; ours: our value; reference: the ground truth's value (a number) or
    what it is (text); criterion: what counts as agreement, in words (e.g. ">= 0.95",
    "|error| <= one cell = 0.039"); error: |ours - reference| or 1 - score where that is
    meaningful (None otherwise); ok: whether the criterion holds (None: no criterion, the
    number is reported only)."""

    what: str
    ours: Any
    reference: Any
    criterion: str = ""
    error: float | None = None
    ok: bool | None = None


@dataclass
class Outcome:
    """What an entry's ``run`` returns: ``headline`` (our number(s) in one line),
    ``numbers`` (named values), ``checks`` (ground-truth comparisons), ``no_reference`` (why
    a part has no ground truth; None if every part has one), ``figures`` (PNG paths),
    ``settings`` (everything that made the numbers), ``note`` (how to read the numbers
    where they differ from the ground truth, and why)."""

    headline: str
    numbers: dict = field(default_factory=dict)
    checks: list[Check] = field(default_factory=list)
    no_reference: str | None = None
    figures: list[str] = field(default_factory=list)
    settings: dict = field(default_factory=dict)
    note: str = ""


@dataclass(frozen=True)
class Reproduction:
    """A thesis experiment as ``jaxbasin reproduce`` runs it (module docstring).

    key: short name for ``--only`` (a word); figure: the thesis's figures, e.g.
    "Fig. 5.3a/b"; title: what it is; section: the thesis section; claim: the thesis's claim
    (quoted or paraphrased); command: the command that reruns it at full size;
    run(quick, out) -> Outcome; quick: what ``--quick`` changes (empty: nothing); systems:
    the registered problems it exercises (the report names those no entry covers);
    full_only: why ``--quick`` leaves it out (empty: it runs at --quick); opt_in: why only
    ``--only KEY`` runs it (empty: every run does). A left-out entry is named in the
    report's "Not reproduced" list with the reason and its command; naming it in ``only``
    runs it (at full size: it has no quick size). quick_seconds: roughly what it takes at
    ``--quick`` on 2 cores; with several jobs the longest start first, so that no long
    entry starts last (the report keeps the registration order)."""

    key: str
    figure: str
    title: str
    section: str
    claim: str
    command: str
    run: Callable[[bool, Path], Outcome]
    quick: str = ""
    systems: tuple[str, ...] = ()
    full_only: str = ""
    opt_in: str = ""
    quick_seconds: float = 0.0

    def __post_init__(self):
        if not self.key or " " in self.key or "," in self.key:
            raise ValueError(f"key must be a word without commas, got {self.key!r}")


def replace_fields(entry: Reproduction, **changes) -> Reproduction:
    """A copy of ``entry`` with ``changes`` (e.g. ``full_only="..."``)."""
    import dataclasses

    return dataclasses.replace(entry, **changes)


#: The registered entries by key, in registration order.
REPRODUCTIONS: dict[str, Reproduction] = {}


def register(entry: Reproduction, replace: bool = False) -> Reproduction:
    """Add ``entry`` (``replace`` to redefine a key); returns it."""
    return add_unique(REPRODUCTIONS, getattr(entry, "key", None), entry, Reproduction, replace)


def reproductions(only=None) -> list[Reproduction]:
    """The entries (all, or those whose keys are in ``only``, in registration order); loads
    the problem registry first so that problem files can register entries. ValueError
    naming the known keys for an unknown one."""
    from jaxbasin.problems.registry import problems

    problems()
    if only is None:
        return list(REPRODUCTIONS.values())
    only = [k.strip() for k in only if k.strip()]
    unknown = [k for k in only if k not in REPRODUCTIONS]
    if unknown or not only:
        raise ValueError(f"--only {','.join(only)}: unknown experiment(s) "
                         f"{', '.join(unknown) or '(none given)'}; known: "
                         f"{', '.join(REPRODUCTIONS)}")
    return [e for k, e in REPRODUCTIONS.items() if k in only]


# ---- checks ------------------------------------------------------------------------------


def at_least(what: str, ours: float, bound: float, reference: Any = 1.0) -> Check:
    """``ours >= bound`` (a score such as IoU or recall; reference: its perfect value)."""
    return Check(what, float(ours), reference, f">= {bound:g}",
                 float(reference) - float(ours) if isinstance(reference, float | int) else None,
                 bool(ours >= bound))


def within(what: str, ours: float | None, reference: float, tolerance: float,
           tolerance_text: str | None = None) -> Check:
    """``|ours - reference| <= tolerance`` (ours None: not found, fails)."""
    text = tolerance_text or f"{tolerance:g}"
    if ours is None or not math.isfinite(float(ours)):
        return Check(what, ours, float(reference), f"|error| <= {text}", None, False)
    err = abs(float(ours) - float(reference))
    return Check(what, float(ours), float(reference), f"|error| <= {text}", err,
                 bool(err <= tolerance))


def basin_checks(label: str, summary: dict, reference: str, recall: float | None = None,
                 iou: float | None = None) -> list[Check]:
    """The comparisons of a ``jaxbasin learn`` summary with its reference basin: IoU,
    precision, recall of the max-Q read-out (criteria where given) and the precision of the
    verified read-out (>= 0.99: every verified point has a witness trajectory, so it must
    lie in the true basin)."""
    checks = [
        at_least(f"{label}: IoU (max_a Q > eps) vs {reference}", summary["iou"], iou)
        if iou is not None else Check(f"{label}: IoU (max_a Q > eps) vs {reference}",
                                      summary["iou"], 1.0, "", 1.0 - summary["iou"]),
        Check(f"{label}: precision (max_a Q > eps)", summary["precision"], 1.0, "",
              1.0 - summary["precision"]),
        at_least(f"{label}: recall (max_a Q > eps)", summary["recall"], recall)
        if recall is not None else Check(f"{label}: recall (max_a Q > eps)",
                                         summary["recall"], 1.0, "", 1.0 - summary["recall"]),
    ]
    ver = summary.get("verified")
    if ver is not None:
        checks.append(at_least(f"{label}: precision of the verified basin (witnessed)",
                               ver["precision"], 0.99))
        checks.append(Check(f"{label}: IoU of the verified basin", ver["iou"], 1.0, "",
                            1.0 - ver["iou"]))
    return checks


def _scores(summary: dict) -> str:
    line = (f"IoU {summary['iou']:.3f}, precision {summary['precision']:.3f}, recall "
            f"{summary['recall']:.3f}")
    if "verified" in summary:
        line += f" (verified IoU {summary['verified']['iou']:.3f})"
    return line


# ---- shared steps ------------------------------------------------------------------------


def learn_run(system: str, out: Path, passive: bool = False, extras: bool = True,
              **options) -> tuple[Any, dict]:
    """What ``jaxbasin learn SYSTEM`` computes and writes (``q.npz``, ``basin.npz``, the
    figures, ``summary.json``; no checkpoint), at the problem's defaults changed by
    ``options`` (grid, batch, horizon, episodes). Returns (Experiment, summary)."""
    from jaxbasin.core.jsonio import write_json
    from jaxbasin.problems import registry
    from jaxbasin.problems.outputs import write_outputs
    from jaxbasin.problems.setup import run_experiment

    problem = registry.get(system, "q")
    Path(out).mkdir(parents=True, exist_ok=True)
    setup = problem.make_setup(passive=passive, **options)
    exp = run_experiment(setup)
    summary = write_outputs(exp, problem, out, extras=extras)
    write_json(Path(out) / "summary.json", summary)
    return exp, summary


def _learn_settings(summary: dict) -> dict:
    """A summary without its numbers: the settings that made it."""
    drop = {"seconds", "compile_seconds", "episodes_per_s", "basin_cells", "iou", "precision",
            "recall", "learned_points", "reference_points", "points", "verified",
            "slice_points_in_basin", "interrupted", "figures", "pd_basins", "pd_seconds"}
    return {k: v for k, v in summary.items() if k not in drop}


def _learn_numbers(summary: dict) -> dict:
    keys = ("episodes", "seconds", "compile_seconds", "episodes_per_s", "basin_cells", "iou",
            "precision", "recall")
    return {k: summary[k] for k in keys if k in summary} | (
        {"verified": summary["verified"]} if "verified" in summary else {})


def _save(fig, out: Path, name: str) -> str:
    from jaxbasin.plots import save_figure

    return save_figure(fig, out, name)


# ---- the entries -------------------------------------------------------------------------


def _gridworld(quick: bool, out: Path) -> Outcome:
    exp, summary = learn_run("gridworld", out)
    from jaxbasin.systems.gridworld.problem import greedy_moves

    world = exp.setup.task.system
    cfg = exp.setup.cfg
    data = greedy_moves(exp)
    rows, cols = np.indices((world.rows, world.cols))
    goal = tuple(world.goal)
    # No blocked cells: the shortest path to the goal is the Manhattan distance d, so the
    # optimal values are r γ^(d-1) (the reward on arrival, discounted per move before it).
    dist = np.abs(rows - goal[0]) + np.abs(cols - goal[1])
    free = dist > 0
    exact = float(cfg.reward) * float(cfg.gamma) ** (dist - 1.0)
    err = float(np.abs(data["value"] - exact)[free].max())
    to = (rows + data["move"][..., 0], cols + data["move"][..., 1])
    shorter = (np.abs(to[0] - goal[0]) + np.abs(to[1] - goal[1])) == dist - 1
    on_path = float(shorter[free].mean())
    checks = basin_checks("basin", summary, "breadth-first search", recall=1.0, iou=1.0)[:3]
    checks += [within("max_a Q per cell vs r·γ^(d-1) (d: moves to the goal)", err, 0.0, 1e-3),
               at_least("cells whose greedy move is on a shortest path", on_path, 1.0)]
    return Outcome(
        f"basin IoU {summary['iou']:.3f}; max_a Q within {err:.1e} of r·γ^(d-1); greedy moves "
        f"optimal in {100 * on_path:.0f} % of cells",
        {**_learn_numbers(summary), "max_q_error": err, "greedy_optimal_fraction": on_path},
        checks, None, summary["figures"], _learn_settings(summary))


def _cubic(quick: bool, out: Path) -> Outcome:
    options = {"episodes": 100_000} if quick else {}
    runs = {}
    for passive in (True, False):
        name = "passive" if passive else "controlled"
        runs[name] = learn_run("cubic", out / name, passive=passive, **options)
    checks, figures, numbers, settings = [], [], {}, {}
    for name, (exp, summary) in runs.items():
        checks += basin_checks(name, summary, exp.setup.reference_name, recall=0.95,
                               iou=0.95)
        # Fig. 5.3a's "states closer to the equilibrium receive the largest max(Q)"
        x = np.stack(np.meshgrid(*exp.setup.axes.values(), indexing="ij"), -1)
        a = float(exp.setup.task.system.a)
        dist = np.hypot(x[..., 0] - a, x[..., 1])[exp.mask]
        corr = float(np.corrcoef(dist, exp.value[exp.mask])[0, 1])
        checks.append(Check(f"{name}: correlation of max_a Q with the distance to (a, 0) "
                            "inside the basin", corr, "negative (closer: larger)", "< -0.5",
                            None, bool(corr < -0.5)))
        figures += summary["figures"]
        numbers[name] = {**_learn_numbers(summary), "value_distance_correlation": corr}
        settings[name] = _learn_settings(summary)
    # "the basin of attraction is enlarged in correspondence with the theory"
    learned = [runs[k][0].mask.mean() for k in ("passive", "controlled")]
    exact = [runs[k][0].setup.reference.mean() for k in ("passive", "controlled")]
    ratio, ratio_exact = learned[1] / learned[0], exact[1] / exact[0]
    checks.append(within("enlargement by control: basin area controlled / passive", ratio,
                         ratio_exact, 0.05 * ratio_exact, "5 %"))
    numbers["enlargement"] = {"learned": ratio, "exact": ratio_exact}
    p, c = runs["passive"][1], runs["controlled"][1]
    return Outcome(f"passive {_scores(p)}; controlled {_scores(c)}; area x{ratio:.2f} "
                   f"(exact x{ratio_exact:.2f})", numbers, checks, None, figures, settings)


def _walker_passive(quick: bool, out: Path) -> Outcome:
    exp, summary = learn_run("compass-walker", out, passive=True)
    return Outcome(
        _scores(summary), _learn_numbers(summary),
        basin_checks("passive", summary, exp.setup.reference_name), None,
        summary["figures"], _learn_settings(summary),
        "The passive basin is a thin band, narrower than the thesis grid's cells: the max-Q "
        "read-out credits every cell a basin trajectory passes through, so it over-states "
        "the band (low precision) and, with 10^4 episodes, misses part of it; the verified "
        "read-out (greedy rollouts, each point with a witness trajectory) lies inside it. "
        "docs/learning.md shows the figures.")


def _walker_actuated(quick: bool, out: Path) -> Outcome:
    options = {"episodes": 1_250_000} if quick else {}
    exp, summary = learn_run("compass-walker", out, **options)
    checks = basin_checks("actuated", summary, "actuated bound", recall=0.95)
    # Fig. 5.8: "the reinforcement learning controller fills in a larger part of the
    # maximally obtainable region of attraction, especially for small gains"
    pd = summary.get("pd_basins", {})
    for gain, cmp in sorted(pd.items(), key=lambda kv: float(kv[0])):
        checks.append(Check(f"Fig. 5.8: recall of the PD basin, K = {float(gain):g}, against "
                            "the bound (simulated)", cmp["recall"], "actuated bound",
                            f"< the learned basin's recall {summary['recall']:.3f}", None,
                            bool(cmp["recall"] < summary["recall"])))
    curve = np.asarray(exp.result.curve, float)
    tail = max(1, len(curve) // 5)
    last, before = float(curve[-tail:].mean()), float(curve[-2 * tail:-tail].mean())
    change = abs(last - before) / max(abs(before), 1e-12)
    numbers = {**_learn_numbers(summary),
               "pd_recall": {k: v["recall"] for k, v in pd.items()},
               "learning_curve": {"batches": len(curve), "last_fifth_mean": last,
                                  "relative_change_last_fifths": change}}
    return Outcome(
        f"{_scores(summary)}; PD recall "
        + ", ".join(f"K={float(k):g}: {v['recall']:.2f}" for k, v in sorted(
            pd.items(), key=lambda kv: float(kv[0])))
        + f"; learning curve flat to {100 * change:.1f} % over its last fifths",
        numbers, checks,
        "Fig. 5.7b (learning curve): no ground truth; the thesis itself only estimates the "
        "limit of the average reward (\"probably ... about 150\", §5.2.1), so we report how "
        "flat the curve ends (relative change between the last two fifths of the batches).",
        summary["figures"], _learn_settings(summary),
        "Precision below 1 is the thesis's own observation (\"the boundaries ... are "
        "crossed\"): cells that straddle the bound's edge are credited, and credit diffuses "
        "through cells that are not Markov states of the 4-D dynamics; the verified "
        "read-out has witnesses and stays inside the bound. The sweep shows the over-"
        "statement shrinking as cells do.")


def _bouncing_ball(quick: bool, out: Path) -> Outcome:
    from jaxbasin.systems.multi_surface_ball.exact import bouncing_ball_basins
    from jaxbasin.systems.multi_surface_ball.plots import plot_bouncing_ball

    data = bouncing_ball_basins()
    x, dx = np.meshgrid(data["x"], data["dx"], indexing="ij")
    g, c = 9.81, float(data["goal_speed"])
    energy = x + dx ** 2 / (2 * g)
    checks, numbers = [], {}
    from jaxbasin.basins.basin import compare_masks

    up = data["dx"] > c  # the raster row next to the floor, rising faster than c: G
    for eps, basin, e_star in zip(data["eps"], data["basin"], data["energy_threshold"],
                                  strict=True):
        analytic = energy > e_star
        cmp = compare_masks(basin, analytic)
        checks.append(at_least(f"ε = {eps:g}: IoU of simulated B vs E > c²/(2gε²)", cmp.iou,
                               0.98))
        inside = float(basin[0, up].mean())
        inside_exact = float(analytic[0, up].mean())
        checks.append(within(f"ε = {eps:g}: fraction of G (x' > c next to the floor) in B",
                             inside, inside_exact, 0.05))
        numbers[f"eps={eps:g}"] = {"iou": cmp.iou, "goal_in_basin": inside,
                                   "goal_in_basin_exact": inside_exact}
    fig = _save(plot_bouncing_ball(data), out, "bouncing_ball.png")
    ious = ", ".join(f"{v['iou']:.3f}" for v in numbers.values())
    inside = ", ".join(f"{100 * v['goal_in_basin']:.0f} %" for v in numbers.values())
    return Outcome(
        f"IoU of simulated B vs the energy threshold {ious} (ε = "
        f"{', '.join(f'{e:g}' for e in data['eps'])}); share of G (c < x' < "
        f"{data['dx'][-1]:.3g}) inside B {inside}",
        numbers, checks, None, [fig],
        {"eps": data["eps"], "goal_speed": c, "raster": [len(data["x"]), len(data["dx"])],
         "gravity": g})


def _connect(quick: bool, out: Path) -> Outcome:
    from jaxbasin.systems.multi_surface_ball.connect import MultiSurfaceSetup, parse_sequence
    from jaxbasin.systems.multi_surface_ball.connect_run import cache_dir, run_connect
    from jaxbasin.systems.multi_surface_ball.exact import analytic_switch_intervals

    sequence = (2, 3, 1, 2)
    pairs = parse_sequence(sequence, True)
    checks, numbers, figures, settings = [], {}, [], {}
    thesis = (4.8, 6.0, 4.8)  # Fig. 6.9's printed minimum switch heights
    for law in ("velocity", "height"):
        # --quick: flights in closed form (the M engine compiles in a third of the time)
        setup = MultiSurfaceSetup(law=law,
                                  transition="closed_form" if quick else "integrator")
        folder = out / law
        shutil.rmtree(cache_dir(folder, setup), ignore_errors=True)  # learn, time it
        res = run_connect(setup, sequence, True, folder, figures=(law == "velocity"))
        oracle = analytic_switch_intervals(setup.restitutions, setup.levels, pairs, True, law,
                                           setup.h_max)
        cell = setup.h_max / setup.n_cells
        for k, row in enumerate(res["subtasks"]):
            name = f"{law} law, M{row['from']}->{row['to']}"
            reduced = oracle["reduced"][k]
            checks.append(within(f"{name}: min switch height, connected (Fig. 6.9) vs exact",
                                 row["min_switch_height"],
                                 reduced[0] if reduced else math.nan, cell,
                                 f"one cell = {cell:.3g}"))
            checks.append(within(f"{name}: min switch height, alone vs exact (L1 or L2)",
                                 row["min_switch_height_disconnected"], oracle["goal"][k][0],
                                 cell, f"one cell = {cell:.3g}"))
            if law == "height":
                checks.append(within(f"{name}: vs the thesis's printed {thesis[k]:g}",
                                     row["min_switch_height"], thesis[k], cell,
                                     f"one cell = {cell:.3g}"))
        checks.append(Check(f"{law} law: verdict of the cycle 2-3-1-2 (Algorithm 6.2)",
                            res["verdict"], "possible" if oracle["possible"] else "impossible",
                            "equal", None,
                            res["verdict"] == ("possible" if oracle["possible"] else
                                               "impossible")))
        numbers[law] = {"verdict": res["verdict"], "passes": res["passes"],
                        "min_switch_heights": [r["min_switch_height"] for r in res["subtasks"]],
                        "exact": [r[0] if r else None for r in oracle["reduced"]],
                        "learned": res["learned"], "mtable_bytes": res["mtable_bytes"]}
        figures += res["figures"]
        settings[law] = res["settings"]
    heights = {law: "/".join(f"{h:.2f}" for h in numbers[law]["min_switch_heights"])
               for law in numbers}
    return Outcome(
        f"cycle 2→3→1→2 {numbers['velocity']['verdict']}; min switch heights "
        f"{heights['velocity']} (velocity law; exact 3.84/6.00/3.84), {heights['height']} "
        "(height law; thesis 4.8/6.0/4.8)",
        numbers, checks,
        None,
        figures, settings)


def _sweep(system: str, quick_grids, quick_per_cell):
    def run(quick: bool, out: Path) -> Outcome:
        from jaxbasin.core.jsonio import write_json
        from jaxbasin.plots import plot_sweep
        from jaxbasin.problems.sweep import sweep, sweep_curves, sweep_problem

        plan = sweep_problem(system).sweep
        grids = quick_grids if quick else plan.grids
        per_cell = quick_per_cell if quick else plan.episodes_per_cell
        rows = sweep(system, grids, per_cell)
        table = {"system": system, "episodes_per_cell": per_cell, "seed": 0,
                 "rows": [r.as_dict() for r in rows]}
        write_json(out / "sweep.json", table)
        fig = _save(plot_sweep(sweep_curves(rows), system), out, "sweep.png")
        checks = [at_least(f"grid {','.join(map(str, r.grid))}: recall vs the reference",
                           r.recall, 0.95) for r in rows]
        first, last = rows[0], rows[-1]
        checks.append(Check("IoU on the finest grid vs the coarsest (converging)", last.iou,
                            first.iou, "finest > coarsest", None, bool(last.iou > first.iou)))
        return Outcome(
            "IoU " + " → ".join(f"{r.iou:.3f}" for r in rows) + " for "
            + " → ".join(str(r.grid[0]) for r in rows) + " cells on the first axis",
            table, checks, None, [fig],
            {"system": system, "grids": list(grids), "episodes_per_cell": per_cell,
             "seed": 0})
    return run


def _two_carts(quick: bool, out: Path) -> Outcome:
    from jaxbasin.systems.two_carts import plots
    from jaxbasin.systems.two_carts.exact import errors_against_exact, exact_solution
    from jaxbasin.systems.two_carts.simulate import convergence_study, thesis_figures_data

    dt, t_final = 1e-3, 15.0 if quick else 60.0
    dts, t_conv = ((4e-3, 2e-3, 1e-3) if quick else (4e-3, 2e-3, 1e-3, 5e-4)), 15.0
    exact = exact_solution(t_final=t_final)
    data = thesis_figures_data(dt, t_final, exact=exact)
    errors = errors_against_exact(data, exact)
    study = convergence_study(dts, t_conv, dtype="float64")
    figures = [_save(f(data), out, name) for f, name in (
        (plots.plot_time_histories, "positions_velocities.png"),
        (plots.plot_phase_planes, "phase_planes.png"), (plots.plot_impulses, "impulses.png"))]
    figures.append(_save(plots.plot_convergence(study), out, "convergence.png"))
    v_max = float(np.abs(data["v"][:, 0]).max())
    exact_total = float(np.sum(exact.impact_impulses))
    total = float(data["impulse"].sum())
    checks = [
        within(f"max position error vs the exact solution over {t_final:g} s (m)",
               errors["q_max"], 0.0, 1e-3, "1 mm"),
        within("total wall impulse vs exact (N s)", total, exact_total, 0.01 * exact_total,
               "1 %"),
        within("largest penetration of the wall (m)", errors["penetration"], 0.0,
               0.5 * dt * v_max, "dt·max|v1|/2"),
        Check(f"convergence order over {t_conv:g} s (log-log slope of max |Δq|)",
              study["slope_q_max"], 1.0, "in (0.8, 1.5): first order", None,
              bool(0.8 < study["slope_q_max"] < 1.5)),
    ]
    numbers = {"errors_vs_exact": errors, "impulse_total": total,
               "impulse_total_exact": exact_total, "impacts_exact": len(exact.impact_times),
               "convergence": {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                               for k, v in study.items()}}
    return Outcome(
        f"max |Δq| {1e3 * errors['q_max']:.2f} mm at dt = 1 ms over {t_final:g} s; wall "
        f"impulse {total:.4f} N s (exact {exact_total:.4f}); order "
        f"{study['slope_q_max']:.2f}", numbers, checks, None, figures,
        {"dt": dt, "t_final": t_final, "dtype": "float32", "convergence_dts": list(dts),
         "convergence_t_final": t_conv, "convergence_dtype": "float64"})


def _bracket_scores(mask, reference) -> dict:
    from jaxbasin.basins.basin import compare_masks

    c = compare_masks(mask, reference)
    return {"precision": c.precision, "recall": c.recall, "iou": c.iou,
            "points": int(np.sum(mask))}


def _transitions(quick: bool, out: Path) -> Outcome:
    """What ``jaxbasin transitions SYSTEM`` builds and ``jaxbasin basin`` reads (the point
    read-out: each slice point's first decision exact): the cubic's bracket against the
    closed form, and at full size the compass walker's against the actuated bound."""
    from jaxbasin.plots.transitions import plot_bracket
    from jaxbasin.problems.transitions import build_problem_table, table_setup
    from jaxbasin.transitions import point_basins

    runs = [("cubic", None, 4)]
    if not quick:
        runs.append(("compass-walker", None, 8))
    checks, numbers, figures, settings = [], {}, [], {}
    for system, grid, k in runs:
        ts = table_setup(system, grid)
        table, readout = build_problem_table(ts, k)
        b = point_basins(table, readout["point_keys"], horizon=ts.horizon,
                         point_cells=readout["slice_cells"])
        ref = ts.reference.ravel()
        opt, pes = _bracket_scores(b.optimistic, ref), _bracket_scores(b.pessimistic, ref)
        shape = ts.task.grid.shape
        name = f"{system} {'x'.join(map(str, shape))}, K = {k}"
        # cubic (no time limit): both sides exact up to the samples' reach inside a cell;
        # walker: the thesis grid's 4-D cells are not Markov states (docs/transitions.md)
        bound = 0.999 if system == "cubic" else 0.98
        checks += [at_least(f"{name}: precision of the pessimistic basin vs "
                            f"{ts.reference_name}", pes["precision"], bound),
                   at_least(f"{name}: recall of the optimistic basin vs {ts.reference_name}",
                            opt["recall"], bound),
                   Check(f"{name}: coverage (recall) of the pessimistic basin", pes["recall"],
                         1.0, "", 1.0 - pes["recall"]),
                   Check(f"{name}: precision of the optimistic basin", opt["precision"], 1.0,
                         "", 1.0 - opt["precision"])]
        numbers[system] = {"optimistic": opt, "pessimistic": pes,
                           "build_seconds": table.seconds, "query_seconds": b.seconds,
                           "successors": int(table.keys.size), "table_bytes": table.nbytes}
        settings[system] = {"grid": list(shape), "samples": k, "hold": ts.hold,
                            "horizon": ts.horizon, "seed": 0,
                            "outer": ts.extras["outer"], "reference": ts.reference_name}
        axes = list(ts.axes)
        sl = tuple(len(ts.axes[a]) for a in axes)
        arrays = {**ts.axes, "mask": b.optimistic.reshape(sl),
                  "lower": b.pessimistic.reshape(sl)}
        fig = plot_bracket(arrays, axes, ts.reference.reshape(sl),
                           [ts.labels[a] for a in axes],
                           title=f"{name}: optimistic and pessimistic basins\n(point read-out;"
                                 f" shaded: {ts.reference_name})")
        figures.append(_save(fig, out, f"bracket_{system}.png"))
        del table
    head = "; ".join(
        f"{s}: pessimistic P {v['pessimistic']['precision']:.4f} (covers "
        f"{v['pessimistic']['recall']:.3f}), optimistic R {v['optimistic']['recall']:.4f}"
        for s, v in numbers.items())
    return Outcome(head, numbers, checks, None, figures, settings,
                   "The pessimistic basin (every sampled point of a cell leads on) lies "
                   "inside the true basin up to sampling; the optimistic one (some point "
                   "does) contains it. Their gap is the cells' resolution: it shrinks with "
                   "the grid and grows with K (benchmarks/RESULTS.md, transition tables).")


def _compass_contact(quick: bool, out: Path) -> Outcome:
    """The three-contact walker's step map against the ODE walker's over dt, and its
    period-one gait against the ODE gait (``benchmarks/compass_contact.py`` items 1-2)."""
    import jax

    from jaxbasin.systems.compass_contact.gait import find_contact_gait, map_convergence
    from jaxbasin.systems.compass_contact.plots import plot_map_convergence
    from jaxbasin.systems.compass_walker.dynamics import CompassWalker
    from jaxbasin.systems.compass_walker.gait import find_period_one_gait

    points, dts = (6, (4e-3, 2e-3)) if quick else (16, (4e-3, 2e-3, 1e-3))
    rng = np.random.default_rng(0)  # the benchmark's start points
    theta = rng.uniform(0.12, 0.3, points)
    dtheta = -theta * rng.uniform(0.85, 1.15, points)
    conv = map_convergence(theta, dtheta, dts=dts)
    figures = [_save(plot_map_convergence(conv), out, "step_map.png")]
    with jax.enable_x64(True):
        ode = find_period_one_gait(CompassWalker(torques=(0.0,)), h=1e-3, tol=1e-12)
    gait = find_contact_gait(guess=(ode.theta, ode.dtheta))
    diff = {"theta": gait["theta"] - ode.theta, "dtheta": gait["dtheta"] - ode.dtheta,
            "period": gait["period"] - ode.period}
    checks = [within(f"step-map error |Δθ| + |Δθ'| vs the ODE walker at dt = {dt:g} τ",
                     float(e), 0.0, 5.0 * dt, "5·dt") for dt, e in zip(dts, conv["error"],
                                                                     strict=True)]
    checks += [Check("fitted order of the step-map error (log-log slope over dt)",
                     conv["slope"], 1.0, "in (0.7, 1.4): first order", None,
                     bool(0.7 < conv["slope"] < 1.4)),
               at_least("points with the same outcome (strike or not) as the ODE walker, "
                        "finest dt", float(conv["agree"][-1]), 1.0),
               within("period-one gait θ vs the ODE gait (rad)", gait["theta"], ode.theta,
                      1e-2),
               within("period-one gait θ' vs the ODE gait (rad/τ)", gait["dtheta"],
                      ode.dtheta, 1e-2)]
    numbers = {"dt": conv["dt"].tolist(), "max_error": conv["error"].tolist(),
               "mean_error": conv["mean_error"].tolist(),
               "period_error": conv["period_error"].tolist(), "slope": conv["slope"],
               "agree": conv["agree"].tolist(),
               "gait": {"contact": [gait["theta"], gait["dtheta"], gait["period"]],
                        "ode": [ode.theta, ode.dtheta, ode.period], "difference": diff,
                        "iterations": gait["iterations"], "last_change": gait["change"]}}
    return Outcome(
        "step-map error " + " → ".join(f"{e:.2e}" for e in conv["error"]) + " at dt = "
        + ", ".join(f"{d:g}" for d in dts) + f" τ (order {conv['slope']:.2f}); gait "
        f"Δθ {diff['theta']:+.1e}, Δθ' {diff['dtheta']:+.1e}, Δperiod {diff['period']:+.1e} τ",
        numbers, checks,
        "Learning the one-step basin of the three-contact walker (benchmarks/"
        "compass_contact.py item 3, minutes of learning) is not run here; its reference is the "
        "actuated bound (benchmarks/RESULTS.md).", figures,
        {"points": points, "dts": list(dts), "seed": 0, "dtype": "float64",
         "gait_dt": 1e-3, "ode_h": 1e-3})


def _push_recovery(quick: bool, out: Path) -> Outcome:
    """``benchmarks/push_recovery.py`` at its defaults (2048 episodes, batch 512, 8 random
    sequences per push): max-Q and verified read-outs against the simulation search."""
    from jaxbasin.systems.multilink.plots import plot_push_basin
    from jaxbasin.systems.multilink.push_recovery import learn_push_basin

    res = learn_push_basin(episodes=2048, batch=512, n_random=8)
    val = res["validation"]
    figures = [_save(plot_push_basin(val), out, "push_recovery_basin.png")]
    checks = [Check("max Q > eps: precision vs pushes recovered in simulation",
                    val["precision"], 1.0, "", 1.0 - val["precision"]),
              at_least("max Q > eps: recall vs pushes recovered in simulation",
                       val["recall"], 0.95),
              at_least("verified read-out: precision vs pushes recovered in simulation",
                       val["verified_precision"], 0.85),
              Check("verified read-out: recall", val["verified_recall"], 1.0, "",
                    1.0 - val["verified_recall"])]
    numbers = {k: val[k] for k in ("precision", "recall", "iou", "verified_precision",
                                   "verified_recall", "verified_iou", "unsolved",
                                   "rollouts", "seconds")}
    numbers |= {"learned_cells": int(val["learned"].sum()),
                "reference_cells": int(val["reference"].sum()),
                "verified_cells": int(val["verified"].sum()),
                "verified_outside_reference": int((val["verified"] & ~val["reference"]).sum()),
                "episodes": res["episodes"], "learn_seconds": res["seconds"],
                "compile_seconds": res["compile_seconds"]}
    return Outcome(
        f"max Q > eps: precision {val['precision']:.3f}, recall {val['recall']:.3f}; verified: "
        f"precision {val['verified_precision']:.3f}, recall {val['verified_recall']:.3f} "
        f"({int(val['reference'].sum())} of {val['reference'].size} pushes recovered in "
        "simulation)", numbers, checks, None, figures,
        {"episodes": res["episodes"], "batch": res["batch"], "counts": list(res["counts"]),
         "eps": res["eps"], "n_random": 8, "seed": 0, **res["settings"]},
        "The reference is a search (greedy, constant and random torque sequences per push), "
        "a lower bound of the true basin: verified pushes outside it have witness "
        "trajectories and are the search's misses, which is why the verified precision is "
        "below 1 (8 such cells in benchmarks/RESULTS.md). max Q > eps over-states the basin: "
        "lean and hip velocity do not determine the 14-D state, so cells are credited by "
        "episodes that merely cross them (docs/multilink.md).")


def _balance(quick: bool, out: Path) -> Outcome:
    """``jaxbasin balance compass-contact`` at its defaults (``run_balance_cli``): each
    configuration sequence's answer (Algorithm 6.1) with its simulation evidence."""
    import argparse

    from jaxbasin.cli.balance import add_balance_parser, run_balance_cli

    parser = argparse.ArgumentParser()
    add_balance_parser(parser.add_subparsers())
    res = run_balance_cli(parser.parse_args(["balance", "compass-contact", "--out",
                                             str(out)]))
    checks, numbers = [], {}
    for seq in res["sequences"]:
        ev = seq["evidence"]
        numbers[seq["name"]] = {"sequence": seq["sequence"], "possible": seq["possible"],
                                "cells": len(seq["cells"]), "evidence": ev}
        for side in ("possible", "impossible"):
            n, hit = ev.get(f"checked_{side}", 0), ev.get(f"realised_{side}", 0)
            if n:
                checks.append(Check(f"{seq['name']} ({seq['sequence']}): states the tables "
                                    f"call {side} realised in simulation", hit / n,
                                    1.0 if side == "possible" else 0.0,
                                    "", None))
    return Outcome(
        "; ".join(f"{k}: {'possible' if v['possible'] else 'impossible'} from {v['cells']} "
                  "cells" for k, v in numbers.items()), numbers, checks,
        "No closed-form or exhaustive reference exists for the walker's contact-mode "
        "basins: the evidence is a bounded simulation search from sampled states "
        "(docs/balance.md), so a state it does not realise is not proven impossible.",
        [str(f) for f in res["figures"]], {"system": res["system"], "command":
                                           "jaxbasin balance compass-contact"})


register(Reproduction(
    "gridworld", "Fig. 4.4", "gridworld: Q-table after learning", "§4.4",
    "After learning, max_a Q falls off with the distance to the goal (Fig. 4.4a: the reward "
    "discounted by γ per move) and the greedy actions lead to the goal (Fig. 4.4b).",
    "jaxbasin learn gridworld", _gridworld, systems=("gridworld",)))
register(Reproduction(
    "cubic", "Fig. 5.3a/b", "cubic-linear system, passive and controlled", "§5.1.1",
    "\"All states from which the goal state ... can be reached obtain a max(Q)-value larger "
    "than the maximum random initialization value. States closer to the equilibrium receive "
    "the largest max(Q)-value\" (simulation 1); with control \"the basin of attraction is "
    "enlarged in correspondence with the theory\" (simulation 2).",
    "jaxbasin learn cubic --passive && jaxbasin learn cubic", _cubic,
    "10^5 episodes per run instead of 4·10^5", ("cubic",)))
register(Reproduction(
    "walker-passive", "Fig. 5.5", "passive compass walker basin", "§5.2.1",
    "About 10^4 ten-step episodes without control reconstruct the passive walker's basin of "
    "attraction on the double-stance slice (Fig. 5.5b against Fig. 5.5a from Schwab and "
    "Wisse).", "jaxbasin learn compass-walker --passive", _walker_passive,
    systems=("compass-walker",)))
register(Reproduction(
    "walker-actuated", "Fig. 5.6–5.8", "actuated compass walker: basin, learning curve, PD",
    "§5.2.1",
    "With 19 hip torques and 5·10^6 ten-step episodes \"most non-blue regions lie in the "
    "theoretical maximal basin of attraction. However, the boundaries of these region are "
    "crossed\" (diffusion through cells that straddle it); the learning curve \"seems to "
    "approach some limit\" (Fig. 5.7b); \"the reinforcement learning controller fills in a "
    "larger part of the maximally obtainable region of attraction, especially for small "
    "gains\" than PD control (Fig. 5.8).", "jaxbasin learn compass-walker", _walker_actuated,
    "1.25·10^6 episodes instead of 5·10^6 (19 rounds of 65536; the 24-cell grid gives the "
    "same IoU with 1.26·10^6, benchmarks/RESULTS.md)", ("compass-walker",),
    quick_seconds=49.0))
register(Reproduction(
    "bouncing-ball", "Fig. 6.5",
    "bouncing ball: basin B of the goal G for ε <, =, > 1 (jaxbasin connect draws it too)",
    "§6.2.1",
    "\"If ε < 1 part of the goal region G lies outside the basin of attraction B\"; for ε = 1 "
    "and ε > 1 it does not.",
    "jaxbasin reproduce --only bouncing-ball", _bouncing_ball,
    systems=("bouncing-ball",)))
register(Reproduction(
    "multi-surface", "Fig. 6.9, 6.12, 6.13", "multi-surface ball: M-tables and connectivity",
    "§6.2.2",
    "The cycle 2→3→1→2 can be repeated forever (the restitutions' product is 1); connected, "
    "its minimum switch heights are 4.8 / 6.0 / 4.8 instead of L1 = 3 for the single shifts "
    "(Fig. 6.9), which shrinks the basins (Fig. 6.12 theory, 6.13 simulation).",
    "jaxbasin connect --sequence 2,3,1,2 --cyclic && jaxbasin connect --sequence 2,3,1,2 "
    "--cyclic --restitution-law height", _connect,
    "M-tables learned with closed-form apex-to-apex flights (--transition closed-form) "
    "instead of the integrator's (the switch-basin figure still simulates)",
    ("multi-surface-ball",), quick_seconds=45.0))
register(Reproduction(
    "sweep-cubic", "§7.2 (sweep)", "cubic system: basin against cell size", "§7.2",
    "Open question: \"in the limit of infinitely fine discretization the region of "
    "attraction, as reconstructed from the action-value function, indeed equals the "
    "theoretical region of attraction\".", "jaxbasin sweep cubic",
    _sweep("cubic", (12, 24, 48), 100), "grids 12, 24, 48 at 100 episodes per cell instead "
    "of 12, 24, 48, 96 at 200", ("cubic",)))
register(Reproduction(
    "sweep-walker", "§7.2 (sweep)", "compass walker: basin against cell size", "§7.2",
    "Open question (as for the cubic sweep): does the reconstructed basin converge to the "
    "true one as cells shrink?", "jaxbasin sweep compass-walker",
    _sweep("compass-walker", (12, 24), 1000), "grids 12, 24 instead of 12, 24, 36, 48",
    ("compass-walker",), quick_seconds=35.0))
register(Reproduction(
    "two-carts", "Fig. 2.8–2.10", "two carts and a wall: Moreau time-stepping", "§2.4.1",
    "Time-stepping shows \"the jumps in the velocity x1' when the first cart impacts the "
    "wall\" (Fig. 2.8), the wall as \"the dense region right of the line x1 = 0\" (Fig. 2.9) "
    "and the impact times and impulses (Fig. 2.10).",
    "jaxbasin simulate two-carts --convergence", _two_carts,
    "15 s instead of the thesis's 60 s; convergence at dt = 4, 2, 1 ms (not 0.5)", ("two-carts",)))

register(Reproduction(
    "transitions", "§7.2 (causal dynamics)",
    "transition tables: the basin bracketed from both sides", "§7.2",
    "Open question: learn the causal dynamics (which cell follows which under each action) "
    "once and answer basin questions from it without new simulation; the table's "
    "pessimistic basin (every sampled point leads on) should lie inside the true basin and "
    "its optimistic one (some point does) contain it.",
    "jaxbasin transitions cubic --out runs/tr-cubic && jaxbasin basin --from runs/tr-cubic "
    "&& jaxbasin transitions compass-walker --samples 8 --out runs/tr-walker && jaxbasin "
    "basin --from runs/tr-walker", _transitions,
    "the cubic alone (40 x 40 grid, K = 4, about 15 s); full size adds the compass "
    "walker on the thesis grid at K = 8 (about 1–3 min)", ("cubic", "compass-walker")))
register(Reproduction(
    "compass-contact", "§2.4.1, Fig. 6.14",
    "three-contact compass walker (Moreau time-stepping) vs the ODE walker", "§2.4.1, §6.3",
    "Time-stepping handles the walker's contacts (stance foot, swing foot, hip; Fig. 6.14) "
    "without event location, at first order in dt (§2.4.1); its step map and period-one "
    "gait should converge to the event-driven walker's (§5.2).",
    "jaxbasin reproduce --only compass-contact (benchmarks/compass_contact.py adds dt = "
    "5·10^-4 τ and the learning)", _compass_contact,
    "6 start points at dt = 4, 2 ·10^-3 τ instead of 16 at 4, 2, 1 ·10^-3 τ (the gait is "
    "found at dt = 10^-3 either way)", ("compass-contact",), quick_seconds=55.0))
register(Reproduction(
    "push-recovery", "§5.1 (push recovery)", "four-link walker: push-recovery basin",
    "§5.1, §2.4",
    "Thesis §5.1's basin read-out (max_a Q > eps, Conjecture 5.1) on a multibody walker: "
    "which pushes (torso lean, hip velocity) the four-link walker on Moreau time-stepping "
    "recovers from, against a direct simulation search.",
    "jaxbasin reproduce --only push-recovery (benchmarks/push_recovery.py: the same run "
    "with its markdown section)", _push_recovery, systems=("four-link",),
    full_only="about 3 min of learning and validation rollouts on 2 cores"))
register(Reproduction(
    "balance", "§6.3 (Fig. 6.14–6.16)", "balance as contact modes: the compass walker",
    "§6.3",
    "Balance as sequences of contact configurations: one M-table per transition between "
    "non-fall configurations, connected with Algorithms 6.1/6.2, answers whether a "
    "configuration sequence (step, run, backward step, standing) is possible and from "
    "where.", "jaxbasin balance compass-contact", _balance, systems=("compass-contact",),
    opt_in="about 7 min or more on 2 cores (16 subtasks learned and each answer checked by "
           "simulation), longer than the rest of a full run"))

#: Figures of the thesis's experiments that no entry draws, and why.
NOT_REPRODUCED = (
    ("Fig. 6.8", "the simulated trajectory of three cycles 2→3→1→2: the library has no "
                 "experiment for it yet (the cycle's feasibility is Fig. 6.9's verdict)"),
    ("Fig. 6.6, 6.7, 6.10, 6.11", "schematics, nothing to compute"),
    ("Fig. 5.7a", "a 3-D surface of max_a Q on the slice: the same values are the colours of "
                  "the actuated basin figure (Fig. 5.6b)"),
)


# ---- the runner --------------------------------------------------------------------------


def _json_ready(value):
    if isinstance(value, Check):
        return asdict(value)
    if isinstance(value, dict):
        return {str(k): _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_ready(v) for v in value]
    return value


def run_one(entry: Reproduction, out, quick: bool = False) -> dict:
    """Run one entry into ``out/<key>``; returns its record (plain data): the entry's
    fields, ``status`` ("ok" or "failed", with ``error``), ``seconds`` (wall clock,
    compiling included), ``cpu_seconds`` (CPU time of the process, all threads: on a shared
    machine the wall clock grows with the load, this does not) and the outcome's fields
    (figure paths relative to ``out``)."""
    folder = Path(out) / entry.key
    folder.mkdir(parents=True, exist_ok=True)
    record = {k: getattr(entry, k) for k in ("key", "figure", "title", "section", "claim",
                                             "command", "quick", "systems")}
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        outcome = entry.run(quick, folder)
        if not outcome.checks and not outcome.no_reference:
            raise ValueError(f"experiment {entry.key!r} returned no comparison with a ground "
                             "truth and no reason why none exists (Outcome.no_reference)")
    except Exception as err:  # one failed experiment must not lose the others' report
        record.update(status="failed", seconds=time.perf_counter() - t0,
                      cpu_seconds=time.process_time() - c0,
                      error=f"{type(err).__name__}: {err}",
                      traceback=traceback.format_exc(limit=8))
        return record
    record.update(status="ok", seconds=time.perf_counter() - t0,
                  cpu_seconds=time.process_time() - c0, **_json_ready(asdict(outcome)))
    record["figures"] = [str(Path(p).resolve().relative_to(Path(out).resolve()))
                         for p in record["figures"]]
    return record




def _worker_init(problem_files) -> None:
    """A worker process: figures to files only, the parent's problem files loaded."""
    import matplotlib

    from jaxbasin.problems.registry import load_problem_files

    matplotlib.use("Agg")
    load_problem_files(list(problem_files))


def _worker_run(key: str, out: str, quick: bool) -> dict:
    return run_one(reproductions([key])[0], out, quick)


def _run_pooled(entries, out, quick, jobs, on_event):
    """Run ``entries`` in ``jobs`` worker processes (spawned: each compiles its own
    programs, so the two cores compile two experiments at once); yields (index, record)
    as they finish, starting the next entry whenever a worker is free."""
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    from jaxbasin.problems import registry

    pool = ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_worker_init, initargs=(registry.loaded_problem_files(),))
    todo = sorted(enumerate(entries), key=lambda ie: -ie[1].quick_seconds)
    running = {}
    try:
        while todo or running:
            while todo and len(running) < jobs:
                i, entry = todo.pop(0)
                if on_event:
                    on_event("start", i, len(entries), entry, None)
                running[pool.submit(_worker_run, entry.key, str(out), quick)] = i
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                yield running.pop(future), future.result()
    finally:
        pool.shutdown(wait=not todo and not running, cancel_futures=True)


def reproduce(out, quick: bool = False, only=None, on_event=None, jobs: int = 1) -> dict:
    """Run the entries (all, or the keys in ``only``) into ``out``; returns the run's record
    (plain data, what ``reproduce.json`` holds): ``quick``, ``jobs``, ``machine``,
    ``seconds`` (wall clock), ``cpu_seconds`` (summed over the experiments' processes),
    ``experiments`` (one ``run_one`` record each, in registration order), ``uncovered``
    (registered systems no entry exercises), ``left_out`` (keys of the entries this run
    leaves out: ``opt_in`` ones, and ``full_only`` ones at ``quick``; ``only`` naming them
    runs them) and ``not_reproduced`` (those entries with their reason and command, then
    ``NOT_REPRODUCED``).

    ``jobs`` > 1 runs that many experiments at once in worker processes (entries must then
    be registered at import of a module or problem file, not only in this process);
    ``on_event(kind, i, n, entry, record)`` is called with kind "start" and "done" (record
    None at "start"). Ctrl-C stops the run; the finished experiments are kept
    (``interrupted`` True)."""
    from jaxbasin.problems.registry import names

    entries = reproductions(only)
    left_out = [] if only is not None else [e for e in entries
                                            if e.opt_in or (quick and e.full_only)]
    entries = [e for e in entries if e not in left_out]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0, c0 = time.perf_counter(), time.process_time()
    started = time.strftime("%Y-%m-%d %H:%M:%S")
    records, interrupted = {}, False

    def serial():
        for i, entry in enumerate(entries):
            if on_event:
                on_event("start", i, len(entries), entry, None)
            yield i, run_one(entry, out, quick)

    runs = _run_pooled(entries, out, quick, jobs, on_event) if jobs > 1 and len(entries) > 1 \
        else serial()
    try:
        for i, record in runs:
            records[i] = record
            if on_event:
                on_event("done", i, len(entries), entries[i], record)
    except KeyboardInterrupt:
        interrupted = True
    covered = {s for e in REPRODUCTIONS.values() for s in e.systems}
    ordered = [records[i] for i in sorted(records)]
    parent = time.process_time() - c0
    return {"quick": bool(quick), "only": None if only is None else [e.key for e in entries],
            "jobs": jobs, "started": started, "machine": machine(),
            "seconds": time.perf_counter() - t0,
            "cpu_seconds": parent + (sum(r["cpu_seconds"] for r in ordered) if jobs > 1
                                     else 0.0),
            "interrupted": interrupted, "experiments": ordered,
            "uncovered": [n for n in names() if n not in covered],
            "left_out": [e.key for e in left_out],
            "not_reproduced": [list(x) for x in left_out_notes(left_out, quick)]
            + [list(x) for x in NOT_REPRODUCED]}


def left_out_notes(entries, quick: bool) -> list[tuple[str, str]]:
    """(figure, why) of the entries a run leaves out: opt-in ones, and full-size-only ones
    at ``--quick``; each names the command that runs it."""
    notes = []
    for e in entries:
        why = e.opt_in or (e.full_only if quick else "")
        kind = "opt-in, left out of every run unless named" if e.opt_in else \
            "left out at --quick"
        notes.append((f"{e.figure} (`{e.key}`, {e.title})",
                      f"{kind}: {why}. `jaxbasin reproduce --only {e.key}` runs it "
                      f"(the experiment alone: `{e.command}`)"))
    return notes


__all__ = ["NOT_REPRODUCED", "Check", "Outcome", "REPRODUCTIONS", "Reproduction", "at_least",
           "basin_checks", "learn_run", "left_out_notes", "machine", "register",
           "replace_fields", "reproduce",
           "reproductions", "run_one", "within"]
