"""The NumPy baseline (benchmarks/baselines.py) computes what the JAX engine computes."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbasin.bench import load_baselines
from jaxbasin.experiments.basins import walker_setup
from jaxbasin.learn.qlearning import apply_updates
from jaxbasin.simulate.decision import decision_step
from jaxbasin.simulate.hybrid import initial_state
from jaxbasin.systems import FAIL, GOAL, RUNNING, CompassWalker

baselines = load_baselines()


@pytest.fixture(scope="module")
def setup():
    return walker_setup(batch=256, episodes=1024)


def _random_states(rng, n):
    """States all over the learning window, most of which end in no heel strike."""
    lo = np.array([-0.6, -1.2, -1.2, -1.5], np.float32)
    hi = np.array([0.8, 1.2, 1.2, 1.5], np.float32)
    return (lo + rng.random((n, 4), dtype=np.float32) * (hi - lo)).astype(np.float32)


def test_numpy_decision_matches_decision_step(setup):
    walker = setup.task.system
    prob = baselines.problem_from_setup(setup)
    rng = np.random.default_rng(1)
    x0 = _random_states(rng, 4096)
    a = rng.integers(0, prob.n_actions, 4096).astype(np.int32)
    step = jax.jit(jax.vmap(lambda x, a: decision_step(walker, initial_state(x), a)))
    st = step(jnp.asarray(x0), jnp.asarray(a))
    x_jax, status_jax = np.asarray(st.x), np.asarray(st.status)
    x_np, status_np = baselines.numpy_decision(prob, x0.T.copy(), prob.actions[a])
    no_event = np.asarray(st.events) == 0
    # Events aside, the statuses agree everywhere except where the end state sits on a
    # terminal boundary at float32 rounding (none in this sample).
    np.testing.assert_array_equal(status_np[no_event], status_jax[no_event])
    assert (status_jax[no_event] == RUNNING).sum() > 1000
    assert (status_jax[no_event] == FAIL).sum() > 100
    # RK4 in the same operation order: float32 agreement (libm vs XLA sin/cos differ by ulps).
    np.testing.assert_allclose(x_np.T[no_event], x_jax[no_event], rtol=2e-5, atol=2e-5)


def test_numpy_heel_strike_close_to_jaxbasin(setup):
    # Linear-interpolation location + RK4 partial step + Newton: the post-impact states match
    # jaxbasin's Hermite location to well below a grid cell on the strikes both find.
    walker = setup.task.system
    prob = baselines.problem_from_setup(setup)
    th = np.linspace(-0.35, -0.15, 64, dtype=np.float32)
    x0 = np.stack([th, 2 * th - 0.03, np.full_like(th, -0.4), np.full_like(th, -0.6)], 1)
    zero = int(np.argmin(np.abs(np.asarray(walker.actions))))
    step = jax.jit(jax.vmap(lambda x: decision_step(walker, initial_state(x), zero)))
    st = step(jnp.asarray(x0))
    x_np, status_np = baselines.numpy_decision(prob, x0.T.copy(),
                                               np.full(64, prob.actions[zero], np.float32))
    both = (np.asarray(st.status) == GOAL) & (status_np == GOAL)
    assert both.sum() > 32
    np.testing.assert_allclose(x_np.T[both], np.asarray(st.x)[both], atol=1e-4)


def test_numpy_update_equals_apply_updates():
    rng = np.random.default_rng(2)
    q = rng.random((2, 7, 3), dtype=np.float32)
    flat = np.array([0, 5, 5, 5, 20, 0, 11, 5, 20, 2], np.int64)  # colliding indices
    delta = rng.normal(size=(2, flat.size)).astype(np.float32)
    active = np.array([1, 1, 0, 1, 1, 1, 0, 1, 1, 1], bool)
    want = np.asarray(apply_updates(jnp.asarray(q), jnp.asarray(flat, jnp.int32),
                                    jnp.asarray(delta), jnp.asarray(active), 0.5))
    counts = np.zeros(21, np.float32)
    got = baselines.numpy_apply_updates(q.copy(), flat, delta, active, 0.5, counts)
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-7)
    assert not counts.any()  # the scratch buffer is left zeroed


def test_baselines_learn_a_little(setup):
    res = baselines.numpy_vectorized(setup, 512, batch=256)
    assert res["episodes"] == 512 and res["q"].shape == (1, setup.task.grid.n_cells, 19)
    assert res["decisions"] >= 512
    res_full = baselines.numpy_vectorized(setup, 512, batch=256, compact=False)
    assert res_full["decisions"] == 512 * setup.cfg.horizon
    res = baselines.scipy_per_episode(setup, 3)
    assert res["episodes"] == 3 and np.isfinite(res["q"]).all()


def test_walker_is_the_default_walker(setup):
    prob = baselines.problem_from_setup(setup)
    walker = CompassWalker()
    assert prob.params["slope"] == pytest.approx(walker.slope)
    assert prob.interval == pytest.approx(walker.interval) and prob.substeps == 4
