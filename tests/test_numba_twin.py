"""The numba twin of the compass-walker learner (``jaxbasin.baselines.numba_q``,
``jaxbasin.systems.compass_walker.numba_twin``) does the JAX engine's work: the same
decision (outcome equal, next state within float32 rounding) and, given the engine's
initial tables and stream seed, the engine's tables."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbasin.baselines import numba_q
from jaxbasin.core.system import FAIL, GOAL, RUNNING
from jaxbasin.learn import qlearning as ql
from jaxbasin.simulate.decision import decision_step
from jaxbasin.simulate.hybrid import initial_state
from jaxbasin.systems.compass_walker.dynamics import CompassWalker
from jaxbasin.systems.compass_walker.problem import walker_setup

pytestmark = pytest.mark.skipif(not numba_q.have_numba(), reason="numba is not installed")


def _states(rng, n):
    """States over the learning window (falls, lift-offs, heel strikes, running on) and
    states near heel strike (φ - 2θ just below zero, θ < 0)."""
    lo = np.array([-0.6, -1.2, -1.2, -1.5], np.float32)
    hi = np.array([0.8, 1.2, 1.2, 1.5], np.float32)
    wide = lo + rng.random((n, 4), dtype=np.float32) * (hi - lo)
    th = rng.uniform(-0.4, -0.05, n).astype(np.float32)
    near = np.stack([th, 2 * th - rng.uniform(0.0, 0.1, n).astype(np.float32),
                     rng.uniform(-1.0, 0.0, n).astype(np.float32),
                     rng.uniform(-1.5, 0.5, n).astype(np.float32)], 1)
    return np.concatenate([wide, near]).astype(np.float32)


def test_numba_decision_matches_decision_step():
    from jaxbasin.systems.compass_walker.numba_twin import numba_decision

    walker = CompassWalker()
    rng = np.random.default_rng(3)
    x0 = _states(rng, 4096)
    a = rng.integers(0, len(walker.torques), x0.shape[0]).astype(np.int32)
    step = jax.jit(jax.vmap(lambda x, a: decision_step(walker, initial_state(x), a)))
    st = step(jnp.asarray(x0), jnp.asarray(a))
    x_jax, status_jax = np.asarray(st.x), np.asarray(st.status)
    x_nb, status_nb = numba_decision(walker, x0.T, np.asarray(walker.actions)[a])
    np.testing.assert_array_equal(status_nb, status_jax)
    for code, least in ((RUNNING, 1000), (FAIL, 500), (GOAL, 500)):
        assert (status_jax == code).sum() > least  # every outcome is exercised
    # The same float32 operations in the same order; XLA and LLVM may contract a multiply
    # and an add into one FMA differently, a rounding or two apart.
    np.testing.assert_allclose(x_nb.T, x_jax, rtol=4e-6, atol=4e-7)


@pytest.mark.slow  # end to end: both learners compiled and run (~15 s CPU)
def test_numba_learner_learns_the_engines_tables():
    from jaxbasin.systems.compass_walker.numba_twin import numba_baseline

    setup = walker_setup(batch=256, episodes=4096)
    task, cfg = setup.task, setup.cfg
    key_init, seed32 = ql.run_keys(0)
    q0 = np.asarray(ql.init_tables(key_init, cfg, task.grid.n_cells, task.n_actions))
    mine = numba_baseline(setup, 4096, q=q0, stream_seed=int(seed32))
    engine = ql.learn(task, cfg, 4096, seed=0)
    assert mine["episodes"] == engine.episodes == 4096
    assert mine["steps"] == engine.steps  # the same slot schedule
    q_nb, q_jax = mine["q"], np.asarray(engine.q)
    learned = q_jax != q0
    assert learned.sum() > 5000
    # Equal bit for bit on the development machine. An entry can differ only where a state
    # rounded differently (test above) lies on a cell edge or a terminal boundary.
    differ = q_nb != q_jax
    assert differ.sum() <= 1e-3 * learned.sum(), differ.sum()
    basin_nb = (q_nb[0].max(-1) > cfg.eps).sum()
    basin_jax = (q_jax[0].max(-1) > cfg.eps).sum()
    assert abs(int(basin_nb) - int(basin_jax)) <= 0.01 * basin_jax


def test_numba_twin_refuses_walking_on():
    from jaxbasin.systems.compass_walker.numba_twin import walker_numba_twin

    with pytest.raises(ValueError, match="heel_strike_ends"):
        walker_numba_twin(CompassWalker(heel_strike_ends=False))


@pytest.mark.slow  # end to end through bench_system
def test_bench_reports_numba_in_paired_rounds():
    from jaxbasin.problems.bench import bench_system

    rec = bench_system("compass-walker", batches=(256,), repeats=2, episodes=512,
                       scipy_episodes=1, full_horizon_baseline=False)
    (row,) = rec["per_batch"]
    numba = row["numba"]
    assert numba["episodes"] == 512 and len(numba["runs_episodes_per_s"]) == 2
    # one numba run after each JAX run, each pair's ratio from that pair
    pairs = [j / n for j, n in zip(row["runs_episodes_per_s"], numba["runs_episodes_per_s"],
                                   strict=True)]
    assert row["numba_paired_ratios"] == pytest.approx(pairs)
    assert row["numba_median_ratio"] == pytest.approx(float(np.median(pairs)))
    assert rec["baselines"]["numba"] == numba["episodes_per_s"]
    assert rec["ratios"]["jax/numba"] == pytest.approx(rec["episodes_per_s"] /
                                                       numba["episodes_per_s"])
