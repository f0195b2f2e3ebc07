import json

import pytest

from jaxbasin.cli.main import main
from jaxbasin.problems.registry import names


def test_systems_lists_every_system_with_defaults(capsys):
    assert main(["systems", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["system"] for r in rows] == names()
    assert {"gridworld", "cubic", "compass-walker", "bouncing-ball",
            "multi-surface-ball"} <= set(names())
    walker = next(r for r in rows if r["system"] == "compass-walker")
    assert walker["parameters"]["slope"] == 0.009
    assert walker["actions"] == 19
    # (q, q') of a time-stepped system, and the actions of a learning task (issue 27)
    carts = next(r for r in rows if r["system"] == "two-carts")
    assert carts["state"] == ["x1", "x2", "x1'", "x2'"] and carts["actions"] == 0
    from jaxbasin.systems.compass_contact.problem import THESIS_TORQUES

    contact = next(r for r in rows if r["system"] == "compass-contact")
    assert contact["actions"] == len(THESIS_TORQUES) and len(contact["state"]) == 8
    assert main(["systems"]) == 0
    assert "multi-surface-ball" in capsys.readouterr().out


def test_bench_multi_surface_ball_json_and_table(capsys):
    # The M-table learner and its NumPy bitset baseline, measured in one run (tiny sizes).
    argv = ["bench", "multi-surface-ball", "--episodes", "256", "--batch", "128",
            "--repeats", "1"]
    assert main(argv + ["--json"]) == 0
    (rec,) = json.loads(capsys.readouterr().out)
    common = {"system", "episodes_per_s", "baselines", "ratios", "devices", "batch", "slope",
              "interval", "substeps", "horizon", "per_batch", "baseline_details", "machine"}
    assert common <= set(rec)
    assert rec["system"] == "multi-surface-ball" and rec["subtask"] == "2->3"
    assert (rec["batch"], rec["episodes_per_run"], rec["grid"], rec["horizon"]) == (
        128, 256, 256, 1)
    jax_eps, np_eps = rec["episodes_per_s"], rec["baselines"]["numpy_bitset"]
    assert jax_eps > 0 and np_eps > 0
    assert rec["ratios"]["jax/numpy_bitset"] == pytest.approx(jax_eps / np_eps)
    (row,) = rec["per_batch"]
    # Same subtask, same number of episodes: goal hits at the same rate (about 0.24 per
    # episode; 0.15 is 4 standard deviations of the difference of two 256-episode rates).
    assert row["numpy_bitset"]["episodes"] == 256
    assert row["goal_hits_per_episode"] == pytest.approx(
        row["numpy_bitset"]["goal_hits_per_episode"], abs=0.15)
    assert main(argv + ["--no-baselines"]) == 0
    out = capsys.readouterr().out
    assert "M2->3" in out and "JAX ep/s" in out and "ratios: -" in out
    # --flight closed_form: both sides use the exact apex map; the goal hits must still
    # agree, and the record says which flight was timed.
    assert main(argv + ["--flight", "closed_form", "--json"]) == 0
    (rec,) = json.loads(capsys.readouterr().out)
    assert rec["transition"] == "closed_form"
    (row,) = rec["per_batch"]
    assert row["goal_hits_per_episode"] == pytest.approx(
        row["numpy_bitset"]["goal_hits_per_episode"], abs=0.15)


def test_ctrl_c_stops_at_the_next_chunk_after_its_checkpoint():
    """StopAtChunk turns SIGINT into a flag; Progress writes the chunk's checkpoint, then
    stops the run — unless that chunk finished it."""
    import io
    import os
    import signal

    import numpy as np

    from jaxbasin.cli.learn import Progress, StopAtChunk

    saved = []
    q = np.zeros((1, 4, 2), np.float32)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal
    try:
        with StopAtChunk() as stop:
            progress = Progress(100, 0.01, checkpoint=lambda st, d: saved.append(d),
                                stream=io.StringIO(), stop=stop)
            progress(q, 10, 1.0, {})  # no Ctrl-C yet: goes on
            os.kill(os.getpid(), signal.SIGINT)  # handled: sets the flag, raises nothing
            assert stop.requested
            with pytest.raises(KeyboardInterrupt):
                progress(q, 20, 2.0, {})
            progress(q, 100, 3.0, {})  # the last chunk: the run is complete, no interrupt
        assert saved == [10, 20, 100]
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
        # A process started with SIGINT ignored keeps ignoring it.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        with StopAtChunk():
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before)
