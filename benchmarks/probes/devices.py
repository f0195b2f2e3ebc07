"""One device vs two: learning episodes/s and cores kept busy, in one run.

    XLA_FLAGS=--xla_force_host_platform_device_count=2 python benchmarks/probes/devices.py [N]

Runs the thesis compass-walker learner for N episodes (default 2·10⁶) on one and on two
devices (after a warm-up run each) and prints episodes/s and user-CPU / wall time.
"""

from __future__ import annotations

import resource
import sys
import time

import jax
import numpy as np

from jaxbasin.learn import learn
from jaxbasin.systems.compass_walker.problem import walker_setup


def measure(setup, episodes: int, devices: int) -> tuple[float, float, np.ndarray]:
    learn(setup.task, setup.cfg, episodes, seed=5, devices=devices)  # warm-up and compile
    r0, t0 = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
    res = learn(setup.task, setup.cfg, episodes, seed=6, devices=devices)
    r1, wall = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter() - t0
    return res.episodes_per_s, (r1.ru_utime - r0.ru_utime) / wall, res.q


def main():
    episodes = int(sys.argv[1]) if len(sys.argv) > 1 else 2_000_000
    if len(jax.devices()) < 2:
        raise SystemExit("set XLA_FLAGS=--xla_force_host_platform_device_count=2 first")
    setup = walker_setup()
    rows = {d: measure(setup, episodes, d) for d in (1, 2)}
    for d, (rate, cores, _) in rows.items():
        print(f"{d} device(s): {rate:12,.0f} episodes/s, {cores:.2f} cores busy")
    print(f"speedup {rows[2][0] / rows[1][0]:.2f}; tables equal: "
          f"{np.array_equal(rows[1][2], rows[2][2])}")


if __name__ == "__main__":
    main()
