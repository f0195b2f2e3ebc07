"""The cubic-linear system's entries of ``jaxbasin reproduce``: its passive and controlled
basins (thesis §5.1.1, Fig. 5.3a/b) against the closed-form basins, its sweep over cell
sizes (§7.2), and the transition-table brackets (§7.2, causal dynamics).

The bracket entry touches two systems: the cubic's table (bracketed first, and alone at
``--quick``) and, at full size, the compass walker's; it lives here, with the system it
brackets first.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxbasin.problems.reproduce import (
    Check,
    Outcome,
    Reproduction,
    at_least,
    basin_checks,
    basin_scores,
    bracket_scores,
    learn_numbers,
    learn_run,
    learn_settings,
    save_png,
    sweep_run,
    within,
)


def _cubic(quick: bool, out: Path) -> Outcome:
    """``jaxbasin learn cubic`` passive and controlled (``--quick``: 10^5 episodes each):
    scores against the exact basins, max_a Q against the distance to the equilibrium, and
    the enlargement by control (Fig. 5.3a/b)."""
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
        numbers[name] = {**learn_numbers(summary), "value_distance_correlation": corr}
        settings[name] = learn_settings(summary)
    # "the basin of attraction is enlarged in correspondence with the theory"
    learned = [runs[k][0].mask.mean() for k in ("passive", "controlled")]
    exact = [runs[k][0].setup.reference.mean() for k in ("passive", "controlled")]
    ratio, ratio_exact = learned[1] / learned[0], exact[1] / exact[0]
    checks.append(within("enlargement by control: basin area controlled / passive", ratio,
                         ratio_exact, 0.05 * ratio_exact, "5 %"))
    numbers["enlargement"] = {"learned": ratio, "exact": ratio_exact}
    p, c = runs["passive"][1], runs["controlled"][1]
    return Outcome(f"passive {basin_scores(p)}; controlled {basin_scores(c)}; area x{ratio:.2f} "
                   f"(exact x{ratio_exact:.2f})", numbers, checks, None, figures, settings)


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
        opt, pes = bracket_scores(b.optimistic, ref), bracket_scores(b.pessimistic, ref)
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
        figures.append(save_png(fig, out, f"bracket_{system}.png"))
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


CUBIC_BASINS = Reproduction(
    "cubic", "Fig. 5.3a/b", "cubic-linear system, passive and controlled", "§5.1.1",
    "\"All states from which the goal state ... can be reached obtain a max(Q)-value larger "
    "than the maximum random initialization value. States closer to the equilibrium receive "
    "the largest max(Q)-value\" (simulation 1); with control \"the basin of attraction is "
    "enlarged in correspondence with the theory\" (simulation 2).",
    "jaxbasin learn cubic --passive && jaxbasin learn cubic", _cubic,
    "10^5 episodes per run instead of 4·10^5", ("cubic",))
CUBIC_SWEEP = Reproduction(
    "sweep-cubic", "§7.2 (sweep)", "cubic system: basin against cell size", "§7.2",
    "Open question: \"in the limit of infinitely fine discretization the region of "
    "attraction, as reconstructed from the action-value function, indeed equals the "
    "theoretical region of attraction\".", "jaxbasin sweep cubic",
    sweep_run("cubic", (12, 24, 48), 100), "grids 12, 24, 48 at 100 episodes per cell instead "
    "of 12, 24, 48, 96 at 200", ("cubic",))
TRANSITION_BRACKETS = Reproduction(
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
    "walker on the thesis grid at K = 8 (about 1–3 min)", ("cubic", "compass-walker"))

#: The entries of ``jaxbasin reproduce`` (``Problem.reproductions``).
REPRODUCTIONS = (CUBIC_BASINS, CUBIC_SWEEP, TRANSITION_BRACKETS)
