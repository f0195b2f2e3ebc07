"""Multi-surface ball subtasks: integrator flight vs closed form, learned switch heights vs
the analytic derivation (both restitution laws), lossy cycles, figure data, and the CLI."""

import argparse
import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbasin.basins import mbasin
from jaxbasin.cli.connect import add_connect_parser
from jaxbasin.learn import bitset
from jaxbasin.systems.bouncing_ball.exact import bouncing_ball_basins
from jaxbasin.systems.multi_surface_ball.connect import (
    MultiSurfaceSetup,
    connect,
    learn_subtask,
    mtable_bytes,
    parse_sequence,
    round_height_ratios,
)
from jaxbasin.systems.multi_surface_ball.exact import analytic_switch_intervals
from jaxbasin.systems.multi_surface_ball.figures import switch_basins_xdx
from jaxbasin.systems.multi_surface_ball.flight import (
    LAWS,
    apex_flight_batch,
    effective_ball,
    flight_batch,
    height_ratio,
    max_flight_steps,
)

EPS = (0.8, 1.0, 1.25)
CELL = 10.0 / 256  # height cell of the default grid
CYCLE = parse_sequence([2, 3, 1, 2], cyclic=True)  # [(1, 2), (2, 0), (0, 1)]


@pytest.fixture(scope="module")
def learned():
    """Tables of the cycle and of M2->1 for both laws. The velocity law runs the hybrid
    integrator (the CLI's default path); the height law the closed-form flight, to keep
    compilation time down (both flights agree to 1e-6, test below)."""
    out = {}
    for law, transition in (("velocity", "integrator"), ("height", "closed_form")):
        setup = MultiSurfaceSetup(law=law, transition=transition)
        tables = {p: learn_subtask(setup, *p).m for p in CYCLE + [(1, 0)]}
        out[law] = (setup, tables)
    return out


@pytest.mark.parametrize("law", LAWS)
def test_integrator_flight_matches_closed_form(law):
    ball = effective_ball(EPS, (3.0, 6.0), law)
    rng = np.random.default_rng(0)
    h = rng.uniform(0.05, 10.0, 300).astype(np.float32)
    s = rng.integers(0, 3, 300)
    steps = max_flight_steps(ball, 10.0, 0.05)
    x = jnp.stack([jnp.asarray(h), jnp.zeros(300, jnp.float32)], -1)
    got = np.asarray(flight_batch(ball, x, jnp.asarray(s, jnp.int32), 0.05, steps))
    # Closed forms: the ball's own next_apex_height, and ε² h / ε h from the law directly.
    own = np.asarray(jax.vmap(ball.next_apex_height)(jnp.asarray(h), jnp.asarray(s)))
    want = np.array([height_ratio(EPS[k], law) for k in s]) * h
    # Free flight is a quadratic in t, reproduced exactly by RK4 and the cubic event model:
    # only float32 round-off is left (measured max 6e-7 relative).
    np.testing.assert_allclose(got, want, rtol=1e-5)
    np.testing.assert_allclose(own, want, rtol=1e-6)


@pytest.mark.parametrize("law", LAWS)
def test_apex_flight_is_the_integrator_flight(law):
    # apex_flight (the engine's flight: plain RK4 steps under a superset test of the event
    # detection, the integrator's own segments only where an event may lie) against
    # integrate_until_stop: the same apexes to float32 rounding (measured: 95 % bit for bit,
    # at most 8 ulp, 5.6e-7 relative) and the same flights without an apex, from rest and
    # moving starts, starts so low that bounce and apex share a step, and too few steps.
    ball = effective_ball(EPS, (3.0, 6.0), law)
    rng = np.random.default_rng(1)
    n = 3000
    h = np.concatenate([rng.uniform(0.0, 10.0, n), np.geomspace(1e-7, 1e-1, 200)])
    dx = np.concatenate([np.zeros(n // 2), rng.uniform(-15, 15, n - n // 2), np.zeros(200)])
    x = jnp.asarray(np.stack([h, dx], -1), jnp.float32)
    s = jnp.asarray(rng.integers(0, 3, h.shape[0]), jnp.int32)
    for steps in (max_flight_steps(ball, 10.0, 0.05, 15.0), 30, 2):
        want = np.asarray(flight_batch(ball, x, s, 0.05, steps))
        got = np.asarray(apex_flight_batch(ball, x, s, 0.05, steps))
        np.testing.assert_array_equal(np.isinf(got), np.isinf(want))
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=0)
        assert 0.9 < np.mean(got == want)
    assert np.isinf(want).mean() > 0.5  # 2 steps: mostly no apex
    task = MultiSurfaceSetup(law=law).task(1, 2)
    from jaxbasin.tasks import check_task
    check_task(task, m_engine=True)


def test_analytic_heights_by_hand():
    v = analytic_switch_intervals(EPS, (3, 6), CYCLE, True, "velocity", 10.0)
    h = analytic_switch_intervals(EPS, (3, 6), CYCLE, True, "height", 10.0)
    assert v["possible"] and h["possible"]
    # Disconnected: the levels (L1, L2, L1); connected: 6/1.25² = 3.84, 6, 0.64·6 = 3.84 for
    # velocity restitution, the thesis's 6/1.25 = 4.8, 6, 0.8·6 = 4.8 for the height law.
    assert [lo for lo, _ in v["goal"]] == [3.0, 6.0, 3.0]
    np.testing.assert_allclose([lo for lo, _ in v["reduced"]], [3.84, 6.0, 3.84], rtol=1e-12)
    np.testing.assert_allclose([lo for lo, _ in h["reduced"]], [4.8, 6.0, 4.8], rtol=1e-12)
    # Upper ends from the window h_max = 10: 10/1.25² = 6.4 on the M2->3 switch.
    np.testing.assert_allclose(v["reduced"][0][1], 6.4, rtol=1e-9)


@pytest.mark.parametrize("law", LAWS)
def test_learned_cycle_heights_match_analytic(learned, law):
    setup, tables = learned[law]
    res = connect(setup, CYCLE, tables, cyclic=True)
    oracle = analytic_switch_intervals(EPS, (3, 6), CYCLE, True, law, 10.0)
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
    pairs = parse_sequence([2, 1, 2], cyclic=True)
    once = connect(setup, pairs, tables, cyclic=False)
    assert once["possible"] is True
    for p in (pairs, pairs[::-1]):
        assert connect(setup, list(p), tables, cyclic=False)["possible"] is True
    res = connect(setup, pairs, tables, cyclic=True)
    oracle = analytic_switch_intervals(EPS, (3, 6), pairs, True, "velocity", 10.0)
    assert res["possible"] is False and oracle["possible"] is False
    # Decided on the whole height axis, not only in the window: R = 0.64 < 1.
    assert res["verdict"] == "impossible" and "height-losing" in res["reason"]
    assert not forward_possible([0.64, 1.0, 1.5625], (3, 6), pairs, True)[0]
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
    wait = MultiSurfaceSetup(horizon=2, transition="closed_form", episodes=65536)
    m = learn_subtask(wait, 2, 0).m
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
        parse_sequence([2, 4], False)
    with pytest.raises(ValueError, match="at least two"):
        parse_sequence([2], False)
    with pytest.raises(ValueError, match="end on the surface"):
        parse_sequence([2, 3, 1], True)
    with pytest.raises(ValueError, match="restitution"):
        MultiSurfaceSetup(restitutions=(0.8, -1.0, 1.25))
    with pytest.raises(ValueError, match="L1 <= L2"):
        MultiSurfaceSetup(levels=(6.0, 3.0))
    with pytest.raises(ValueError, match="restitution_law"):
        MultiSurfaceSetup(law="energy")
    assert mtable_bytes(256) == 3 * 256 * 5 * 8 * 4


def test_bouncing_ball_basins_match_energy_threshold():
    data = bouncing_ball_basins(n=(40, 50))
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
    res = connect(setup, CYCLE, tables, cyclic=True)
    data = switch_basins_xdx(setup, res, n=(40, 50))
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
    from jaxbasin.systems.bouncing_ball.plots import plot_bouncing_ball
    from jaxbasin.systems.multi_surface_ball.plots import plot_switch_basins

    plot_switch_basins(data).savefig(tmp_path / "switch.png")
    plot_bouncing_ball(bouncing_ball_basins(n=(10, 10))).savefig(tmp_path / "ball.png")
    assert (tmp_path / "switch.png").stat().st_size > 1000


#: ``jaxbasin connect`` of the ball (its connect plan).
CONNECT = ["connect", "multi-surface-ball"]


def _parser():
    p = argparse.ArgumentParser()
    add_connect_parser(p.add_subparsers(dest="command", required=True))
    return p


def test_cli_connect_json_and_cache(learned, tmp_path, capsys):
    args = _parser().parse_args([*CONNECT, "--sequence", "2,3,1,2", "--cyclic", "--json",
                                 "--out", str(tmp_path)])
    assert args.func(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["possible"] is True and isinstance(out["passes"], int)
    # R = 0.64 · 1.5625 = 1: decided inside the window by Algorithm 6.2, no reason needed.
    assert out["verdict"] == "possible" and out["method"] == "alg-6.2"
    assert out["reason"] is None and out["settings"]["h_max"] == 10.0
    setup, tables = learned["velocity"]
    want = connect(setup, CYCLE, tables, cyclic=True)["subtasks"]  # same seeds, same tables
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
    (["--sequence", "2,3", "--grid", "1"], "grid"),
])
def test_cli_connect_rejects_bad_input(argv, match, tmp_path):
    args = _parser().parse_args([*CONNECT, *argv, "--out", str(tmp_path)])
    with pytest.raises(ValueError, match=match):
        args.func(args)


# ---- verdicts beyond the window (issue 10, item 5) ------------------------------------------


def exact_tables(setup, pairs):
    """M-tables of horizon-1 subtasks from the closed form, cell by cell, without the
    learning engine: entry cell [e_c, e_c+1) on surface a reaches, with the shift b - a,
    every goal cell that meets [max(r_a e_c, L), min(r_a e_c+1, h_max)) (the union over
    the cell's start heights, which is what learning converges to)."""
    assert setup.horizon == 1
    edges, n = setup.edges, setup.n_cells
    lv = (0.0, *setup.levels)
    out = {}
    for a, b in dict.fromkeys(pairs):
        task = setup.task(a, b)
        r = height_ratio(setup.restitutions[a], setup.law)
        lo = np.maximum(r * edges[:-1], lv[abs(b - a)])
        hi = np.minimum(r * edges[1:], setup.h_max)
        hit = (edges[None, :-1] < hi[:, None]) & (edges[None, 1:] > lo[:, None])  # (c, g)
        bits = np.zeros((task.n_cells, task.n_actions, n), bool)
        bits[a * n:(a + 1) * n, b - a + 2] = hit & (lo < hi)[:, None]
        out[(a, b)] = bitset.np_pack(bits)
    return out


def forward_possible(ratios, levels, pairs, cyclic, h_lo=1e-3, h_hi=1e12, rounds=3000):
    """Ground truth without a window, by brute force: start apexes on a log grid over
    [h_lo, h_hi], each subtask a -> b multiplies the apex by r_a and needs the result >= L
    of its shift; a cycle must survive ``rounds`` rounds, or a round that loses no start
    (a cycle with R <= 0.8 kills over 100 grid points a round). Returns (possible, lowest
    start)."""
    lv = (0.0, *levels)
    h0 = np.geomspace(h_lo, h_hi, 20001)
    h, alive = h0.copy(), np.ones(h0.shape, bool)
    np.seterr(over="ignore")  # gaining cycles overflow to inf, which is still >= L
    for _ in range(rounds if cyclic else 1):
        before = alive.copy()
        for a, b in pairs:
            h = h * ratios[a]
            alive &= h >= lv[abs(b - a)]
        if not alive.any():
            return False, None
        if (alive == before).all():  # a whole round lost no start: the survivors stay
            break                    # (a losing round kills the lowest grid points)
    return True, float(h0[alive][0])


def test_exact_tables_hold_the_learned_ones(learned):
    """The test's tables from the closed form contain every learned entry (integrator
    tables), and each entry learning missed is a sliver: the part of the start cell that
    lands in that goal cell is under 30 % of it, which about 13 random starts per (cell,
    action) miss with probability >= 1 %."""
    setup, tables = learned["velocity"]
    exact = exact_tables(setup, CYCLE)
    edges, n = setup.edges, setup.n_cells
    for a, b in CYCLE:
        got = np.asarray(bitset.unpack(tables[(a, b)], n))
        want = np.asarray(bitset.unpack(exact[(a, b)], n))
        assert not (got & ~want).any(), (a, b)
        assert (want & ~got).sum() < 0.1 * want.sum(), (a, b)
        r = height_ratio(setup.restitutions[a], setup.law)
        lo_l = (0.0, *setup.levels)[abs(b - a)]
        for cell, _, g in np.argwhere(want & ~got):
            c = cell - a * n
            lo = max(r * edges[c], lo_l, edges[g])
            hi = min(r * edges[c + 1], setup.h_max, edges[g + 1])
            assert (hi - lo) / (r * (edges[c + 1] - edges[c])) < 0.3, (a, b, c, g)


ISSUE_CYCLE = dict(restitutions=(0.9, 1.0, 1.25), levels=(3.0, 6.0))  # 2,3,1,2 gains 1.27
ISSUE_SEQ = dict(restitutions=(0.7, 1.0, 1.2), levels=(4.0, 8.0))  # 1 -> 3 needs 16.3


def test_issue_cases_through_the_api():
    # A cycle gaining height: the window holds one round (start 3.84 .. 6.4 on surface 2)
    # but no fixed point; the truth (no window) is "possible".
    setup = MultiSurfaceSetup(**ISSUE_CYCLE)
    assert round_height_ratios(setup, CYCLE)[0] == pytest.approx(0.81 * 1.5625)
    res = connect(setup, CYCLE, exact_tables(setup, CYCLE), cyclic=True)
    assert forward_possible([0.81, 1.0, 1.5625], (3, 6), CYCLE, True)[0]
    assert analytic_switch_intervals(*ISSUE_CYCLE.values(), CYCLE, True, "velocity",
                                        10.0)["possible"] is False  # the window alone
    assert res["verdict"] == "possible" and res["possible"] is True
    assert res["method"] == "one-round" and "height-gaining" in res["reason"]
    unbounded = analytic_switch_intervals(*ISSUE_CYCLE.values(), CYCLE, True, "velocity",
                                             math.inf)
    for row, (lo, _) in zip(res["subtasks"], unbounded["reduced"], strict=True):
        assert lo - CELL <= row["min_switch_height"] <= lo + CELL, (row, lo)
    # 1 -> 3: shift 2 from surface 1 needs 0.49 h >= 8, h >= 16.33, above the window 10.
    pairs = parse_sequence([1, 3], False)
    low = MultiSurfaceSetup(**ISSUE_SEQ)
    res = connect(low, pairs, exact_tables(low, pairs), cyclic=False)
    assert res["verdict"] == "undecided" and res["possible"] is None
    assert "--h-max" in res["reason"] and "above h_max = 10" in res["reason"]
    high = MultiSurfaceSetup(**ISSUE_SEQ, h_max=20.0)
    res = connect(high, pairs, exact_tables(high, pairs), cyclic=False)
    ok, start = forward_possible([0.49, 1.0, 1.44], (4, 8), pairs, False)
    step = (1e12 / 1e-3) ** (1 / 20000)  # the brute force's start grid
    assert ok and 8 / 0.49 <= start <= 8 / 0.49 * step
    assert res["verdict"] == "possible" and res["reason"] is None
    cell = 20.0 / 256
    h = res["subtasks"][0]["min_switch_height"]
    assert 8.0 - cell <= h <= 8.0  # the lower edge of the cell holding 0.49 * 16.33 = 8


def cell_slack(ratios, pairs, k, cyclic, width):
    """How far below the true lowest switch height of subtask k the cell-level sets can
    report: the reported height is a cell's lower edge (one width), and a goal cell of k is
    kept if *some* height in it hands over into the next subtask's lowest kept cell, whose
    own deficit shrinks by that subtask's ratio: D_k = w + D_{k+1} / r_{start of k+1}, along
    the rest of the sequence (to the end; for a cycle one full round, back to k)."""
    n = len(pairs)
    chain = [(k + i) % n for i in range(n + 1)] if cyclic else list(range(k, n))
    d = width
    for j in reversed(chain[1:]):
        d = width + d / ratios[pairs[j][0]]
    return d if len(chain) > 1 else width


def _sample_case(rng):
    """A random horizon-1 problem: ε, L, law, a sequence of 2-4 surfaces with no repeats
    (cyclic or not), h_max. Cycles whose height ratio R lies in [0.8, 1) are skipped: there
    the window's height cells (width h_max / 256 against heights >= L1 >= 2) could round a
    losing cycle into a closed set, which the verdict overrides, but the test's "decided"
    expectation would not be sharp."""
    while True:
        eps = tuple(float(e) for e in rng.uniform(0.6, 1.35, 3))
        l1 = float(rng.uniform(2.0, 4.0))
        l2 = float(rng.uniform(l1, 8.0))
        law = str(rng.choice(LAWS))
        cyclic = bool(rng.random() < 0.6)
        n = int(rng.integers(2, 5))
        seq = [int(rng.integers(1, 4))]
        while len(seq) < n:
            seq.append(int(rng.choice([s for s in (1, 2, 3) if s != seq[-1]])))
        if cyclic:
            if seq[-1] == seq[0]:
                continue
            seq.append(seq[0])
        h_max = float(l2 * rng.uniform(1.1, 3.0))
        pairs = parse_sequence(seq, cyclic)
        r = [height_ratio(e, law) for e in eps]
        big = math.prod(r[a] for a, _ in pairs)
        if cyclic and 0.8 <= big < 1.0:
            continue
        return eps, (l1, l2), law, pairs, cyclic, h_max, r


def test_random_verdicts_against_brute_force_and_the_analytic_oracle():
    """80 random problems on exact tables: a verdict is never wrong against the brute-force
    truth without a window; it is decided wherever a smaller window (3 % lower, levels 3 %
    higher) already decides it by the analytic oracle; a reported switch height is never
    below the true lowest one (less one cell). All three verdicts occur."""
    rng = np.random.default_rng(10)
    seen = {"possible": 0, "impossible": 0, "undecided": 0}
    for _ in range(80):
        eps, lv, law, pairs, cyclic, h_max, r = _sample_case(rng)
        setup = MultiSurfaceSetup(restitutions=eps, levels=lv, law=law, h_max=h_max)
        res = connect(setup, pairs, exact_tables(setup, pairs), cyclic=cyclic)
        truth, _ = forward_possible(r, lv, pairs, cyclic)
        case = (eps, lv, law, pairs, cyclic, h_max, res["verdict"], res["reason"])
        seen[res["verdict"]] += 1
        if res["verdict"] == "possible":
            assert truth, case
        if res["verdict"] == "impossible":
            assert not truth, case
        if not truth:
            assert res["verdict"] == "impossible", case
        # Decidable from inside a slightly smaller window: the acyclic oracle on one
        # round (a cycle with R >= 1) or on the sequence.
        strict = tuple(1.03 * v for v in lv)
        chain = pairs + pairs[:1] if cyclic else pairs
        inside = analytic_switch_intervals(eps, strict, chain, False, law, 0.97 * h_max)
        if truth and inside["possible"]:
            assert res["verdict"] == "possible", case
        if res["verdict"] == "possible":
            lows = analytic_switch_intervals(eps, lv, pairs, cyclic, law, math.inf)
            for k, (row, (lo, _)) in enumerate(zip(res["subtasks"], lows["reduced"],
                                                   strict=True)):
                h = row["min_switch_height"]
                slack = cell_slack(r, pairs, k, cyclic, h_max / 256)
                assert h is None or h >= lo - slack - 1e-9, (case, row, lo, slack)
    assert min(seen.values()) >= 5, seen


def _connect_json(capsys, tmp_path, *argv):
    args = _parser().parse_args([*CONNECT, *argv, "--json", "--no-figures", "--out",
                                 str(tmp_path)])
    assert args.func(args) == 0
    return json.loads(capsys.readouterr().out)


def test_issue_cases_through_the_cli(tmp_path, capsys):
    """`jaxbasin connect multi-surface-ball --json` with learned tables (closed-form flight:
    one compilation per parameter set)."""
    out = _connect_json(capsys, tmp_path, "--sequence", "2,3,1,2", "--cyclic",
                        "--restitution", "0.9,1,1.25", "--transition", "closed_form")
    assert out["verdict"] == "possible" and out["possible"] is True
    assert out["method"] == "one-round" and "height-gaining" in out["reason"]
    unbounded = analytic_switch_intervals(*ISSUE_CYCLE.values(), CYCLE, True, "velocity",
                                             math.inf)
    for row, (lo, _) in zip(out["subtasks"], unbounded["reduced"], strict=True):
        assert lo - CELL <= row["min_switch_height"] <= lo + CELL, (row, lo)
    seq = ["--sequence", "1,3", "--restitution", "0.7,1,1.2", "--levels", "4,8",
           "--transition", "closed_form"]
    out = _connect_json(capsys, tmp_path, *seq, "--h-max", "20")
    assert out["verdict"] == "possible" and out["settings"]["h_max"] == 20.0
    h = out["subtasks"][0]["min_switch_height"]
    assert 8.0 - 20.0 / 256 <= h <= 8.0
    out = _connect_json(capsys, tmp_path, *seq)  # default window [0, 10]
    assert out["verdict"] == "undecided" and out["possible"] is None
    assert "--h-max" in out["reason"]


@pytest.mark.parametrize("value", ["6", "5", "nan", "inf", "2e6"])
def test_cli_h_max_is_validated(value, tmp_path):
    args = _parser().parse_args([*CONNECT, "--sequence", "2,3", "--h-max", value,
                                 "--out", str(tmp_path)])
    with pytest.raises(ValueError, match=r"--h-max .*\(L2, 1e\+06\] = \(6, 1e\+06\]"):
        args.func(args)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["cycle", "sequence"])
def test_issue_cases_with_the_integrator(case):
    """The same verdicts with the hybrid integrator's flights (the CLI default)."""
    if case == "cycle":
        setup = MultiSurfaceSetup(**ISSUE_CYCLE)
        pairs, cyclic, method = CYCLE, True, "one-round"
    else:
        setup = MultiSurfaceSetup(**ISSUE_SEQ, h_max=20.0)
        pairs, cyclic, method = parse_sequence([1, 3], False), False, "alg-6.1"
    tables = {p: learn_subtask(setup, *p).m for p in dict.fromkeys(pairs)}
    res = connect(setup, pairs, tables, cyclic=cyclic)
    assert res["verdict"] == "possible" and res["method"] == method
    exact = connect(setup, pairs, exact_tables(setup, pairs), cyclic=cyclic)
    for got, want in zip(res["subtasks"], exact["subtasks"], strict=True):
        assert abs(got["min_switch_height"] - want["min_switch_height"]) <= setup.h_max / 256
