"""The two carts (thesis §2.4.1, Fig. 2.5-2.10): equations by AD against eq. 2.38, the exact
event-driven reference against itself and scipy's expm, the time-stepped run against the
exact solution, first-order convergence, and the CLI."""

import argparse
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg

from jaxbasin.cli.simulate import add_simulate_parser
from jaxbasin.systems.two_carts import plots
from jaxbasin.systems.two_carts.commands import check_simulate_args
from jaxbasin.systems.two_carts.dynamics import TwoCarts
from jaxbasin.systems.two_carts.exact import errors_against_exact, exact_solution, with_exact
from jaxbasin.systems.two_carts.simulate import convergence_study, simulate_two_carts


@pytest.fixture(scope="module")
def exact60():
    return exact_solution(t_final=60.0)


def test_equations_by_ad_are_eq_2_38(x64):
    carts = TwoCarts(m1=1.5, m2=0.5, k1=2.0, k2=7.0)
    rng = np.random.default_rng(0)
    for _ in range(3):
        q, v = rng.normal(size=2), rng.normal(size=2)
        f = carts.forces(jnp.asarray(q), jnp.asarray(v))
        np.testing.assert_allclose(f, [-2.0 * q[0] + 7.0 * (q[1] - q[0]), -7.0 * (q[1] - q[0])],
                                   rtol=1e-14)
        np.testing.assert_allclose(carts.mass_matrix(jnp.asarray(q)), np.diag([1.5, 0.5]))
    np.testing.assert_allclose(carts.normal_directions(jnp.zeros(2)), [[1.0], [0.0]])


def test_exact_solution_is_consistent(exact60):
    """Every free segment follows expm(A t) (a second, independent propagation), keeps its
    energy, and every bounce obeys x1'+ = -e x1'- at x1 = 0; x1 >= 0 throughout."""
    a = exact60.system_matrix
    carts = TwoCarts()
    ends = [s[0] for s in exact60.segments[1:]] + [60.0]
    for (t0, kind, z0), t1 in zip(exact60.segments, ends, strict=True):
        if kind != "free" or t1 - t0 < 1e-6:
            continue
        tm = 0.5 * (t0 + t1)
        q, v = exact60.state_at([tm])
        np.testing.assert_allclose(np.concatenate([q[0], v[0]]),
                                   scipy.linalg.expm(a * (tm - t0)) @ z0, atol=1e-12)
        e0 = 0.5 * z0[2:] @ z0[2:] + 0.5 * z0[0] ** 2 + 5.0 * (z0[1] - z0[0]) ** 2
        e1 = 0.5 * v[0] @ v[0] + 0.5 * q[0, 0] ** 2 + 5.0 * (q[0, 1] - q[0, 0]) ** 2
        assert abs(e1 - e0) < 1e-12
    for t in exact60.impact_times:
        q_m, v_m = exact60.state_at([t - 1e-9])
        q_p, v_p = exact60.state_at([t])
        assert abs(q_p[0, 0]) < 1e-12 and abs(q_m[0, 0]) < 1e-8
        np.testing.assert_allclose(v_p[0, 0], -carts.e_n * v_m[0, 0], rtol=1e-5, atol=1e-12)
    q, _ = exact60.state_at(np.linspace(0, 60, 60001))
    assert q[:, 0].min() > -1e-12
    assert exact60.impact_times.size == 32  # the thesis run: 32 bounces, no resting phase


def test_accumulation_ends_in_rest_and_release():
    """Cart 2 on the wall side presses cart 1 against the wall: the bounces accumulate, cart
    1 rests with λ = -k2 x2 >= 0 and leaves when x2 crosses 0 upwards."""
    ex = exact_solution(q0=(0.001, -0.3), t_final=3.0)
    rests = [i for i, s in enumerate(ex.segments) if s[1] == "rest"]
    assert rests, "no resting phase"
    i = rests[0]
    t_rest, t_release = ex.segments[i][0], ex.segments[i + 1][0]
    bounces = ex.impact_times[ex.impact_times <= t_rest]
    assert bounces.size > 30  # followed one by one down to v_rest
    ratios = ex.impact_impulses[1:bounces.size - 1] / ex.impact_impulses[:bounces.size - 2]
    np.testing.assert_allclose(ratios[-10:], 0.5, rtol=1e-3)  # geometric, factor e_n
    t = np.linspace(t_rest, t_release, 50)[1:-1]
    q, v = ex.state_at(t)
    assert np.all(q[:, 0] == 0) and np.all(v[:, 0] == 0) and np.all(q[:, 1] < 0)
    q, v = ex.state_at([t_release])
    assert abs(q[0, 1]) < 1e-12 and v[0, 1] > 0
    # the time-stepper sees the same: contact closed through the rest, impulses ~ λ dt
    run = simulate_two_carts(1e-3, 3.0, q0=(0.001, -0.3), dtype="float64")
    err = errors_against_exact(run, ex)
    assert err["q_max"] < 2e-3 and err["impulse_l1"] < 2e-3
    inside = (run["t"] > t_rest + 0.05) & (run["t"] < t_release - 0.05)
    assert np.all(run["closed"][inside] == 1)
    np.testing.assert_allclose(run["impulse"][inside],
                               ex.impulse_per_step(run["t"])[inside[1:]], rtol=2e-2)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_thesis_run_against_exact(exact60, dtype):
    """dt = 1 ms over the thesis's 60 s. Bound: an impact resolved one step late shifts the
    position by |Δv1| dt <= 0.45 mm (|Δv1| <= 0.45 m/s here); 2 dt = 2 mm allows a few such
    shifts to add up (measured 0.64 mm in float64, 0.61 mm in float32)."""
    run = simulate_two_carts(1e-3, 60.0, dtype=dtype)
    assert run["q"].shape == (60001, 2) and run["impulse"].shape == (60001,)
    assert run["q"].dtype == np.dtype(dtype)
    err = errors_against_exact(run, exact60)
    assert err["q_max"] < 2e-3
    assert err["penetration"] <= 0.5 * 1e-3 * 0.3  # ½ dt |v1-|, |v1-| <= 0.3 m/s
    assert abs(run["impulse"].sum() - exact60.cumulative_impulse([60.0])[0]) < 1e-2
    assert np.all(run["status"] == 0)


def test_first_order_convergence():
    """The log-log slope of the mean position error over dt = 4..0.5 ms, first 15 s (five
    bounces; later the exact solution grazes the wall, e.g. 92 µm at t = 50.5 s, and a
    time-stepped run whose error exceeds the clearance touches it: see docs)."""
    study = convergence_study((4e-3, 2e-3, 1e-3, 5e-4), 15.0)
    assert 0.8 < study["slope_q_mean"] < 1.5, study
    assert 0.8 < study["slope_q_max"] < 1.5, study
    assert np.all(np.diff(study["q_max"]) < 0)
    fig = plots.plot_convergence(study)
    assert len(fig.axes) == 1


def test_simulate_two_carts_validates():
    with pytest.raises(ValueError, match="dt"):
        simulate_two_carts(0.0, 1.0)
    with pytest.raises(ValueError, match="t_final"):
        simulate_two_carts(1e-3, -1.0)
    with pytest.raises(ValueError, match="dtype"):
        simulate_two_carts(1e-3, 1.0, dtype="float16")
    with pytest.raises(ValueError, match="e_n"):
        TwoCarts(e_n=1.5)


def _parser():
    parser = argparse.ArgumentParser(prog="jaxbasin")
    add_simulate_parser(parser.add_subparsers(dest="command"))
    return parser


def test_cli_writes_trajectory_and_figures(tmp_path):
    args = _parser().parse_args(["simulate", "two-carts", "--dt", "0.002", "--t-final", "4",
                                 "--out", str(tmp_path)])
    assert args.func(args) == 0
    data = np.load(tmp_path / "trajectory.npz")
    n = 2001
    assert data["t"].shape == (n,) and data["q"].shape == (n, 2)
    assert data["v"].shape == (n, 2) and data["impulse"].shape == (n,)
    np.testing.assert_allclose(data["q"][0], [0.3, 0.3])
    for name in ("positions_velocities.png", "phase_planes.png", "impulses.png"):
        assert (tmp_path / name).stat().st_size > 1000
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["errors_vs_exact"]["q_max"] < 4e-3


@pytest.mark.parametrize("argv, match", [
    (["--dt", "0"], "--dt must be in"), (["--dt", "0.5"], "--dt must be in"),
    (["--t-final", "-1"], "--t-final must be in"), (["--t-final", "nan"], "--t-final"),
    (["--dt", "0.01", "--t-final", "0.001"], "must not exceed"),
])
def test_cli_rejects_bad_options(argv, match):
    args = _parser().parse_args(["simulate", "two-carts", *argv])
    with pytest.raises(ValueError, match=match):
        check_simulate_args(args)


def test_plots_take_data(exact60):
    run = with_exact(simulate_two_carts(1e-3, 5.0), exact60)
    assert len(plots.plot_time_histories(run).axes) == 4
    assert len(plots.plot_phase_planes(run).axes) == 2
    assert len(plots.plot_impulses(run).axes) == 1


def test_x64_state_is_restored():
    simulate_two_carts(1e-3, 0.01, dtype="float64")
    assert jnp.zeros(1).dtype == jnp.float32 and not jax.config.jax_enable_x64


def test_learning_on_the_time_stepped_carts_through_the_q_engine():
    """Issue 14: the unchanged Q engine learns on a time-stepped system through the
    decision-task seam. At batch 1 it equals the sequential oracle bit for bit; a touch of
    the wall ends an episode as FAIL; and learning pushes cart 1 into the band: the mean
    return of the last episodes is far above that of the first."""
    from jaxbasin.core.system import FAIL
    from jaxbasin.learn import QConfig, learn
    from jaxbasin.learn.sequential import sequential_q_learning
    from jaxbasin.systems.two_carts.problem import carts_task
    from jaxbasin.tasks import check_task

    task = carts_task()
    check_task(task)
    cfg = QConfig(batch=1, horizon=12, gamma=0.95)
    assert np.array_equal(learn(task, cfg, 40, seed=3).q,
                          sequential_q_learning(task, cfg, 40, seed=3))
    step = jax.jit(task.step)
    st = step(task.at(jnp.asarray([0.05, 0.05, -0.5, -0.5])), 1)  # no force, onto the wall
    assert int(st.status) == FAIL and float(st.impulse_n[0]) > 0
    curve = learn(task, QConfig(batch=256, horizon=12, gamma=0.95), 20_000, seed=0).curve
    assert curve[:2].mean() < 0.4 and curve[-20:-1].mean() > 0.8


def test_m_tables_on_the_time_stepped_carts_through_the_m_engine():
    """The unchanged M engine on the same time-stepped task: at batch 1 its table equals the
    plain-Python oracle's sets (the task's functions called one state at a time), and it
    records goal cells."""
    from jaxbasin.learn import bitset
    from jaxbasin.learn.mtable import MConfig, learn_mtable, sequential_mtable, sets_to_words
    from jaxbasin.systems.two_carts.problem import carts_task

    task = carts_task()
    cell, goal_cell = jax.jit(task.cell), jax.jit(task.goal_cell)

    class OneAtATime:  # the oracle's view: Python ints, one state per call
        n_cells, n_actions, n_uniforms = task.n_cells, task.n_actions, task.n_uniforms
        allowed = None
        start = staticmethod(jax.jit(task.start))
        step = staticmethod(jax.jit(task.step))
        status = staticmethod(lambda st: int(st.status))

    OneAtATime.cell = staticmethod(lambda st: int(cell(st)))
    OneAtATime.goal_cell = staticmethod(lambda st: int(goal_cell(st)))

    got = learn_mtable(task, MConfig(horizon=12, batch=1), 40, seed=2).m
    want = sets_to_words(sequential_mtable(OneAtATime(), 12, 2, 40), task.n_goal)
    np.testing.assert_array_equal(got, want)
    assert int(np.asarray(bitset.popcount(got)).sum()) > 0
