"""Environment steps per second: the compass walker's environment against gymnax's own
CartPole-v1 and Pendulum-v1, vmapped over 4,096 environments, on 1 and 2 devices, in one
run (issue 29, item 4).

Each measurement is one jitted ``lax.scan`` of ``--steps`` steps of ``env.step`` (gymnax's,
auto-reset included) vmapped over ``--envs`` environments, with uniformly random actions
drawn inside the scan; steps/s = envs × steps / seconds, the median of ``--repeats`` calls
after a compiling one. Two devices: the environments are split over the batch axis
(``NamedSharding``) and XLA partitions the scan. CPU devices come from
``XLA_FLAGS=--xla_force_host_platform_device_count=2``, which must be set before jax
starts, so each device count runs in a subprocess of this script, in alternating rounds
(``--rounds``); the environments alternate inside each subprocess too.

Usage: ``python benchmarks/env_throughput.py [--envs 4096] [--steps 100] [--rounds 2]
[--out benchmarks/env_throughput.json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path


def load() -> list[float]:
    return [float(v) for v in open("/proc/loadavg").read().split()[:3]]


def worker(devices: int, n_envs: int, steps: int, repeats: int) -> dict:
    import jax
    import numpy as np
    from gymnax import make as gymnax_make
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    from jaxbasin.envs import make

    if len(jax.devices()) < devices:
        raise SystemExit(f"{devices} devices asked, {len(jax.devices())} present")
    envs = {"jaxbasin compass-walker": make("compass-walker"),
            "gymnax CartPole-v1": gymnax_make("CartPole-v1"),
            "gymnax Pendulum-v1": gymnax_make("Pendulum-v1")}
    mesh = Mesh(np.asarray(jax.devices()[:devices]), ("batch",))
    batch = NamedSharding(mesh, PartitionSpec("batch"))

    def runner(env, params):
        space = env.action_space(params)

        @jax.jit
        def run(keys, state):
            def body(carry, _):
                keys, state = carry
                split = jax.vmap(lambda k: jax.random.split(k, 3))(keys)
                keys, k_act, k_step = split[:, 0], split[:, 1], split[:, 2]
                action = jax.vmap(space.sample)(k_act)
                _, state, reward, *_ = jax.vmap(env.step, in_axes=(0, 0, 0, None))(
                    k_step, state, action, params)
                return (keys, state), reward.sum()

            (keys, state), rewards = jax.lax.scan(body, (keys, state), None, steps)
            return keys, state, rewards.sum()

        keys = jax.random.split(jax.random.key(0), n_envs)
        _, state = jax.vmap(env.reset, in_axes=(0, None))(keys, params)
        keys, state = jax.device_put((keys, state), batch)
        return run, keys, state

    runs = {name: runner(*pair) for name, pair in envs.items()}
    compile_s, times = {}, {name: [] for name in runs}
    for name, (run, keys, state) in runs.items():
        t0 = time.perf_counter()
        jax.block_until_ready(run(keys, state))
        compile_s[name] = time.perf_counter() - t0
    for _ in range(repeats):  # alternate the environments
        for name, (run, keys, state) in runs.items():
            t0 = time.perf_counter()
            jax.block_until_ready(run(keys, state))
            times[name].append(time.perf_counter() - t0)
    return {"devices": devices, "envs": n_envs, "steps": steps, "load": load(),
            "results": {name: {"steps_per_s": n_envs * steps / float(np.median(t)),
                               "seconds": t, "first_call_seconds": compile_s[name]}
                        for name, t in times.items()}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=4096)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--out", default="benchmarks/env_throughput.json")
    ap.add_argument("--worker", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    for name in ("envs", "steps", "repeats", "rounds"):
        if getattr(args, name) < 1:
            raise SystemExit(f"--{name} must be >= 1")
    if args.envs % 2:
        raise SystemExit("--envs must be even (split over 2 devices)")
    if args.worker is not None:
        print(json.dumps(worker(args.worker, args.envs, args.steps, args.repeats)))
        return
    rounds = []
    for r in range(args.rounds):
        for devices in ((1, 2) if r % 2 == 0 else (2, 1)):
            env = {**os.environ,
                   "XLA_FLAGS": (os.environ.get("XLA_FLAGS", "") +
                                 f" --xla_force_host_platform_device_count={devices}").strip()}
            cmd = [sys.executable, __file__, "--worker", str(devices), "--envs",
                   str(args.envs), "--steps", str(args.steps), "--repeats", str(args.repeats)]
            out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
            rec = json.loads(out.stdout.strip().splitlines()[-1])
            rec["round"] = r
            rounds.append(rec)
            print(f"round {r}, {devices} device(s), load {rec['load']}: " + ", ".join(
                f"{k} {v['steps_per_s'] / 1e6:.2f} M/s" for k, v in rec["results"].items()),
                flush=True)
    summary = {}
    for rec in rounds:
        for name, v in rec["results"].items():
            summary.setdefault(name, {}).setdefault(str(rec["devices"]), []).append(
                v["steps_per_s"])
    record = {"settings": {"envs": args.envs, "steps": args.steps, "repeats": args.repeats,
                           "rounds": args.rounds, "cpus": os.cpu_count()},
              "rounds": rounds,
              "best_steps_per_s": {k: {d: max(v) for d, v in by.items()}
                                   for k, by in summary.items()}}
    Path(args.out).write_text(json.dumps(record, indent=1))
    print(json.dumps(record["best_steps_per_s"], indent=1))


if __name__ == "__main__":
    main()
