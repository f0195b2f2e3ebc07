"""Figures a reader understands without the code, and no backend chosen at import (issue 17).

The figures are drawn from small synthetic data (plots compute nothing, so no learning is
needed): every colour and line has a legend entry, never-credited cells are drawn in a
colour outside the value colormap, an edge that is not on the slice is not promised, and
learning curves end at the episode total.
"""

from __future__ import annotations

import os
import subprocess
import sys
from types import SimpleNamespace

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import to_rgba

from jaxbasin.basins.basin import compare_masks
from jaxbasin.learn.config import QConfig
from jaxbasin.learn.qlearning import _bin_curve
from jaxbasin.plots import figures
from jaxbasin.systems.bouncing_ball.plots import plot_bouncing_ball
from jaxbasin.systems.compass_walker.plots import plot_pd_basins
from jaxbasin.systems.gridworld.plots import plot_gridworld
from jaxbasin.systems.multi_surface_ball.plots import plot_switch_basins

MODULES = ("jaxbasin.plots", "jaxbasin.plots.figures", "jaxbasin.systems.multi_surface_ball.plots",
           "jaxbasin.systems.two_carts.plots", "jaxbasin.systems.multi_surface_ball.connect_run",
           "jaxbasin.problems.sweep", "jaxbasin.problems.outputs", "jaxbasin.cli.main")


def _python(code: str, **env) -> str:
    full = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    full.update(env)
    return subprocess.run([sys.executable, "-c", code], env=full, capture_output=True,
                          text=True, check=True, timeout=300).stdout.strip()


_MAIN = ("import contextlib, io, sys\nfrom jaxbasin.cli.main import main\n"
         "sys.argv = ['jaxbasin', 'systems']\n"
         "with contextlib.redirect_stdout(io.StringIO()):\n    main()\n"
         "import matplotlib\nprint(matplotlib.get_backend())\n")


def test_importing_the_library_keeps_the_backend():
    """A notebook's inline backend (here: svg, chosen before the import) survives importing
    every module that draws figures, and the command line keeps a backend it is given."""
    out = _python("import matplotlib; before = matplotlib.get_backend()\n"
                  + "".join(f"import {m}\n" for m in MODULES)
                  + "print(before, matplotlib.get_backend())\n" + _MAIN, MPLBACKEND="svg")
    assert out.split()[-3:] == ["svg", "svg", "svg"]


def test_the_command_line_chooses_agg():
    """Without MPLBACKEND the command line (``main()`` as the console script calls it) draws
    with Agg: it writes files and needs no display."""
    assert _python(_MAIN).splitlines()[-1] == "agg"


def _fake_experiment(reference=None, verified=True):
    """An Experiment-shaped object on a 20 × 16 slice: values rise with x; points with
    x < -0.5 were never credited; the reference is x > 0 unless given."""
    a, b = np.linspace(-1, 1, 20), np.linspace(-1, 1, 16)
    A, _ = np.meshgrid(a, b, indexing="ij")
    cfg = QConfig()
    value = np.where(A < -0.5, cfg.eps / 2, 0.5 + 0.4 * A)
    mask = value > cfg.eps
    ref = A > 0 if reference is None else reference
    ver = (A > 0.1) if verified else None
    setup = SimpleNamespace(axes={"x1": a, "x2": b}, cfg=cfg, reference=ref,
                            reference_name="analytic: x1 > 0", labels={}, name="cubic")
    return SimpleNamespace(setup=setup, value=value, mask=mask, verified=ver,
                           comparison=compare_masks(mask, ref),
                           verified_comparison=compare_masks(ver, ref) if verified else None)


def _legend_texts(fig):
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend()] + list(fig.legends)
    return [t.get_text() for lg in legends for t in lg.get_texts()]


def test_basin_figure_names_every_line_and_greys_uncredited_cells():
    fig = figures.plot_basin(_fake_experiment())
    texts = _legend_texts(fig)
    assert any(t.startswith("learned") for t in texts)
    assert any(t.startswith("verified") for t in texts)
    assert "reference: analytic: x1 > 0" in texts
    assert any(t.startswith("never credited") for t in texts)
    ax = fig.axes[0]
    assert "cubic" in ax.get_title()
    # the value image draws uncredited points (NaN) in the grey, outside viridis
    image = ax.get_images()[0]
    assert np.isnan(np.asarray(image.get_array(), float)).any()
    bad = np.asarray(image.get_cmap().get_bad())
    assert np.allclose(bad, to_rgba(figures.NEVER_CREDITED))
    palette = plt.get_cmap("viridis")(np.linspace(0, 1, 256))
    assert np.min(np.abs(palette - bad).sum(axis=1)) > 0.2
    # three edges drawn: learned, verified, reference
    assert len(ax.collections) == 3
    plt.close(fig)


def test_an_edge_off_the_slice_is_not_promised():
    exp = _fake_experiment(reference=np.ones((20, 16), bool), verified=False)
    fig = figures.plot_basin(exp)
    texts = _legend_texts(fig)
    ref = [t for t in texts if t.startswith("reference")]
    assert ref == ["reference: analytic: x1 > 0 (all of the slice: no edge)"]
    assert not any(t.startswith("verified") for t in texts)
    assert len(fig.axes[0].collections) == 1  # the learned edge only
    plt.close(fig)


def test_learning_curve_ends_at_the_episode_total():
    """Bins of ``batch`` finished episodes from the engine's own binning; the last one is
    short, and the curve's last point sits at the episode total."""
    batch, counts = 256, np.array([0, 100, 300, 200, 400, 37])  # episodes ending per step
    sums = 0.5 * counts
    curve = _bin_curve(counts, sums, batch)
    total = int(counts.sum())
    assert len(curve) == -(-total // batch)
    fig = figures.plot_learning_curve(curve, batch, episodes=total, system="gridworld")
    ax = fig.axes[0]
    x = np.concatenate([ln.get_xdata() for ln in ax.lines])  # the line, then the drain bins
    assert x[-1] == total and np.all(np.diff(x) > 0) and x[-2] == (len(curve) - 1) * batch
    assert ax.get_title().startswith("gridworld: learning curve")
    assert any(f"the last {batch:,} episodes to finish" in t for t in _legend_texts(fig))
    assert ax.get_xlim()[1] >= total
    with pytest.raises(ValueError, match="episodes"):
        figures.plot_learning_curve(curve, batch, episodes=total + batch)
    plt.close(fig)


def test_pd_basin_figure_has_a_legend_and_names_the_system():
    theta, dtheta = np.linspace(0, 0.8, 12), np.linspace(-1.2, 0, 10)
    T, D = np.meshgrid(theta, dtheta, indexing="ij")
    bound = D > -1.0 - T
    data = {"theta": theta, "dtheta": dtheta, "bound": bound,
            "basins": {25.0: bound & (D > -0.5), 50.0: bound & (D > -0.7)}}
    fig = plot_pd_basins(data, learned=bound | (D > -1.1))
    texts = _legend_texts(fig)
    assert any(t.startswith("PD basin") for t in texts)
    assert any(t.startswith("actuated bound") for t in texts)
    assert any(t.startswith("learned basin") for t in texts)
    assert all("compass walker" in ax.get_title() for ax in fig.axes)
    plt.close(fig)


def test_gridworld_figure_marks_goal_and_uncredited_cells_outside_the_colormap():
    value = np.array([[0.81, 0.9, 0.81], [0.9, 0.0, 0.9], [0.0, 0.9, 0.81]])  # (2,0): blocked
    move = np.zeros((3, 3, 2), int)
    fig = plot_gridworld(value, move, goal=(1, 1))
    image = fig.axes[0].get_images()[0]
    arr = np.asarray(image.get_array(), float)
    assert np.isnan(arr[1, 1]) and np.isnan(arr[2, 0]) and np.isfinite(arr[0, 0])
    texts = _legend_texts(fig)
    assert any(t.startswith("G:") for t in texts)
    assert any(t.startswith("never credited") for t in texts)
    assert all(ax.get_title().startswith("gridworld") for ax in fig.axes[:2])
    assert "learned value" in fig.axes[-1].get_ylabel()  # the colourbar says what colour is
    plt.close(fig)


def test_bouncing_ball_figures_explain_their_colours():
    x, dx = np.linspace(0.05, 9.95, 10), np.linspace(-14, 9, 12)
    X, DX = np.meshgrid(x, dx, indexing="ij")
    ball = {"x": x, "dx": dx, "eps": [0.8, 1.0], "goal_speed": 8.0,
            "basin": [X + DX ** 2 / 19.62 > 3, X + DX ** 2 / 19.62 > 5],
            "boundary": [(3 - dx ** 2 / 19.62, dx), (5 - dx ** 2 / 19.62, dx)]}
    fig = plot_bouncing_ball(ball)
    texts = _legend_texts(fig)
    for start in ("B:", "not in B", "analytic edge", "G:"):
        assert any(t.startswith(start) for t in texts), (start, texts)
    assert "bouncing ball" in fig._suptitle.get_text()
    plt.close(fig)
    row = {"from": 2, "to": 3, "learned": [ball["basin"][0], np.zeros_like(X, bool)],
           "boundaries": [[ball["boundary"][0]], []]}
    fig = plot_switch_basins({"x": x, "dx": dx, "subtasks": [row], "law": "velocity"})
    texts = _legend_texts(fig)
    assert any(t.startswith("learned basin") for t in texts)
    assert any(t.startswith("analytic edge") for t in texts)
    assert "empty: no state switches" in [t.get_text() for t in fig.axes[1].texts]
    plt.close(fig)


# ---- issue 27: each figure read alone ------------------------------------------------------


def _drawn(fig):
    """``fig`` drawn on an Agg canvas (pyplot figures and bare ``Figure`` objects alike);
    returns its renderer."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    if not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    fig.canvas.draw()
    return fig.canvas.get_renderer()


def _boxes(texts, renderer):
    return [t.get_window_extent(renderer) for t in texts if t.get_visible() and t.get_text()]


def _disjoint(boxes) -> bool:
    return not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])


def _tick_labels(axis):
    return [t for t in axis.get_ticklabels() if t.get_text()]


def _inside_figure(fig, artist, renderer) -> bool:
    box, page = artist.get_window_extent(renderer), fig.bbox
    return (box.x0 >= page.x0 - 1 and box.x1 <= page.x1 + 1 and box.y0 >= page.y0 - 1
            and box.y1 <= page.y1 + 1)


def _bracket_arrays():
    a, b = np.linspace(-2, 2, 30), np.linspace(-2, 2, 24)
    A, B = np.meshgrid(a, b, indexing="ij")
    return {"x1": a, "x2": b, "mask": A > -0.2, "lower": (A > 0.2) & (np.abs(B) < 1.5)}, A > 0


def test_bracket_title_fits_and_legend_says_inside_and_counts_cells():
    from jaxbasin.plots.transitions import plot_bracket

    arrays, ref = _bracket_arrays()
    long = ("cubic 40x40, K = 4: optimistic and pessimistic basins\n(point read-out; shaded: "
            "exact: max push u = 0.3 against the sink square, no time limit)")
    fig = plot_bracket(arrays, ["x1", "x2"], ref, title=long,
                       grid_cells={"mask": 820, "lower": 700, "total": 1600})
    renderer = _drawn(fig)
    title = fig.axes[0].title
    assert _inside_figure(fig, title, renderer), "the title runs past the figure's edge"
    assert title.get_text().replace("\n", " ").split() == long.replace("\n", " ").split()
    texts = _legend_texts(fig)
    opt = next(t for t in texts if t.startswith("optimistic"))
    pes = next(t for t in texts if t.startswith("pessimistic"))
    assert "inside the line" in opt and "inside the line" in pes
    assert f"{int(arrays['mask'].sum()):,} of {arrays['mask'].size:,} slice points" in opt
    assert "820 of 1,600 grid cells" in opt and "700 of 1,600 grid cells" in pes
    # the inside of each basin is hatched: a filled region, not only its edge
    hatched = [c for c in fig.axes[0].collections
               if any(getattr(c, "hatches", None) or [c.get_hatch()])]
    assert len(hatched) == 2


def _sweep_curves():
    grids = [[12, 12, 9, 9], [24, 24, 17, 17], [36, 36, 26, 26], [48, 48, 34, 34]]
    return {"cell_size": np.array([0.3, 0.15, 0.1, 0.075]),
            "cells": np.array([int(np.prod(g)) for g in grids]), "grid": grids,
            "iou": np.array([0.58, 0.66, 0.711, 0.86]),
            "precision": np.array([0.58, 0.66, 0.712, 0.875]),
            "recall": np.array([1.0, 1.0, 1.0, 0.98])}


def test_sweep_shows_iou_over_precision_zoomed_with_distinct_cell_ticks():
    curves = _sweep_curves()
    fig = figures.plot_sweep(curves, "compass-walker")
    ax = fig.axes[0]
    renderer = _drawn(fig)
    lines = {ln.get_label().split(":")[0].split(" ")[0]: ln for ln in ax.lines}
    iou, prec = lines["IoU"], lines["precision"]
    assert iou.get_zorder() > prec.get_zorder() and iou.get_markerfacecolor() == "none"
    assert iou.get_markersize() > prec.get_markersize()  # a ring around precision's marker
    assert not ax.xaxis_inverted() and ax.get_xscale() == "log"
    labels = _tick_labels(ax.xaxis)
    assert len(labels) == len(curves["cells"])  # one label per grid, no extra minor ones
    assert _disjoint(_boxes(labels, renderer))
    for label, n in zip(labels, curves["cells"], strict=True):
        assert f"{n:,} cells" in label.get_text()
    lo, hi = ax.get_ylim()
    scores = np.concatenate([curves[k] for k in ("iou", "precision", "recall")])
    assert lo > 0.3 and hi <= 1.05  # zoomed on the scores, not 0–1
    assert lo <= scores.min() and hi >= scores.max()
    plt.close(fig)


def test_cubic_basins_say_passive_or_controlled_and_the_colourbar_what_it_shows():
    titles = []
    for passive, n in ((True, 1), (False, 5)):
        exp = _fake_experiment()
        exp.setup.extras = {"passive": passive}
        exp.setup.task = SimpleNamespace(n_actions=n)
        fig = figures.plot_basin(exp)
        titles.append(fig.axes[0].get_title().split("\n")[0])
        bar = fig.axes[1].get_ylabel()
        assert "max_a Q (points above eps)" not in bar
        assert "learned value" in bar and "no unit" in bar
        plt.close(fig)
    assert "passive" in titles[0] and "controlled, 5 actions" in titles[1]
    assert titles[0] != titles[1]


def test_learning_curve_keeps_the_drain_bins_off_the_line():
    """The last ``batch`` episodes to finish are the ones still running when the last one
    started (long episodes over-represented): here they earn 1 where every other episode
    earns 0.2. The engine's own binning puts them in the last bins; the line must not end in
    that spike, and the bins are drawn apart and named."""
    batch = 100
    counts = np.full(50, 20)  # 1000 episodes, 20 ending per step
    sums = 0.2 * counts.astype(float)
    sums[-5:] = 1.0 * counts[-5:]  # the last 100 episodes to finish
    total = int(counts.sum())
    curve = _bin_curve(counts, sums, batch)
    assert curve[-1] == pytest.approx(1.0)  # the artefact is in the data
    fig = figures.plot_learning_curve(curve, batch, episodes=total, system="walker")
    ax = fig.axes[0]
    line = ax.lines[0]
    assert np.allclose(line.get_ydata(), 0.2)  # the policy's bins only
    assert line.get_xdata()[-1] == total - batch
    drain = ax.lines[1]
    assert drain.get_linestyle() == "None" and drain.get_xdata()[-1] == total
    assert any("last 100 episodes to finish" in t for t in _legend_texts(fig))
    assert ax.get_ylim()[1] < 0.5  # the range is the policy's; the spike sits on its edge
    assert [t.get_text() for t in ax.texts] == ["1 ↑"]  # with its value written
    plt.close(fig)
    # a run shorter than one batch has no steady bins to keep apart from
    assert not figures.drain_bins(np.array([50]), batch, 50).any()


def _conv():
    ok = np.array([1, 2, 1, 2, 2, 2])
    th0 = np.array([0.13, 0.12, 0.23, 0.17, 0.28, 0.27])
    dth0 = -th0
    ode = {"status": ok, "theta": np.where(ok == 1, th0 + 0.01, np.nan),
           "dtheta": np.where(ok == 1, dth0 - 0.02, np.nan)}
    contact = [dict(ode, theta=ode["theta"] + d) for d in (2e-3, 1e-3)]
    return {"dt": np.array([4e-3, 2e-3]), "theta0": th0, "dtheta0": dth0, "ode": ode,
            "contact": contact, "error": np.array([1.6e-3, 8.6e-4]),
            "mean_error": np.array([1.3e-3, 6.7e-4]), "slope": 0.94, "leg_mass": 1e-5}


def test_step_map_shows_every_start_point_explains_beta_and_labels_its_axes():
    from jaxbasin.systems.compass_contact.plots import plot_map_convergence

    fig = plot_map_convergence(_conv())
    renderer = _drawn(fig)
    left, right = fig.axes
    starts = sum(len(ln.get_xdata()) for ln in left.lines
                 if ln.get_label().startswith("start point"))
    assert starts == 6
    assert "2 of 6 start points strike, 4 fall" in left.get_title()
    assert "foot mass β = m/M = 1e-05" in right.get_title()
    for axis in (right.xaxis, right.yaxis):
        labels = _tick_labels(axis)
        assert len(labels) >= 2 and _disjoint(_boxes(labels, renderer))
    assert len(_tick_labels(right.yaxis)) >= 3


def _balance_summary():
    labs = ["ooo", "oxo", "xoo", "xxo"]
    rows = []
    for k, (f, t) in enumerate((f, t) for f in labs for t in labs):
        cells = 0 if (k % 5 == 3) else 50 + 20 * k
        rows.append({"from": f, "to": t, "keep": f == t, "label": f"{f}->{t}",
                     "basin_cells": cells, "start_cells": 386,
                     "basin_start_cells": min(cells, 386), "index": k})
    return rows


def test_balance_graph_keeps_edge_labels_off_the_fall_node_and_each_other():
    from jaxbasin.plots import balance as pb

    fig = pb.plot_configuration_graph(_balance_summary())
    renderer = _drawn(fig)
    ax = fig.axes[0]
    fall = next(p for p in ax.patches if getattr(p, "center", None) == pb.FALL_AT)
    fall_box = fall.get_window_extent(renderer)
    labels = [t for t in ax.texts if "/" in t.get_text()]
    assert len(labels) == 16
    boxes = _boxes(labels, renderer)
    assert not any(b.overlaps(fall_box) for b in boxes)
    assert _disjoint(boxes)
    assert "Fig. 6.15" in ax.get_title()
    plt.close(fig)


def test_balance_basins_mark_empty_subtasks_and_show_small_ones():
    from jaxbasin.plots import balance as pb

    rows = _balance_summary()
    proj = np.zeros((16, 8, 8))
    for r in rows:
        if r["basin_cells"]:
            proj[r["index"], 2:4, 2:4] = 1 / 64  # a basin of a few cells: a small share
    fig = pb.plot_subtask_basins(proj, rows, (-0.8, 0.8, -2, 1), ["θ (rad)", "θ' (rad/τ)"])
    panels = fig.axes[:16]
    for r, ax in zip(rows, panels, strict=True):
        assert ax.get_title().endswith(f"{r['basin_cells']:,} cells")
        said = " ".join(t.get_text() for t in ax.texts)
        if r["basin_cells"] == 0:
            assert "empty basin" in said and not ax.get_images()
        else:
            image = ax.get_images()[0]
            rgba = image.to_rgba(image.get_array())
            inside = rgba[2:4, 2:4].reshape(-1, 4)[:, :3]  # the basin's cells (transposed)
            assert np.all(inside.sum(axis=1) < 2.6)  # visibly coloured, not near-white
    plt.close(fig)


def test_balance_uses_names_its_axes_and_says_when_a_rule_does_not_help():
    from jaxbasin.plots import balance as pb

    uses = {"config": "oxo", "starts": 256, "decisions": 12, "explore": 0.1,
            "other": {"fall_rate": 0.56}, "eq6.9": {"fall_rate": 0.57},
            "eq6.10": {"fall_rate": 0.30}}
    traj = {"tracking": {"error": np.linspace(0.3, 1.1, 6), "fell": [False] * 5 + [True]},
            "recovery": {"error": np.linspace(0.3, 0.5, 6), "fell": [False] * 6,
                         "switched": [0, 1, 1, 0, 0, 0]},
            "bound": 0.3, "verify": {"balanced": True, "in_basin": [1] * 7,
                                     "reachable": [1] * 6}}
    fig = pb.plot_uses(uses, traj)
    left, right = fig.axes
    note = " ".join(t.get_text() for t in left.texts)
    assert "eq. 6.9: no better than Q_other alone" in note
    assert "eq. 6.10 falls less than Q_other alone" in note
    assert "fell" not in right.get_xlabel() and "push" in right.get_xlabel()
    texts = _legend_texts(fig)
    assert "tracking only (falls)" in texts and "switching to balance (does not fall)" in texts
    plt.close(fig)


def test_four_link_strip_has_no_position_ticks_and_its_time_labels_stay_apart():
    from jaxbasin.systems.multilink.plots import plot_stick_strip

    names = ["hip", "shoulder", "knee1", "foot1", "knee2", "foot2"]
    n = 50
    base = np.array([[0, 0.95], [0, 1.45], [-0.05, 0.5], [-0.15, 0], [0.05, 0.5], [0.15, 0]])
    run = {"points": np.repeat(base[None], n, axis=0), "t": np.linspace(0, 1, n),
           "contacts": np.zeros((n, 2), bool)}
    fig = plot_stick_strip(run, names)
    renderer = _drawn(fig)
    ax = fig.axes[0]
    assert not _tick_labels(ax.xaxis)  # frames are shifted: x is no position
    times = [t for t in ax.texts if t.get_text().startswith("t = ")]
    assert len(times) == 8 and _disjoint(_boxes(times, renderer))
    assert "Fig. 2.3" in ax.get_title() and "(m)" in ax.get_ylabel()
    assert any(t.get_text() == "0.5 m" for t in ax.texts)


def test_compass_contact_walk_has_a_title():
    from jaxbasin.systems.compass_contact.plots import plot_walk

    n = 101
    t = np.linspace(0, 2, n)
    run = {"t": t, "q": np.zeros((n, 4)), "hip": np.stack([t * 0.2, np.ones(n)], 1),
           "swing_foot": np.stack([t * 0.3, np.zeros(n)], 1),
           "contacts": np.zeros((n, 3), bool)}
    fig = plot_walk(run, every=20)
    renderer = _drawn(fig)
    title = fig.axes[0].get_title()
    assert title.startswith("three-contact compass walker: 100 time steps over 2.0 τ")
    assert _inside_figure(fig, fig.axes[0].title, renderer)


def test_bench_bars_have_separate_tick_labels_and_no_offset():
    fig = figures.plot_bench({"NumPy (vectorized)": 2.3e5, "jaxbasin (JAX)": 3.1e6}, "cubic")
    renderer = _drawn(fig)
    ax = fig.axes[0]
    assert ax.xaxis.get_offset_text().get_text() == ""
    labels = _tick_labels(ax.xaxis)
    assert len(labels) >= 3 and _disjoint(_boxes(labels, renderer))
    assert all(t.get_text().endswith((" M", " k")) or t.get_text() == "0" for t in labels)
    assert _inside_figure(fig, ax.xaxis.label, renderer)
    plt.close(fig)


def test_report_keeps_prose_out_of_the_command_span():
    from jaxbasin.problems.report import command_text

    assert (command_text("jaxbasin reproduce --only push-recovery (benchmarks/x.py: the "
                         "same run)")
            == "`jaxbasin reproduce --only push-recovery` (benchmarks/x.py: the same run)")
    assert command_text("jaxbasin learn cubic --passive && jaxbasin learn cubic") == (
        "`jaxbasin learn cubic --passive && jaxbasin learn cubic`")
