"""vibly's two models (jaxbasin.systems.slip, jaxbasin.systems.hovership): their one-step
maps against an independent float64 scipy integration written here (DOP853 at rtol 1e-11
with its own event functions; flight in closed form from the equations, not from the
project's code), the hovership's kernel against its closed form x >= 2 - atanh(0.7)/0.75,
both kernels against vibly's own output on its demo grids (frozen by benchmarks/vibly.py in
docs/results/vibly_*.npz: vibly's data, not ours), and the command.

One demo-grid run per model is shared by the tests (module fixtures): the SLIP's
compilation is most of its cost, so its tests are in the slow tier."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from jaxbasin.cli.main import main
from jaxbasin.problems.viability import compare_kernels, load_frozen, run_viability

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"

# vibly's demo parameters (demos/computeQ_slip.py, demos/computeQ_hovership.py)
M, K, L0, G = 80.0, 8200.0, 1.0, 9.81
E = M * G * 0.85 + 0.5 * M * 5.5 ** 2


def scipy_slip_step(s, a):
    """(s_next, failed) of one apex-to-apex SLIP step from normalized apex height s with
    angle of attack a, stance by DOP853 with events; s_next of a failed step unused."""
    y = E * s / (M * G)
    vx = math.sqrt(2 * E * (1 - s) / M)
    y_td = L0 * math.cos(a)
    if y < y_td or y <= 0:  # foot below ground at the apex / body on the ground
        return s, True
    z0 = [-L0 * math.sin(a), y_td, vx, -math.sqrt(2 * G * (y - y_td))]

    def rhs(t, z):
        r = math.hypot(z[0], z[1])
        f = K / M * (L0 - r) / r
        return [z[2], z[3], f * z[0], f * z[1] - G]

    def liftoff(t, z):
        return math.hypot(z[0], z[1]) - L0

    def fall(t, z):
        return z[1]

    def reversal(t, z):
        return z[2] + 1e-5

    liftoff.terminal, liftoff.direction = True, 1
    fall.terminal, fall.direction = True, -1
    reversal.terminal, reversal.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 5.0), z0, method="DOP853", rtol=1e-11, atol=1e-12,
                    events=(liftoff, fall, reversal))
    z = sol.y[:, -1]
    if sol.t_events[1].size or sol.t_events[2].size or z[3] < 0:
        return 0.0, True
    y_apex = z[1] + z[3] ** 2 / (2 * G)
    if y_apex <= 1e-8 or z[2] <= 0:
        return 0.0, True
    return G * y_apex / (G * y_apex + 0.5 * z[2] ** 2), False


def scipy_hovership_step(x, a):
    """(x_next, failed) of one 1 s interval of x' = -0.1 - max(0, tanh(0.75 (2 - x))) +
    min(a, 0.8), stopped and capped at the ceiling 2; failed when x_next < 0."""
    u = min(a, 0.8)

    def rhs(t, z):
        return [-0.1 - max(0.0, math.tanh(0.75 * (2.0 - z[0]))) + u]

    def ceiling(t, z):
        return z[0] - 2.0

    ceiling.terminal, ceiling.direction = True, 1
    if x >= 2.0 and rhs(0.0, [x])[0] >= 0:
        return 2.0, False
    sol = solve_ivp(rhs, (0.0, 1.0), [x], method="DOP853", rtol=1e-11, atol=1e-12,
                    events=ceiling)
    x_next = min(sol.y[0, -1], 2.0)
    return x_next, x_next < 0


@pytest.fixture(scope="module")
def hovership():
    return run_viability("hovership")


@pytest.fixture(scope="module")
def slip():
    return run_viability("slip")


def _sample_against(run, step, n, seed, tol):
    a = run.arrays
    s_grid, a_grid = a["s_grid_0"], a["a_grid_0"]
    rng = np.random.default_rng(seed)
    flat = rng.choice(s_grid.size * a_grid.size, n, replace=False)
    survived = 0
    for k in flat:
        i, j = divmod(int(k), a_grid.size)
        s_next, failed = step(float(s_grid[i]), float(a_grid[j]))
        assert bool(a["Q_F"][i, j]) == failed, (s_grid[i], a_grid[j])
        if not failed:
            survived += 1
            assert abs(a["s_next"][i, j, 0] - s_next) < tol, (s_grid[i], a_grid[j])
    return survived


def test_hovership_map_matches_scipy(hovership):
    survived = _sample_against(hovership, scipy_hovership_step, 300, 0, 1e-7)
    assert 100 < survived < 300  # the sample holds both failing and surviving pairs


def test_hovership_kernel_is_exactly_the_heights_full_thrust_holds(hovership):
    edge = 2 - math.atanh(0.7) / 0.75
    grid = hovership.arrays["s_grid_0"]
    np.testing.assert_array_equal(hovership.arrays["kernel"], grid >= edge)
    # the measure: at the ceiling every thrust that does not sink is viable
    assert hovership.arrays["S_M"][0] == 0.0 and hovership.arrays["S_M"][-1] > 0.5


def test_hovership_agrees_with_vibly_on_its_demo_grids(hovership):
    frozen = load_frozen("vibly_hovership", RESULTS)
    assert frozen is not None, "docs/results/vibly_hovership.npz is missing"
    cmp = compare_kernels(hovership.arrays, frozen[0])
    assert cmp["kernel_iou"] >= 0.99 and cmp["viable_iou"] >= 0.99, cmp
    assert cmp["failure_agreement"] >= 0.999, cmp
    np.testing.assert_array_equal(frozen[0]["s_grid_0"], hovership.arrays["s_grid_0"])


@pytest.mark.slow
def test_slip_map_matches_scipy(slip):
    survived = _sample_against(slip, scipy_slip_step, 400, 1, 1e-6)
    assert 30 < survived < 400


@pytest.mark.slow
def test_slip_agrees_with_vibly_on_its_demo_grids(slip):
    frozen = load_frozen("vibly_slip", RESULTS)
    assert frozen is not None, "docs/results/vibly_slip.npz is missing"
    vib = frozen[0]
    np.testing.assert_array_equal(vib["s_grid_0"], slip.arrays["s_grid_0"])
    np.testing.assert_array_equal(vib["a_grid_0"], slip.arrays["a_grid_0"])
    cmp = compare_kernels(slip.arrays, vib)
    assert cmp["kernel_iou"] >= 0.99 and cmp["viable_iou"] >= 0.99, cmp
    assert cmp["failure_agreement"] >= 0.999, cmp
    assert 0 < cmp["kernel_states"][1] < vib["S_V"].size  # vibly's kernel is not trivial


def test_cli_writes_vibly_names_summary_and_figure(hovership, tmp_path, capsys):
    out = tmp_path / "h"
    assert main(["viability", "hovership", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    with np.load(out / "kernel.npz") as z:
        names = set(z.files)
        np.testing.assert_array_equal(z["kernel"], hovership.arrays["kernel"])
    assert {"s_grid_0", "a_grid_0", "Q_map", "Q_F", "s_next", "Q_V", "kernel",
            "S_M"} <= names
    assert summary["pairs"] == 201 * 161 and summary["transitions_per_s"] > 0
    assert summary["compile_s"] > 0 and (out / "viability.png").stat().st_size > 10_000
    assert json.loads((out / "summary.json").read_text())["kernel_states"] == \
        summary["kernel_states"]
    # a bad grid size is one error line naming the option
    assert main(["viability", "hovership", "--states", "0", "--out", str(out)]) == 2
    assert "--states" in capsys.readouterr().err
