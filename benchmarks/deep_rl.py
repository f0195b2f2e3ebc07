"""Deep RL (PPO, DQN) on the compass walker's environment against the tabular basin and the
actuated bound (issue 29, item 3).

Every learner is scored the same way at checkpoints: its policy's basin on the walker's
96 × 96 double-stance slice (``Setup.slice_states``), read by the verified rule
(``jaxbasin.envs.readout.policy_basin``), compared with the actuated bound (the setup's
reference: an upper bound for any controller with these torques) by IoU, precision and
recall. Two rules (docs/envs.md):

- ``policy``: the policy from the first decision (read at every checkpoint);
- ``any``: some first action, then the policy: the rule of ``jaxbasin learn``'s verified
  read-out (read at the end of each run).

The tabular learner is the Q engine of ``jaxbasin learn compass-walker`` (thesis grid,
batch 65,536, 5·10⁶ episodes), read after every compiled chunk (``learn``'s ``on_chunk``);
its greedy policy is read by the same code (a table lookup of the state's cell).
Environment steps: decisions simulated (PPO: updates × envs × steps; DQN: iterations ×
envs; tabular: learning steps × batch, the slots' decisions). Wall seconds: training
only; compilation (a warm-up segment, the engine's compile) reported apart. For each
learner and seed, the steps and seconds at which IoU (``policy`` rule) first
reaches each quality level.

Usage: ``python benchmarks/deep_rl.py [--seeds 3] [--out benchmarks/deep_rl.json]``
(about 10 minutes on 2 busy cores). ``--small`` runs a smoke-size version.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from jaxbasin.basins.basin import compare_masks
from jaxbasin.envs import make
from jaxbasin.envs.dqn import DQN, DQNConfig
from jaxbasin.envs.make import problem_setup
from jaxbasin.envs.ppo import PPO, PPOConfig
from jaxbasin.envs.readout import policy_basin
from jaxbasin.learn import learn

NAME = "compass-walker"
LEVELS = (0.5, 0.7, 0.8, 0.9)


def load() -> list[float]:
    return [float(v) for v in open("/proc/loadavg").read().split()[:3]]


def score(setup, basin) -> dict:
    return compare_masks(basin.reshape(setup.reference.shape), setup.reference).as_dict()


def first_reaching(curve: list[dict]) -> dict:
    """For each level, the env steps and train seconds of the first checkpoint whose IoU
    (policy rule) reaches it (None: never)."""
    out = {}
    for level in LEVELS:
        hit = next((c for c in curve if c["iou"] >= level), None)
        out[str(level)] = None if hit is None else {"env_steps": hit["env_steps"],
                                                    "seconds": hit["seconds"]}
    return out


def deep_run(algo, kind: str, seed: int, segments: int, per_segment: int,
             steps_per_call: int, setup, horizon: int) -> dict:
    """Train ``algo`` (PPO or DQN) in ``segments`` calls of ``per_segment`` updates or
    iterations, reading its basin after each; returns the run's record."""
    task = algo.env.task_for(algo.env_params)
    greedy = type(algo).greedy
    net_of = (lambda s: s.actor) if kind == "ppo" else (lambda s: s.q)  # noqa: E731
    compile_seconds = None
    if not getattr(algo, "_warm", False):  # compile outside the timed runs: one segment
        t0 = time.perf_counter()
        jax.block_until_ready(algo.train(algo.init(jax.random.key(10_000)), per_segment))
        compile_seconds = time.perf_counter() - t0
        algo._warm = True
    state = algo.init(jax.random.key(seed))
    b0 = policy_basin(task, greedy, net_of(state), setup.slice_states, horizon,
                      first="policy")
    curve = [{"env_steps": 0, "seconds": 0.0, **score(setup, b0)}]
    seconds = 0.0
    for k in range(segments):
        t0 = time.perf_counter()
        state, metrics = algo.train(state, per_segment)
        jax.block_until_ready(state)
        seconds += time.perf_counter() - t0
        basin = policy_basin(task, greedy, net_of(state), setup.slice_states, horizon,
                             first="policy")
        goals = float(np.asarray(metrics["goals"]).sum())
        eps = float(np.asarray(metrics["episodes"]).sum())
        curve.append({"env_steps": (k + 1) * per_segment * steps_per_call,
                      "seconds": seconds, "train_goal_fraction": goals / max(eps, 1.0),
                      **score(setup, basin)})
        if (k + 1) % max(1, segments // 8) == 0:
            print(f"  {kind} seed {seed} segment {k + 1}/{segments}: "
                  f"{curve[-1]['env_steps']:,} steps, {seconds:.1f} s, "
                  f"IoU {curve[-1]['iou']:.3f}", flush=True)
    final_any = policy_basin(task, greedy, net_of(state), setup.slice_states, horizon,
                             first="any")
    final_policy = policy_basin(task, greedy, net_of(state), setup.slice_states, horizon,
                                first="policy")
    return {"seed": seed, "curve": curve, "warmup_segment_seconds": compile_seconds,
            "final_policy": score(setup, final_policy), "final_any": score(setup, final_any),
            "reached": first_reaching(curve),
            "_basins": {"policy": final_policy, "any": final_any}}


def tabular_run(setup, seed: int, episodes: int, horizon: int, steps_per_chunk: int) -> dict:
    """The Q engine's run of ``episodes`` episodes, its greedy policy read after every
    compiled chunk of ``steps_per_chunk`` learning steps (env steps: chunks × steps × batch,
    the slots' decisions; the last chunk may stop early)."""
    task, cfg = setup.task, setup.cfg

    def greedy(q0, obs):
        return jnp.argmax(q0[task.cell(task.at(obs))]).astype(jnp.int32)

    curve = []

    def on_chunk(q, done, seconds, _state):
        q0 = jnp.asarray(np.asarray(q)[0])
        basin = policy_basin(task, greedy, q0, setup.slice_states, horizon, first="policy")
        curve.append({"episodes": int(done),
                      "env_steps": (len(curve) + 1) * steps_per_chunk * cfg.batch,
                      "seconds": float(seconds), **score(setup, basin)})
        if len(curve) % 8 == 0:
            print(f"  tabular seed {seed}: {done:,} episodes, "
                  f"{curve[-1]['env_steps']:,} steps, {seconds:.1f} s, "
                  f"IoU {curve[-1]['iou']:.3f}", flush=True)

    t0 = time.perf_counter()
    result = learn(task, cfg, episodes, seed=seed, steps_per_chunk=steps_per_chunk,
                   on_chunk=on_chunk)
    wall = time.perf_counter() - t0
    q0 = jnp.asarray(np.asarray(result.q)[0])
    final_policy = policy_basin(task, greedy, q0, setup.slice_states, horizon, first="policy")
    final_any = policy_basin(task, greedy, q0, setup.slice_states, horizon, first="any")
    return {"seed": seed, "curve": curve, "compile_seconds": result.compile_seconds,
            "learning_seconds": result.seconds, "wall_seconds": wall,
            "env_steps": result.steps * cfg.batch,
            "final_policy": score(setup, final_policy), "final_any": score(setup, final_any),
            "reached": first_reaching(curve),
            "_basins": {"policy": final_policy, "any": final_any}}


def spread(runs: list[dict], key: str) -> dict:
    values = np.asarray([r[key]["iou"] for r in runs])
    return {"mean": float(values.mean()), "std": float(values.std(ddof=1)) if len(values) > 1
            else 0.0, "min": float(values.min()), "max": float(values.max())}


SEEDS: list[int] = []


def floor(env, params, setup, horizon: int, out: Path) -> None:
    """What each rule gives with no learning: the untrained PPO and DQN networks (seeds
    0-2) and every constant torque (the best one reported), under both rules."""
    task = env.task_for(params)
    t0 = time.perf_counter()
    rec = {"load_before": load(), "untrained": {}, "constant": {}}
    for kind, algo in (("ppo", PPO(env, params, PPOConfig())),
                       ("dqn", DQN(env, params, DQNConfig()))):
        for seed in SEEDS:
            st = algo.init(jax.random.key(seed))
            net = st.actor if kind == "ppo" else st.q
            rec["untrained"][f"{kind}_{seed}"] = {
                rule: score(setup, policy_basin(task, type(algo).greedy, net,
                                                setup.slice_states, horizon, first=rule))
                for rule in ("policy", "any")}

    def constant(level, obs):
        return level

    for rule in ("policy", "any"):
        scores = [score(setup, policy_basin(task, constant, jnp.int32(a), setup.slice_states,
                                            horizon, first=rule))
                  for a in range(task.n_actions)]
        best = int(np.argmax([c["iou"] for c in scores]))
        rec["constant"][rule] = {"best_level": best,
                                 "torque": float(np.asarray(task.system.actions)[best]),
                                 **scores[best]}
    rec["seconds"] = time.perf_counter() - t0
    rec["load_after"] = load()
    path = out.with_name(out.stem + "_floor.json")
    path.write_text(json.dumps(rec, indent=1))
    print(json.dumps(rec, indent=1))
    print(f"wrote {path}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--out", default="benchmarks/deep_rl.json")
    ap.add_argument("--small", action="store_true", help="smoke size (a minute)")
    ap.add_argument("--floor", action="store_true",
                    help="only the rules' floor: untrained networks and constant torques "
                         "(OUT gets _floor before .json)")
    args = ap.parse_args(argv)
    if args.seeds < 1:
        raise SystemExit("--seeds must be >= 1")
    SEEDS[:] = list(range(args.seeds))
    env, params = make(NAME)
    setup = problem_setup(NAME)
    horizon = setup.verify_horizon or setup.cfg.horizon
    if args.floor:
        return floor(env, params, setup, horizon, Path(args.out))
    ppo_cfg = PPOConfig(num_envs=64, num_steps=32)
    dqn_cfg = DQNConfig(num_envs=32)
    if args.small:
        ppo_plan, dqn_plan, episodes = (2, 5), (2, 250), 1 << 17
    else:
        # fine checkpoints: 48 × 5 PPO updates (10,240 steps each), 32 × 250 DQN
        # iterations (8,000 steps), tabular chunks of 4 learning steps (262,144 steps)
        ppo_plan, dqn_plan, episodes = (48, 5), (32, 250), 5_000_000
    chunk = 4 if not args.small else 16
    ppo_cfg = PPOConfig(num_envs=64, num_steps=32, total_updates=ppo_plan[0] * ppo_plan[1])
    record = {"settings": {
        "problem": NAME, "slice_points": int(len(setup.slice_states)), "horizon": horizon,
        "reference": setup.reference_name, "levels": LEVELS, "seeds": SEEDS,
        "ppo": {**ppo_cfg.__dict__, "segments": ppo_plan[0], "updates_per_segment":
                ppo_plan[1], "steps_per_update": ppo_cfg.steps_per_update},
        "dqn": {**dqn_cfg.__dict__, "segments": dqn_plan[0], "iterations_per_segment":
                dqn_plan[1]},
        "tabular": {"episodes": episodes, "steps_per_chunk": chunk, "batch": setup.cfg.batch,
                    "grid": setup.task.grid.describe()},
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                    "jax": jax.__version__, "devices": [str(d) for d in jax.devices()]},
    }, "load_before": load()}
    t_start = time.perf_counter()
    print("tabular", flush=True)
    tab = [tabular_run(setup, s, episodes, horizon, chunk) for s in SEEDS]
    print("ppo", flush=True)
    ppo = PPO(env, params, ppo_cfg)
    ppo_runs = [deep_run(ppo, "ppo", s, *ppo_plan, ppo_cfg.steps_per_update, setup, horizon)
                for s in SEEDS]
    print("dqn", flush=True)
    dqn = DQN(env, params, dqn_cfg)
    dqn_runs = [deep_run(dqn, "dqn", s, *dqn_plan, dqn_cfg.steps_per_iteration, setup,
                         horizon) for s in SEEDS]
    learners = {"tabular": tab, "ppo": ppo_runs, "dqn": dqn_runs}
    # each deep learner's final basin against the tabular one (seed 0's, same rule)
    for runs in learners.values():
        for r in runs:
            r["vs_tabular"] = {rule: compare_masks(r["_basins"][rule],
                                                   tab[0]["_basins"][rule]).as_dict()
                               for rule in ("policy", "any")}
    basins = {f"{k}_{rule}": learners[k][0]["_basins"][rule].reshape(setup.reference.shape)
              for k in learners for rule in ("policy", "any")}
    for runs in learners.values():
        for r in runs:
            del r["_basins"]
    record["learners"] = learners
    record["summary"] = {k: {"final_policy": spread(v, "final_policy"),
                             "final_any": spread(v, "final_any")}
                         for k, v in learners.items()}
    record["seconds_total"] = time.perf_counter() - t_start
    record["load_after"] = load()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(record, indent=1))
    np.savez_compressed(out.with_suffix(".npz"), reference=setup.reference, **basins)
    print(json.dumps(record["summary"], indent=1))
    print(f"wrote {out} and {out.with_suffix('.npz')} ({record['seconds_total']:.0f} s)")


if __name__ == "__main__":
    main()
