"""The systems as RL environments (issue 29): jaxbasin.envs's gymnax and Gymnasium
interfaces for every problem with a learn plan, and the policy read-out.

Compilation dominates this file's cost (each system's step is compiled once per
interface), so the jitted functions are shared through module-level caches.
"""

from __future__ import annotations

import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

gymnax = pytest.importorskip("gymnax")
gymnasium = pytest.importorskip("gymnasium")

from jaxbasin.core.system import FAIL, GOAL, RUNNING  # noqa: E402
from jaxbasin.envs import make, names  # noqa: E402
from jaxbasin.envs.environment import batch_reset, batch_step  # noqa: E402
from jaxbasin.problems import registry  # noqa: E402

LEARN = [p.name for p in registry.with_plan("learn")]
N_ENVS = 8
#: The systems whose step takes longest to compile (the Moreau time-stepped walker: about
#: 10 s of CPU per compiled step): their per-system gymnax tests are in the slow tier.
HEAVY = ("compass-contact",)
LEARN_TIERED = [pytest.param(n, marks=pytest.mark.slow) if n in HEAVY else n for n in LEARN]

_JIT: dict = {}


def jitted(name):
    """(env, params, vmapped reset, vmapped step) of ``name``, compiled once."""
    if name not in _JIT:
        env, params = make(name)
        _JIT[name] = (env, params, lambda *a: batch_reset(env, *a),
                      lambda *a: batch_step(env, *a))
    return _JIT[name]


def test_every_problem_with_a_learn_plan_has_an_environment():
    assert names() == LEARN and len(LEARN) >= 4
    for name in LEARN:
        env, params = make(name)
        assert isinstance(env, gymnax.environments.environment.Environment)
        setup = registry.get(name).make_setup()
        assert env.num_actions == setup.task.n_actions
        assert params.max_steps_in_episode == setup.cfg.horizon
        assert jax.tree.structure(params.system) == jax.tree.structure(setup.task.system)


def test_bad_options_name_the_option():
    with pytest.raises(ValueError, match="no environment 'nope'.*compass-walker"):
        make("nope")
    with pytest.raises(ValueError, match="unknown option.*colour"):
        make("cubic", colour=1)
    with pytest.raises(ValueError, match="continuous=True: gridworld has no continuous"):
        make("gridworld", continuous=True)
    with pytest.raises(ValueError, match="reward must be one of"):
        make("cubic", reward="dense")
    with pytest.raises(ValueError, match="horizon must be an integer >= 1"):
        make("cubic", horizon=0)


def rollout(name, seed, steps):
    """obs, rewards, terminated, truncated, status over ``steps`` vmapped steps with actions
    drawn from ``seed``."""
    env, params, reset, step = jitted(name)
    key = jax.random.key(seed)
    obs, state = reset(jax.random.split(key, N_ENVS), params)
    rng = np.random.default_rng(seed)
    out = []
    for t in range(steps):
        a = jnp.asarray(rng.integers(0, env.num_actions, N_ENVS), jnp.int32)
        keys = jax.random.split(jax.random.fold_in(key, t + 1), N_ENVS)
        o, state, r, te, tr, info = step(keys, state, a, params)
        out.append((np.asarray(o), np.asarray(r), np.asarray(te), np.asarray(tr),
                    np.asarray(info["status"]), np.asarray(state.time)))
    return np.asarray(obs), [np.stack(x) for x in zip(*out, strict=True)]


@pytest.mark.parametrize("name", LEARN_TIERED)
def test_shapes_jit_vmap_auto_reset_and_determinism(name):
    env, params, _, _ = jitted(name)
    steps = params.max_steps_in_episode + 3
    obs0, (obs, rew, term, trunc, status, time) = rollout(name, 0, steps)
    n = env.obs_shape
    assert obs0.shape == (N_ENVS, *n) and obs.shape == (steps, N_ENVS, *n)
    assert obs.dtype == np.float32 and np.all(np.isfinite(obs))
    assert env.observation_space(params).shape == n
    assert env.action_space(params).n == env.num_actions
    # the thesis's reward: 1 exactly on the goal, 0 otherwise
    np.testing.assert_array_equal(rew, (status == GOAL).astype(np.float32))
    np.testing.assert_array_equal(term, status != RUNNING)
    # no episode outlives the horizon; a finished one starts again at time 0
    done = term | trunc
    assert np.all(time[done] == 0) and np.all(time <= params.max_steps_in_episode)
    assert np.all(trunc == ((time == 0) & ~term))
    assert done.any()
    # determinism per key: the same keys give the same run, other keys another start
    obs0_b, again = rollout(name, 0, steps)
    np.testing.assert_array_equal(obs0, obs0_b)
    for a, b in zip((obs, rew, term, trunc, status, time), again, strict=True):
        np.testing.assert_array_equal(a, b)
    obs0_c, _ = rollout(name, 1, 1)
    assert not np.array_equal(obs0, obs0_c)


@pytest.mark.parametrize("name", LEARN_TIERED)
def test_fixed_actions_give_the_engines_states(name):
    """A fixed action sequence through the environment and through the decision task the
    engine vmaps (``jax.vmap(task.step)`` as in ``jaxbasin.learn.qlearning.learn_step``, on
    a task built separately by the problem's setup) visits the same states; the episode
    ends in the environment exactly when the task's status leaves RUNNING."""
    env, params, reset, step = jitted(name)
    task = registry.get(name).make_setup().task
    keys = jax.random.split(jax.random.key(7), N_ENVS)
    _, state = reset(keys, params)
    u = jax.vmap(lambda k: jax.random.uniform(k, (task.n_uniforms,), jnp.float32))(keys)
    engine = jax.vmap(task.start)(u)
    engine_step = jax.jit(jax.vmap(task.step))
    actions = np.random.default_rng(3).integers(0, task.n_actions, (4, N_ENVS))
    alive = np.ones(N_ENVS, bool)
    for t, a in enumerate(actions):
        a = jnp.asarray(a, jnp.int32)
        k = jax.random.split(jax.random.key(100 + t), N_ENVS)
        _, state, _, term, _, info = step(k, state, a, params)
        engine = engine_step(engine, a)
        status = np.asarray(jax.vmap(task.status)(engine))
        ended = np.asarray(term)
        np.testing.assert_array_equal(ended[alive], status[alive] != RUNNING)
        still = alive & ~ended
        for got, want in zip(jax.tree.leaves(state.task_state), jax.tree.leaves(engine),
                             strict=True):
            got, want = np.asarray(got)[still], np.asarray(want)[still]
            if np.issubdtype(want.dtype, np.floating):
                # two compiled programs (the env's step is fused with its auto-reset and
                # observation): XLA may reassociate float32 sums, e.g. in the Moreau
                # solver's iterations; a few float32 ulps of the leaf's scale
                scale = max(1.0, float(np.abs(want).max(initial=0.0)))
                np.testing.assert_allclose(got, want, rtol=0, atol=8 * 1.2e-7 * scale)
            else:
                np.testing.assert_array_equal(got, want)
        alive = still


def _walker_against_scipy(params, starts, levels):
    """Statuses after each decision of the walker's environment (batched step, ``params``)
    from double-stance states ``starts`` [(θ, θ')] under torque indices ``levels``, checked
    against scipy (solve_ivp with events, rtol 1e-10, ``walker_scipy_decision``, which
    shares no code with the integrator): the same status after every decision, states
    within RK4's error at h = 0.078 τ. Returns the statuses seen and the states compared,
    by (start, decision)."""
    from jaxbasin.systems.compass_walker.scipy_twin import walker_scipy_decision

    env, _, reset, step = jitted("compass-walker")
    walker = params.system
    th, dth = (jnp.asarray([s[i] for s in starts]) for i in (0, 1))
    x = np.asarray(walker.slice_to_state(th, dth), np.float32)
    _, state = reset(jax.random.split(jax.random.key(0), N_ENVS), params)
    inner = state.task_state
    xs = np.repeat(x[:1], N_ENVS, 0)
    xs[:len(starts)] = x
    state = state.replace(task_state=inner.__class__(
        jnp.asarray(xs), inner.mode, jnp.zeros_like(inner.status), jnp.zeros_like(inner.t),
        jnp.zeros_like(inner.events)))
    torques = np.asarray(walker.actions)
    ref = [list(map(float, xi)) for xi in x]
    ref_status = [RUNNING] * len(starts)
    options = {"rtol": 1e-10, "atol": 1e-12, "method": "DOP853"}
    seen, finals = set(), {}
    for t, lv in enumerate(levels):
        a = jnp.asarray([lv[i] if isinstance(lv, tuple) else lv for i in range(len(starts))]
                        + [9] * (N_ENVS - len(starts)), jnp.int32)
        _, state, _, _, _, info = step(jax.random.split(jax.random.key(t), N_ENVS), state, a,
                                       params)
        final = np.asarray(info["final_observation"])
        status = np.asarray(info["status"])
        for i in range(len(starts)):
            if ref_status[i] != RUNNING:
                continue
            ref[i], ref_status[i] = walker_scipy_decision(
                ref[i], float(torques[int(a[i])]), float(walker.interval), options,
                slope=float(walker.slope), lift_off=walker.lift_off)
            assert status[i] == ref_status[i], (i, t, status[i], ref_status[i])
            seen.add(int(status[i]))
            if ref_status[i] != FAIL:
                np.testing.assert_allclose(final[i], ref[i], atol=2e-3)
                finals[(i, t)] = final[i]
    return seen, finals


#: Starts and torque sequences (index 9 is 0.0) found with scipy: at slope 0.009 and 0.05
#: the first, second and fourth step (heel strike after 3, 4 and 5 decisions), the third
#: falls after 5 (4 at slope 0.05).
SCIPY_STARTS = [(0.2, -0.6), (0.4, -0.6), (0.5, -0.8), (0.3, -0.35)]
SCIPY_LEVELS = [(0, 0, 9, 0), (18, 18, 12, 18)] + [9] * 6


def test_walker_env_agrees_with_scipy():
    _, params, _, _ = jitted("compass-walker")
    seen, _ = _walker_against_scipy(params, SCIPY_STARTS, SCIPY_LEVELS)
    assert GOAL in seen and FAIL in seen  # a heel strike and a fall were compared


def test_parameters_are_traced():
    """EnvParams.system's leaves are traced: the compiled step run with another slope
    agrees with scipy at that slope (and differs from the default's run)."""
    import dataclasses

    _, params, _, _ = jitted("compass-walker")
    steep = params.replace(system=dataclasses.replace(params.system, slope=0.05))
    seen, at_steep = _walker_against_scipy(steep, SCIPY_STARTS, SCIPY_LEVELS)
    _, at_default = _walker_against_scipy(params, SCIPY_STARTS, SCIPY_LEVELS)
    common = sorted(set(at_steep) & set(at_default))
    assert GOAL in seen and len(common) >= 8
    change = max(np.abs(at_steep[k] - at_default[k]).max() for k in common)
    assert change > 1e-2  # the slope changed the run


@pytest.mark.slow
def test_continuous_torque_equals_the_level_it_names():
    env, params = make("compass-walker", continuous=True)
    denv, _ = make("compass-walker")
    lo, hi = env.input_range
    torques = np.asarray(params.system.actions)
    assert (lo, hi) == (float(torques.min()), float(torques.max()))
    key = jax.random.key(5)
    _, state = denv.reset(key, params)
    for level in (0, 7, 9, 18):
        got = env.step(key, state, jnp.asarray([torques[level]]), params)[0]
        want = denv.step(key, state, level, params)[0]
        np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
    # beyond the range the torque is clipped to it
    big = env.step(key, state, jnp.asarray([10 * hi]), params)[0]
    np.testing.assert_array_equal(np.asarray(big),
                                  np.asarray(env.step(key, state, jnp.asarray([hi]), params)[0]))


@pytest.mark.parametrize("name", LEARN)
def test_gymnasium_checker_and_vector_env(name):
    from gymnasium.utils.env_checker import check_env

    import jaxbasin.envs.gym as gym_envs

    ident = gym_envs.env_id(name)
    assert ident in gym_envs.IDS and ident in gymnasium.registry
    env = gymnasium.make(ident)
    with warnings.catch_warnings():
        # the observation Box is unbounded (velocities are), which the checker only warns on
        warnings.filterwarnings("ignore", message=".*Box observation space m.* infinity")
        check_env(env.unwrapped)
    # N_ENVS environments: the batched step compiled for the gymnax tests serves here too
    vec = gymnasium.make_vec(ident, num_envs=N_ENVS, vectorization_mode="vector_entry_point")
    obs, _ = vec.reset(seed=1)
    assert obs.shape == (N_ENVS, *env.observation_space.shape)
    horizon = env.unwrapped.params.max_steps_in_episode
    ended = np.zeros(N_ENVS, bool)
    for _ in range(horizon):
        obs, reward, term, trunc, info = vec.step(vec.action_space.sample())
        assert obs.shape == (N_ENVS, *env.observation_space.shape)
        assert reward.shape == (N_ENVS,)
        ended |= term | trunc
    assert ended.all()  # every episode ends by the horizon
    assert info["final_obs"].shape == obs.shape


def test_policy_read_out_of_a_table_is_the_verified_basin():
    """A table's greedy policy, read by ``policy_basin`` through observations, gives the
    verified read-out of ``jaxbasin.basins.verified`` point for point (the same rule by a
    separate loop), on the cubic system after a short learning run."""
    from jaxbasin.basins.verified import verified_basin
    from jaxbasin.envs.readout import policy_basin
    from jaxbasin.learn import learn

    setup = registry.get("cubic").make_setup(episodes=4096, batch=1024)
    q = learn(setup.task, setup.cfg, 4096, seed=0).q
    task = setup.task
    horizon = setup.verify_horizon or setup.cfg.horizon
    want = verified_basin(task, q, setup.slice_states, horizon)

    def greedy(q0, obs):
        return jnp.argmax(q0[task.cell(task.at(obs))]).astype(jnp.int32)

    chunk = len(setup.slice_states)  # one compiled shape for both rules
    got = policy_basin(task, greedy, jnp.asarray(q[0]), setup.slice_states, horizon,
                       chunk=chunk)
    assert 0 < want.sum() < want.size  # neither empty nor everything
    np.testing.assert_array_equal(got, want)
    alone = policy_basin(task, greedy, jnp.asarray(q[0]), setup.slice_states, horizon,
                         first="policy", chunk=chunk)
    assert np.all(alone <= got) and alone.sum() > 0  # the free first action only adds


def test_agent_settings_refuse_bad_values():
    from jaxbasin.envs.dqn import DQNConfig
    from jaxbasin.envs.networks import mlp_apply, mlp_init
    from jaxbasin.envs.ppo import PPOConfig

    with pytest.raises(ValueError, match=r"minibatches \(3\) must divide"):
        PPOConfig(num_envs=8, num_steps=4, minibatches=3)
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1"):
        PPOConfig(num_envs=0)
    with pytest.raises(ValueError, match="buffer .* must hold at least num_envs"):
        DQNConfig(num_envs=64, buffer=10)
    with pytest.raises(ValueError, match="eps_end <= eps_start"):
        DQNConfig(eps_start=0.1, eps_end=0.5)
    layers = mlp_init(jax.random.key(0), (4, 8, 3), last_scale=0.01)
    assert [w.shape for w, _ in layers] == [(4, 8), (8, 3)]
    w = np.asarray(layers[0][0])  # (4, 8): orthogonal rows of gain sqrt(2), W W^T = 2 I
    np.testing.assert_allclose(w @ w.T, 2 * np.eye(4), atol=1e-5)
    assert mlp_apply(layers, jnp.ones((5, 4))).shape == (5, 3)
