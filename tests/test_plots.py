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
    x = ax.lines[0].get_xdata()
    assert x[-1] == total and np.all(np.diff(x) > 0) and x[-2] == (len(curve) - 1) * batch
    assert ax.get_title().startswith("gridworld: learning curve")
    assert any("last bin" in t for t in _legend_texts(fig))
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
