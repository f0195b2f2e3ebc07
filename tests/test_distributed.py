"""Two processes (jax.distributed, gloo on 127.0.0.1) learn the same tables as one."""

import os
import socket
import subprocess
import sys
import textwrap

import numpy as np

WORKER = textwrap.dedent("""
    import sys, numpy as np
    pid, port, out = int(sys.argv[1]), sys.argv[2], sys.argv[3]
    from jaxbasin.learn.distributed import init_distributed
    init_distributed(f"127.0.0.1:{port}", 2, pid)
    import jax
    from jaxbasin.systems.cubic.problem import cubic_setup
    from jaxbasin.learn import learn
    s = cubic_setup(passive=False, batch=512)
    r = learn(s.task, s.cfg, 8192, seed=11, devices=len(jax.devices()))
    assert len(jax.devices()) == 2 and r.episodes == 8192
    if pid == 0:
        np.save(out, r.q)
""")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_processes_equal_one_process(tmp_path):
    from jaxbasin.learn import learn
    from jaxbasin.systems.cubic.problem import cubic_setup

    port, out = str(free_port()), str(tmp_path / "q.npy")
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}  # one device each
    procs = [subprocess.Popen([sys.executable, "-c", WORKER, str(i), port, out], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for i in (0, 1)]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err[-2000:]
    setup = cubic_setup(passive=False, batch=512)
    single = learn(setup.task, setup.cfg, 8192, seed=11).q
    assert (single[0].max(-1) > setup.cfg.eps).sum() > 100
    assert np.array_equal(np.load(out), single)


def test_cli_two_processes(tmp_path):
    """`jaxbasin learn --coordinator ... --num-processes 2 --process-id I`: process 0 writes
    the same q.npz as a one-process run."""
    port = str(free_port())
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    base = [sys.executable, "-m", "jaxbasin.cli.main", "learn", "cubic", "--episodes", "4096",
            "--batch", "512", "--seed", "3", "--json"]
    procs = [subprocess.Popen(base + ["--out", str(tmp_path / "mp"), "--coordinator",
                                      f"127.0.0.1:{port}", "--num-processes", "2",
                                      "--process-id", str(i)],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for i in (0, 1)]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err[-2000:]
    one = subprocess.run(base + ["--out", str(tmp_path / "one")], env=env, capture_output=True,
                         text=True, timeout=300)
    assert one.returncode == 0, one.stderr[-2000:]
    q_mp = np.load(tmp_path / "mp" / "q.npz")["q"]
    q_one = np.load(tmp_path / "one" / "q.npz")["q"]
    assert np.array_equal(q_mp, q_one)
