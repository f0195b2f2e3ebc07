"""Batched Q-learning against the sequential oracle, the duplicate rule, basins, grids."""

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbasin.basins import compare_masks
from jaxbasin.core.grid import graded_grid, uniform_grid
from jaxbasin.core.system import FAIL, GOAL
from jaxbasin.learn import BoxSampler, ListSampler, QConfig, SliceSampler, learn
from jaxbasin.learn.sequential import sequential_q_learning
from jaxbasin.learn.updates import apply_updates
from jaxbasin.problems.setup import run_experiment
from jaxbasin.systems.compass_walker.dynamics import CompassWalker
from jaxbasin.systems.compass_walker.grid import thesis_walker_grid
from jaxbasin.systems.compass_walker.reference import walker_actuated_bound, walker_pd_reference
from jaxbasin.systems.cubic.dynamics import CubicLinear
from jaxbasin.systems.cubic.problem import cubic_setup
from jaxbasin.systems.gridworld.dynamics import Gridworld
from jaxbasin.systems.gridworld.problem import gridworld_setup
from jaxbasin.tasks import DiscreteTask, HybridTask


def gridworld_task():
    world = Gridworld()
    cells = np.array([[r, c] for r in range(5) for c in range(5) if (r, c) != (2, 2)],
                     np.float32)
    return DiscreteTask(world, uniform_grid([-0.5, -0.5], [4.5, 4.5], [5, 5]),
                ListSampler(jnp.asarray(cells)))


@pytest.mark.parametrize("which", ["gridworld", "cubic", "walker"])
def test_batch_of_one_equals_sequential_q_learning(which):
    if which == "gridworld":
        task, cfg, n = gridworld_task(), QConfig(batch=1, horizon=12, gamma=0.9), 150
    elif which == "cubic":
        task = HybridTask(CubicLinear(), uniform_grid([-2, -2], [2, 2], [16, 16]),
                    BoxSampler(jnp.asarray([-2.0, -2.0]), jnp.asarray([2.0, 2.0])))
        cfg, n = QConfig(batch=1, horizon=8, reward_schemes=((GOAL,), (FAIL,))), 60
    else:
        walker = CompassWalker()
        task = HybridTask(walker, thesis_walker_grid(),
                    SliceSampler(jnp.asarray([0.1, -0.8]), jnp.asarray([0.4, -0.1]),
                                 walker.slice_to_state))
        cfg, n = QConfig(batch=1, horizon=10, explore=0.5), 25
    batched = learn(task, cfg, n, seed=7).q
    sequential = sequential_q_learning(task, cfg, n, seed=7)
    assert np.array_equal(batched, sequential)  # bit for bit
    assert np.any(batched > cfg.eps)  # the comparison covers learned entries, not only init


@pytest.mark.parametrize("rule", ["scatter", "sorted"])
def test_apply_updates_mean_rule_with_collisions(rule):
    """Several episodes writing the same (s, a) move it by α × the mean of their TD errors;
    checked against a plain loop."""
    rng = np.random.default_rng(0)
    q = rng.uniform(0, 0.01, (2, 6, 3)).astype(np.float32)
    flat = np.array([4, 4, 4, 7, 0, 7, 17, 4], np.int32)  # s * 3 + a, many collisions
    delta = rng.normal(size=(2, 8)).astype(np.float32)
    active = np.array([1, 1, 0, 1, 1, 1, 1, 1], bool)  # an inactive writer is ignored
    got = np.asarray(apply_updates(jnp.asarray(q), jnp.asarray(flat), jnp.asarray(delta),
                                   jnp.asarray(active), 0.5, rule))
    want = q.reshape(2, -1).copy()
    for idx in np.unique(flat[active]):
        sel = (flat == idx) & active
        want[:, idx] += 0.5 * delta[:, sel].mean(axis=1)
    np.testing.assert_allclose(got.reshape(2, -1), want, rtol=1e-6, atol=1e-7)


def test_colliding_episodes_in_one_batch():
    """All episodes start in the same gridworld cell and act greedily: their first updates
    collide on one entry, which must move by α × the mean TD error (here all equal)."""
    world = Gridworld()
    start = jnp.asarray([[2.0, 1.0]])  # west of the goal: E reaches it
    task = DiscreteTask(world, uniform_grid([-0.5, -0.5], [4.5, 4.5], [5, 5]),
                        ListSampler(start))
    cfg = QConfig(batch=64, horizon=1, explore=0.0, alpha=0.5)
    q = learn(task, cfg, 64, seed=1).q
    q0 = np.asarray(jax.random.uniform(jax.random.split(jax.random.PRNGKey(1))[0],
                                       q.shape, jnp.float32, 0.0, cfg.init_max))
    s = 2 * 5 + 1
    a = int(np.argmax(q0[0, s]))
    target = cfg.reward if a == 3 else cfg.gamma * q0[0, s + {0: -5, 1: -1, 2: 5}[a]].max()
    expected = q0[0, s, a] + cfg.alpha * (target - q0[0, s, a])  # one update, not 64
    assert abs(q[0, s, a] - expected) < 1e-6
    changed = np.argwhere(q != q0)
    assert changed.tolist() == [[0, s, a]]


def test_same_seed_same_tables_and_resume_loses_nothing():
    task = gridworld_task()
    cfg = QConfig(batch=32, horizon=12, gamma=0.9)
    full = learn(task, cfg, 320, seed=3, steps_per_chunk=16)
    again = learn(task, cfg, 320, seed=3, steps_per_chunk=7)
    assert np.array_equal(full.q, again.q)  # chunking does not change the run
    assert full.episodes == 320 and len(full.curve) == 10  # one point per 32 episodes

    class Stop(Exception):
        pass

    def interrupt_after_two(q, done, seconds, state):  # a Ctrl-C after two chunks
        interrupt_after_two.calls += 1
        if interrupt_after_two.calls == 2:
            raise KeyboardInterrupt

    interrupt_after_two.calls = 0
    first = learn(task, cfg, 320, seed=3, steps_per_chunk=16, on_chunk=interrupt_after_two)
    assert first.interrupted and 0 < first.episodes < 320
    resumed = learn(task, cfg, 320, seed=3, steps_per_chunk=16, state=first.state)
    assert np.array_equal(full.q, resumed.q)
    np.testing.assert_allclose(resumed.curve, full.curve, rtol=1e-6)
    other = learn(task, cfg, 320, seed=4)
    assert not np.array_equal(full.q, other.q)


def test_cubic_passive_basin_is_x1_positive():
    exp = run_experiment(cubic_setup(passive=True, episodes=200_000))
    assert exp.comparison.iou >= 0.98
    # the sink table (reward scheme 2) holds the complementary basin x1 < 0
    sink = np.asarray(exp.result.q[1]).max(-1) > exp.setup.cfg.eps
    centers = exp.setup.task.grid.centres()
    assert compare_masks(sink, centers[:, 0] < 0).iou >= 0.98


def test_gridworld_values_follow_distance(tmp_path):
    exp = run_experiment(gridworld_setup(episodes=4000))
    assert exp.comparison.iou == 1.0
    # with γ = 0.9 and enough episodes, max Q converges to 0.9^(d-1) for Manhattan distance d
    rows, cols = np.indices((5, 5))
    d = np.abs(rows - 2) + np.abs(cols - 2)
    value = exp.value.copy()
    ok = d > 0
    np.testing.assert_allclose(value[ok], 0.9 ** (d[ok] - 1), atol=0.02)


def test_grid_round_trip_and_clipping():
    grid = graded_grid([1.0, 2.0, 0.5], [5, 8, 3])
    centers = grid.centres()
    assert np.array_equal(np.asarray(grid.cell_index(jnp.asarray(centers, jnp.float32))),
                          np.arange(grid.n_cells))
    e0 = np.asarray(grid.edges[0])
    assert np.all(np.diff(np.diff(e0[: len(e0) // 2 + 1])) < 0)  # finer towards the centre
    outside = jnp.asarray([[5.0, -9.0, 0.0]])
    m = np.asarray(grid.multi_index(outside))[0]
    assert m.tolist() == [4, 0, 1]  # clipped onto the boundary cells
    walker_grid = thesis_walker_grid()
    assert walker_grid.shape == (24, 24, 17, 17)
    assert walker_grid.n_cells * 19 == 3_162_816  # 3.16e6 state-action entries (§5.2.1)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: QConfig(eps=0.001, init_max=0.01), "eps must be >= init_max"),
        (lambda: QConfig(reward=0.005), "reward must exceed eps"),
        (lambda: QConfig(gamma=0.5, horizon=10), "worth"),
        (lambda: QConfig(alpha=0.0), "alpha"),
        (lambda: QConfig(batch=0), "batch"),
        (lambda: learn(gridworld_task(), QConfig(batch=4), 0), "episodes"),
        (lambda: uniform_grid([0], [1], [0]), "positive integers"),
    ],
)
def test_bad_learning_input(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_actuated_bound_contains_pd_and_passive_basins():
    """The bound is an upper bound: basins of actual controllers, found by simulation, lie
    inside it (up to the raster cells that straddle its edge)."""
    walker = CompassWalker()
    th, dth = np.meshgrid(np.linspace(0.01, 0.79, 40), np.linspace(-1.19, -0.01, 40),
                          indexing="ij")
    bound = walker_actuated_bound(walker, th, dth)
    for gain in (25.0, 100.0):
        pd = walker_pd_reference(walker, gain, th, dth)
        assert pd.sum() > 100
        outside = pd & ~bound
        assert outside.sum() <= 0.01 * pd.sum(), (gain, outside.sum())


def test_cli_learn_gridworld_writes_results(tmp_path, capsys):
    from jaxbasin.cli.main import main

    out = tmp_path / "gw"
    assert main(["learn", "gridworld", "--episodes", "2000", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    for key in ("episodes", "batch", "seconds", "episodes_per_s", "basin_cells", "iou",
                "precision", "recall", "parameters", "grid"):
        assert key in summary
    assert summary["iou"] == 1.0
    saved = json.loads((out / "summary.json").read_text())
    assert saved["episodes"] == 2000
    basin = np.load(out / "basin.npz")
    assert basin["mask"].shape == (5, 5)
    assert (out / "gridworld.png").exists() and (out / "q.npz").exists()
    # resume of a finished run continues (nothing left) from the same tables
    assert main(["learn", "gridworld", "--episodes", "2000", "--out", str(out), "--json",
                 "--resume"]) == 0
    capsys.readouterr()


def test_cli_errors_are_clear(capsys):
    from jaxbasin.cli.main import main

    assert main(["learn", "pogo-stick"]) == 2
    assert "known systems: gridworld, cubic, compass-walker" in capsys.readouterr().err
    assert main(["learn", "cubic", "--episodes", "0"]) == 2
    assert "--episodes" in capsys.readouterr().err
    assert main(["learn", "cubic", "--grid", "3,x"]) == 2
    assert "--grid" in capsys.readouterr().err


def test_setup_is_replaceable():
    s = cubic_setup(passive=True, episodes=10)
    s2 = dataclasses.replace(s, cfg=dataclasses.replace(s.cfg, batch=5))
    assert s2.cfg.batch == 5


def _toward_goal(x):
    """Heuristic gridworld policy: move along the row first, then the column (N W S E)."""
    r, c = x[0], x[1]
    return jnp.where(c < 2, 3, jnp.where(c > 2, 1, jnp.where(r < 2, 2, 0))).astype(jnp.int32)


def test_heuristic_seeding_matches_sequential_and_helps():
    task = dataclasses.replace(gridworld_task(), seed_policy=_toward_goal)
    cfg = QConfig(batch=1, horizon=12, gamma=0.9, seed_episodes=20, explore=0.3)
    batched = learn(task, cfg, 40, seed=2).q
    assert np.array_equal(batched, sequential_q_learning(task, cfg, 40, seed=2))
    # The heuristic walks shortest paths: each of the 20 seeded episodes earns the reward
    # (the curve has one point per episode at batch 1); later ones explore and may not.
    curve = learn(task, cfg, 40, seed=2).curve
    assert np.all(curve[:20] == cfg.reward)
    plain = learn(task, dataclasses.replace(cfg, seed_episodes=0), 40, seed=2).curve
    assert not np.all(plain[:20] == cfg.reward)


def test_cli_ctrl_c_then_resume_equals_an_uninterrupted_run(tmp_path):
    """SIGINT (Ctrl-C) mid-run keeps the last checkpoint; --resume finishes the run with the
    tables an uninterrupted run gets."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "run"
    # Batch 64: seconds of learning after the first checkpoint (chunks of 4096 steps), so
    # the interrupt lands mid-run (measured: after ~22k of the 600k episodes).
    cmd = [sys.executable, "-m", "jaxbasin.cli.main", "learn", "cubic", "--episodes", "600000",
           "--batch", "64", "--out", str(out), "--seed", "2"]
    # The child must not inherit an ignored SIGINT (CI runs the suite as a background job,
    # which ignores it, and a CLI run there rightly ignores Ctrl-C too): it starts with
    # Python's usual handler, as in a terminal.
    as_in_a_terminal = [sys.executable, "-c",
                        "import runpy, signal, sys; "
                        "signal.signal(signal.SIGINT, signal.default_int_handler); "
                        "sys.argv = ['jaxbasin'] + sys.argv[1:]; "
                        "runpy.run_module('jaxbasin.cli.main', run_name='__main__')"] + cmd[3:]
    proc = subprocess.Popen(as_in_a_terminal, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.time() + 120
    while not (out / "checkpoint.json").exists() and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "--resume" in err, (proc.returncode, err[-2000:])
    done = json.loads((out / "checkpoint.json").read_text())["episodes_done"]
    assert 0 < done < 600_000
    resumed = subprocess.run(cmd + ["--resume", "--json"], capture_output=True, text=True,
                             timeout=300)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    setup = cubic_setup(passive=False, batch=64)
    reference = learn(setup.task, setup.cfg, 600_000, seed=2).q
    assert np.array_equal(np.load(out / "q.npz")["q"], reference)
