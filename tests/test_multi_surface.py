"""Multi-surface ball subtasks: integrator flight vs closed form, learned switch heights vs
the analytic derivation (both restitution laws), lossy cycles, figure data, and the CLI."""

import argparse
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbasin.basins import mbasin
from jaxbasin.cli_connect import add_connect_parser
from jaxbasin.experiments import multi_surface as ms
from jaxbasin.learn import bitset

EPS = (0.8, 1.0, 1.25)
CELL = 10.0 / 256  # height cell of the default grid
CYCLE = ms.parse_sequence([2, 3, 1, 2], cyclic=True)  # [(1, 2), (2, 0), (0, 1)]


@pytest.fixture(scope="module")
def learned():
    """Tables of the cycle and of M2->1 for both laws. The velocity law runs the hybrid
    integrator (the CLI's default path); the height law the closed-form flight, to keep
    compilation time down (both flights agree to 1e-6, test below)."""
    out = {}
    for law, transition in (("velocity", "integrator"), ("height", "closed_form")):
        setup = ms.MultiSurfaceSetup(law=law, transition=transition)
        tables = {p: ms.learn_subtask(setup, *p).m for p in CYCLE + [(1, 0)]}
        out[law] = (setup, tables)
    return out


@pytest.mark.parametrize("law", ms.LAWS)
def test_integrator_flight_matches_closed_form(law):
    ball = ms.effective_ball(EPS, (3.0, 6.0), law)
    rng = np.random.default_rng(0)
    h = rng.uniform(0.05, 10.0, 300).astype(np.float32)
    s = rng.integers(0, 3, 300)
    steps = ms.max_flight_steps(ball, 10.0, 0.05)
    x = jnp.stack([jnp.asarray(h), jnp.zeros(300, jnp.float32)], -1)
    got = np.asarray(ms.flight_batch(ball, x, jnp.asarray(s, jnp.int32), 0.05, steps))
    # Closed forms: the ball's own next_apex_height, and ε² h / ε h from the law directly.
    own = np.asarray(jax.vmap(ball.next_apex_height)(jnp.asarray(h), jnp.asarray(s)))
    want = np.array([ms.height_ratio(EPS[k], law) for k in s]) * h
    # Free flight is a quadratic in t, reproduced exactly by RK4 and the cubic event model:
    # only float32 round-off is left (measured max 6e-7 relative).
    np.testing.assert_allclose(got, want, rtol=1e-5)
    np.testing.assert_allclose(own, want, rtol=1e-6)


def test_analytic_heights_by_hand():
    v = ms.analytic_switch_intervals(EPS, (3, 6), CYCLE, True, "velocity", 10.0)
    h = ms.analytic_switch_intervals(EPS, (3, 6), CYCLE, True, "height", 10.0)
    assert v["possible"] and h["possible"]
    # Disconnected: the levels (L1, L2, L1); connected: 6/1.25² = 3.84, 6, 0.64·6 = 3.84 for
    # velocity restitution, the thesis's 6/1.25 = 4.8, 6, 0.8·6 = 4.8 for the height law.
    assert [lo for lo, _ in v["goal"]] == [3.0, 6.0, 3.0]
    np.testing.assert_allclose([lo for lo, _ in v["reduced"]], [3.84, 6.0, 3.84], rtol=1e-12)
    np.testing.assert_allclose([lo for lo, _ in h["reduced"]], [4.8, 6.0, 4.8], rtol=1e-12)
    # Upper ends from the window h_max = 10: 10/1.25² = 6.4 on the M2->3 switch.
    np.testing.assert_allclose(v["reduced"][0][1], 6.4, rtol=1e-9)


@pytest.mark.parametrize("law", ms.LAWS)
def test_learned_cycle_heights_match_analytic(learned, law):
    setup, tables = learned[law]
    res = ms.connect(setup, CYCLE, tables, cyclic=True)
    oracle = ms.analytic_switch_intervals(EPS, (3, 6), CYCLE, True, law, 10.0)
    assert res["possible"] is True and oracle["possible"]
    edges = setup.edges
    for k, row in enumerate(res["subtasks"]):
        (lo_g, _), (lo_r, hi_r) = oracle["goal"][k], oracle["reduced"][k]
        # The reported height is the lower edge of the lowest goal cell; the exact value
        # lies in that cell (or, if no sample hit the cell's feasible part, in the one
        # below it): within one cell either way.
        assert abs(row["min_switch_height"] - lo_r) <= CELL, (k, row, lo_r)
        assert abs(row["min_switch_height_disconnected"] - lo_g) <= CELL, (k, row, lo_g)
        red = res["result"].goal_red[k]
        top = edges[np.flatnonzero(red)[-1] + 1]
        assert abs(top - hi_r) <= CELL, (k, top, hi_r)
        # Reduced basin over the entry cells: start heights h with r h in [lo, hi).
        r = oracle["ratios"][CYCLE[k][0]]
        centres = 0.5 * (edges[1:] + edges[:-1])
        want = ((r * centres >= lo_r) & (r * centres < hi_r)).sum()
        assert abs(row["reduced_basin_cells"] - want) <= 2, (k, row, want)
    # The connection really reduced M2->3 and M1->2 (3.0 -> 3.84 / 4.8).
    assert res["subtasks"][0]["min_switch_height"] > 3.0 + 10 * CELL
    assert res["simple"] == [False, True, True]


def test_lossy_cycle_is_impossible_though_each_connection_is_possible(learned):
    # 2 -> 1 -> 2: height ratio 0.64 per cycle, so each pass raises the lowest workable
    # height by 1/0.64 until it leaves the window.
    setup, tables = learned["velocity"]
    pairs = ms.parse_sequence([2, 1, 2], cyclic=True)
    once = ms.connect(setup, pairs, tables, cyclic=False)
    assert once["possible"] is True
    for p in (pairs, pairs[::-1]):
        assert ms.connect(setup, list(p), tables, cyclic=False)["possible"] is True
    res = ms.connect(setup, pairs, tables, cyclic=True)
    oracle = ms.analytic_switch_intervals(EPS, (3, 6), pairs, True, "velocity", 10.0)
    assert res["possible"] is False and oracle["possible"] is False
    assert res["passes"] >= 2
    assert all(row["min_switch_height"] is None for row in res["subtasks"])


def entry_basin_min(setup, m, start):
    task = setup.task(start, 0)
    b = np.asarray(mbasin.basin(m, mbasin.full_region(task.n_goal)))[task.entry_cells()]
    return setup.edges[np.flatnonzero(b)[0]]


def test_waiting_on_the_bouncy_surface_gains_height(learned):
    # M3->1, velocity law, surface 3 at ε = 1.25 (height x 1.5625 per bounce). Switching at
    # the next apex (horizon 1) needs a start height 6 / 1.5625 = 3.84 (double shift at L2).
    # With one apex to spare (horizon 2) two routes open: wait on 3 and double-shift,
    # 6 / 1.5625² = 2.4576, or single-shift to 2 at the first apex (needs 1.5625 h >= L1)
    # and 2 -> 1 at the second (ε2 = 1 keeps the height >= L1): 3 / 1.5625 = 1.92, the min.
    setup, tables = learned["velocity"]
    assert abs(entry_basin_min(setup, tables[(2, 0)], 2) - 3.84) <= CELL
    # 16 rounds of 4096: a two-apex route needs M of its second state learned in an earlier
    # round, and a given route is drawn with probability 1/6 per episode from a cell.
    wait = ms.MultiSurfaceSetup(horizon=2, transition="closed_form", episodes=65536)
    m = ms.learn_subtask(wait, 2, 0).m
    assert abs(entry_basin_min(wait, m, 2) - 1.92) <= CELL
    # Without the intermediate surface (only the direct double shift), 2.4576: the states
    # that went via surface 2 are those whose M entry holds only the (1 -> ...) route; check
    # the analytic split on the k = 0 entries: below 2.4576 only shift -1 (to surface 2) works.
    task = wait.task(2, 0)
    entry = np.flatnonzero(task.entry_cells())
    works = np.asarray(bitset.any_bits(jnp.asarray(m)))[entry]  # (cells, actions)
    centres = 0.5 * (wait.edges[1:] + wait.edges[:-1])
    low = (centres > 1.92 + CELL) & (centres < 2.4576 - CELL)
    shift_m1, stay = 1, 2  # action index = shift + 2
    assert works[low, shift_m1].all() and not works[low, stay].any()
    mid = (centres > 2.4576 + CELL) & (centres < 3.84 - CELL)
    assert works[mid, stay].all()  # waiting on 3 works from 2.4576 up


def test_sequence_and_setup_validation():
    with pytest.raises(ValueError, match="1..3"):
        ms.parse_sequence([2, 4], False)
    with pytest.raises(ValueError, match="at least two"):
        ms.parse_sequence([2], False)
    with pytest.raises(ValueError, match="end on the surface"):
        ms.parse_sequence([2, 3, 1], True)
    with pytest.raises(ValueError, match="restitution"):
        ms.MultiSurfaceSetup(restitutions=(0.8, -1.0, 1.25))
    with pytest.raises(ValueError, match="L1 <= L2"):
        ms.MultiSurfaceSetup(levels=(6.0, 3.0))
    with pytest.raises(ValueError, match="restitution_law"):
        ms.MultiSurfaceSetup(law="energy")
    assert ms.mtable_bytes(256) == 3 * 256 * 5 * 8 * 4


def test_bouncing_ball_basins_match_energy_threshold():
    data = ms.bouncing_ball_basins(n=(40, 50))
    x, dx = np.meshgrid(data["x"], data["dx"], indexing="ij")
    energy = x + dx ** 2 / (2 * 9.81)
    for basin, e_star in zip(data["basin"], data["energy_threshold"], strict=True):
        want = energy > e_star
        bad = basin != want
        # Disagreement only at points within float32 distance of the boundary.
        assert np.all(np.abs(energy[bad] - e_star) < 1e-3 * e_star), np.sum(bad)
        assert 0 < want.sum() < want.size
    # ε < 1: part of G (x = 0, c < x' < c/ε) lies outside B; ε >= 1: G inside B.
    c = data["goal_speed"]
    assert c ** 2 / (2 * 9.81) < data["energy_threshold"][0]
    assert c ** 2 / (2 * 9.81) >= data["energy_threshold"][2]


def test_switch_basins_xdx_and_plots(learned, tmp_path):
    setup, tables = learned["velocity"]
    res = ms.connect(setup, CYCLE, tables, cyclic=True)
    data = ms.switch_basins_xdx(setup, res, n=(40, 50))
    x, dx = np.meshgrid(data["x"], data["dx"], indexing="ij")
    energy = x + dx ** 2 / (2 * 9.81)
    for row in data["subtasks"]:
        apex = np.where(dx > 0, energy, row["ratio"] * energy)
        for r in (0, 1):
            learned_mask, analytic = row["learned"][r], row["analytic"][r]
            lo, hi = row["intervals"][r]
            bad = learned_mask != analytic
            # Learned G is cell-granular: disagreement only within one cell of an end.
            dist = np.minimum(np.abs(apex - lo), np.abs(apex - hi))
            assert np.all(dist[bad] <= CELL + 1e-4), (row["from"], r, dist[bad].max())
            assert analytic.sum() > 0
    from jaxbasin.plots.multi_surface import plot_bouncing_ball, plot_switch_basins

    plot_switch_basins(data).savefig(tmp_path / "switch.png")
    plot_bouncing_ball(ms.bouncing_ball_basins(n=(10, 10))).savefig(tmp_path / "ball.png")
    assert (tmp_path / "switch.png").stat().st_size > 1000


def _parser():
    p = argparse.ArgumentParser()
    add_connect_parser(p.add_subparsers(dest="command", required=True))
    return p


def test_cli_connect_json_and_cache(learned, tmp_path, capsys):
    args = _parser().parse_args(["connect", "--sequence", "2,3,1,2", "--cyclic", "--json",
                                 "--out", str(tmp_path)])
    assert args.func(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["possible"] is True and isinstance(out["passes"], int)
    setup, tables = learned["velocity"]
    want = ms.connect(setup, CYCLE, tables, cyclic=True)["subtasks"]  # same seeds, same tables
    assert [(r["from"], r["to"]) for r in out["subtasks"]] == [(2, 3), (3, 1), (1, 2)]
    for got, ref in zip(out["subtasks"], want, strict=True):
        for key in ("min_switch_height", "basin_cells", "reduced_basin_cells"):
            assert got[key] == ref[key]
    assert out["mtable_bytes_256"] == 122_880
    assert sorted(out["learned"]) == ["M1->2", "M2->3", "M3->1"]
    assert all(v["source"] == "learned" for v in out["learned"].values())
    # Second call: from the cache, no learning.
    assert args.func(args) == 0
    again = json.loads(capsys.readouterr().out)
    assert all(v["source"] == "cache" for v in again["learned"].values())
    assert again["subtasks"] == out["subtasks"]


@pytest.mark.parametrize("argv, match", [
    (["--sequence", "2,4"], "1..3"),
    (["--sequence", "2"], "at least two"),
    (["--sequence", "2,3,1", "--cyclic"], "end on the surface"),
    (["--sequence", "2,3", "--restitution", "0.8,1"], "3 comma-separated"),
    (["--sequence", "2,3", "--restitution", "0.8,-1,1.25"], "restitution"),
    (["--sequence", "2,3", "--levels", "6,3"], "L1 <= L2"),
    (["--sequence", "2,3", "--grid", "0"], "grid"),
])
def test_cli_connect_rejects_bad_input(argv, match, tmp_path):
    args = _parser().parse_args(["connect", *argv, "--out", str(tmp_path)])
    with pytest.raises(ValueError, match=match):
        args.func(args)
