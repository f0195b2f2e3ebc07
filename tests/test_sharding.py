"""Two devices give the same tables as one (the batch split must not change the result).

JAX fixes its device count when it starts, so the two-device runs happen in a subprocess
with XLA_FLAGS=--xla_force_host_platform_device_count=2."""

import json
import os
import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent("""
    import json, numpy as np, jax
    from jaxbasin.systems.compass_walker.problem import walker_setup
    from jaxbasin.systems.cubic.problem import cubic_setup
    from jaxbasin.learn import learn
    out = {"devices": len(jax.devices())}
    for name, setup, n in [("cubic", cubic_setup(passive=False, batch=512), 8192),
                           ("walker", walker_setup(batch=1024), 8192)]:
        one = learn(setup.task, setup.cfg, n, seed=11, devices=1).q
        two = learn(setup.task, setup.cfg, n, seed=11, devices=2).q
        out[name] = {"equal": bool(np.array_equal(one, two)),
                     "learned": int((one[0].max(-1) > setup.cfg.eps).sum())}
    print(json.dumps(out))
""")


def test_two_devices_equal_one_device():
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    proc = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["devices"] == 2
    for name in ("cubic", "walker"):
        assert out[name]["learned"] > 0  # the runs learned something to compare
        assert out[name]["equal"], name
