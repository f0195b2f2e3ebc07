"""Every user mistake ends in exit status 2 and one ``jaxbasin: error: ...`` line naming the
option, the value and what is allowed; never a traceback, and the files involved
(checkpoints, caches) are left as they were (issue 12).

The command lines run in subprocesses. Starting one costs ~4 s (importing JAX), so most
cases run in one driver subprocess that calls ``jaxbasin.cli.main.main(argv)`` once per case, as
the ``jaxbasin`` entry point does, with stdout and stderr captured per case; what only a real
process shows (the entry point, Ctrl-C, interpreter shutdown) gets its own subprocess.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

DRIVER = r"""
import contextlib, io, json, sys, traceback
import jaxbasin.problems.checks as checks
from jaxbasin.cli.main import main

cases = json.loads(sys.stdin.read())
real_memory = checks.available_memory
results = []
for case in cases:
    out, err = io.StringIO(), io.StringIO()
    if case.get("memory") is not None:
        checks.available_memory = lambda m=case["memory"]: m
    else:
        checks.available_memory = real_memory
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(case["argv"])
        except SystemExit as e:
            rc = e.code
        except BaseException:
            traceback.print_exc()
            rc = "exception"
    results.append({"rc": rc, "out": out.getvalue(), "err": err.getvalue()})
sys.__stdout__.write(json.dumps(results))
"""


def run_cases(cases: list[dict], cwd: Path) -> list[dict]:
    """Run each ``{"argv": [...], "memory": bytes | None}`` through ``main`` in one fresh
    subprocess; returns per case {"rc", "out", "err"}."""
    proc = subprocess.run([sys.executable, "-c", DRIVER], input=json.dumps(cases),
                          capture_output=True, text=True, cwd=cwd, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = json.loads(proc.stdout)
    for case, res in zip(cases, results, strict=True):
        assert "Traceback" not in res["err"] + res["out"], (case, res["err"][-3000:])
    return results


def digest(folder: Path) -> dict:
    """File name -> sha1 of every file in ``folder`` (to check nothing was touched)."""
    return {p.name: hashlib.sha1(p.read_bytes()).hexdigest()
            for p in sorted(folder.iterdir()) if p.is_file()}


def strict_json(text: str):
    def refuse(name):
        raise AssertionError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def refused(res: dict, *words: str) -> None:
    """Exit status 2, one error line, containing every word."""
    assert res["rc"] == 2, res
    lines = [ln for ln in res["err"].splitlines() if ln.startswith("jaxbasin: error:")]
    assert len(lines) == 1, res["err"]
    for w in words:
        assert w in lines[0], (w, lines[0])


TINY = ["--episodes", "64", "--batch", "16"]
#: ``jaxbasin connect`` of the one system with a connect plan.
CONNECT = ["connect", "multi-surface-ball"]


def test_refusals_before_anything_is_computed(tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    gb4 = 4 * 10**9
    cases = {
        # sizes: int32 indices, then the machine's memory (set to 4 GB / 100 MB here)
        "int32": ["learn", "compass-walker", "--grid", "200,200,200,200"],
        "memory": ["learn", "compass-walker", "--grid", "100,100,100,100"],
        "readout": ["learn", "gridworld", "--grid", "2000,2000"],
        "sweep_int32": ["sweep", "compass-walker", "--grids", "12,200"],
        "sweep_memory": ["sweep", "cubic", "--grids", "12,20000"],
        "batch_memory": ["learn", "cubic", "--batch", "100000000"],  # the slots, not the grid
        "bench_batch": ["bench", "cubic", "--batch", str(10**12)],
        "connect_int32": [*CONNECT, "--sequence", "2,3", "--grid", "100000"],
        # seeds
        "seed_negative": ["learn", "cubic", "--seed", "-1"],
        "seed_2_63": ["learn", "cubic", "--seed", str(2**63)],
        "seed_20_digits": ["sweep", "cubic", "--seed", "12345678901234567890"],
        "seed_float": [*CONNECT, "--sequence", "2,3", "--seed", "1e3"],
        # options the system does not use, degenerate settings, no silent defaults
        "gridworld_passive": ["learn", "gridworld", "--passive"],
        "cubic_no_pd": ["learn", "cubic", "--no-pd"],
        "gridworld_horizon": ["learn", "gridworld", "--horizon", "100"],
        "thesis_grid": ["learn", "cubic", "--grid", "thesis"],
        "resume_force": ["learn", "cubic", "--resume", "--force"],
        "sweep_zero": ["sweep", "cubic", "--episodes-per-cell", "0"],
        "sweep_grid_1": ["sweep", "cubic", "--grids", "1,12"],
        "bench_zero": ["bench", "--episodes", "0"],
        "bench_slope": ["bench", "gridworld", "--slope", "0.01"],
        "bench_flight": ["bench", "compass-walker", "--flight", "closed_form"],
        "bench_nan": ["bench", "--interval", "nan"],
        "connect_grid_1": [*CONNECT, "--sequence", "2,3", "--grid", "1"],
        "connect_same": [*CONNECT, "--sequence", "2,2"],
        "connect_inf": [*CONNECT, "--sequence", "2,3", "--restitution", "0.8,inf,1"],
        "devices": ["learn", "cubic", "--devices", str(10**6)],
        # --out that is a file, lies under a file, or cannot be created
        "out_file": ["learn", "cubic", "--out", str(a_file)],
        "out_under_file": ["sweep", "cubic", "--out", str(a_file / "sub")],
        "out_uncreatable": [*CONNECT, "--sequence", "2,3", "--out", "/proc/jaxbasin_no/x"],
    }
    memory = {"memory": gb4, "readout": 10**8, "sweep_memory": gb4, "bench_batch": gb4,
              "batch_memory": gb4}
    res = dict(zip(cases, run_cases([{"argv": v, "memory": memory.get(k)}
                                     for k, v in cases.items()], tmp_path), strict=True))
    refused(res["int32"], "--grid 200,200,200,200", "int32", "fits")
    refused(res["memory"], "--grid 100,100,100,100", "7.6 GB", "4 GB available",
            "a grid of about")
    refused(res["readout"], "--grid 2000,2000", "available", "a grid of about")
    refused(res["sweep_int32"], "--grids", "int32")
    refused(res["sweep_memory"], "--grids", "available", "fits")
    refused(res["batch_memory"], "--batch 100000000", "102 GB", "4 GB available",
            "a --batch of about")
    assert "--grid" not in res["batch_memory"]["err"]
    refused(res["bench_batch"], "--batch", "int32")
    refused(res["connect_int32"], "--grid 100000", "int32")
    for k in ("seed_negative", "seed_2_63", "seed_20_digits", "seed_float"):
        refused(res[k], "--seed", "[0, 2^63)")
    refused(res["gridworld_passive"], "--passive", "cubic and compass-walker")
    refused(res["cubic_no_pd"], "--no-pd", "compass-walker")
    refused(res["gridworld_horizon"], "--horizon 100", "1..43")
    refused(res["thesis_grid"], "--grid thesis")
    refused(res["resume_force"], "--resume", "--force")
    refused(res["sweep_zero"], "--episodes-per-cell", "positive integer", "'0'")
    refused(res["sweep_grid_1"], "--grids", ">= 2")
    refused(res["bench_zero"], "--episodes", "positive integer", "'0'")
    refused(res["bench_slope"], "--slope", "compass-walker", "gridworld")
    refused(res["bench_flight"], "--flight", "multi-surface-ball")
    refused(res["bench_nan"], "--interval", "finite", "'nan'")
    refused(res["connect_grid_1"], "--grid 1", "at least 2")
    refused(res["connect_same"], "--sequence 2,2", "must differ")
    refused(res["connect_inf"], "--restitution", "finite")
    refused(res["devices"], "--devices", "CPU core")
    refused(res["out_file"], "--out", "is a file")
    refused(res["out_under_file"], "--out", "a part of the path is a file")
    refused(res["out_uncreatable"], "--out", "cannot create")
    assert a_file.read_text() == "x"
    assert not (tmp_path / "runs").exists()  # nothing was written anywhere


def _corrupt(folder: Path, how: str) -> None:
    npz, meta = folder / "checkpoint.npz", folder / "checkpoint.json"
    if how == "truncated":
        npz.write_bytes(npz.read_bytes()[: npz.stat().st_size // 2])
    elif how == "empty":
        npz.write_bytes(b"")
    elif how == "garbage":
        data = bytearray(npz.read_bytes())
        data[200:400] = b"\xff" * 200
        npz.write_bytes(bytes(data))
    elif how == "no_json":
        meta.unlink()
    elif how == "bad_json":
        meta.write_text('{"settings": {')
    elif how == "foreign_json":
        meta.write_text('{"hello": 1}')


def test_checkpoints_are_never_discarded_and_resume_extends(tmp_path):
    """One driver process: a tiny run, then every way of running into its folder."""
    run = tmp_path / "run"
    base = ["learn", "gridworld", *TINY, "--out", str(run)]
    first = run_cases([{"argv": base + ["--json"]}], tmp_path)[0]
    assert first["rc"] == 0, first["err"]
    assert "jaxbasin: warning: --batch 16 is large against the 64 episodes" in first["err"]
    assert "\r" not in first["err"]  # not a terminal: plain progress lines
    original = strict_json((run / "summary.json").read_text())
    assert original["episodes_this_run"] == 64 and original["resumed"] is False
    assert original["seconds"] == original["seconds_total"] == original["seconds_this_run"]
    # the steps after the progress bar are timed (issue 27)
    after = original["after_learning_seconds"]
    assert set(after) == {"verified", "outputs"} and min(after.values()) > 0
    folders = {}
    for how in ("truncated", "empty", "garbage", "no_json", "bad_json", "foreign_json"):
        folders[how] = tmp_path / how
        shutil.copytree(run, folders[how])
        _corrupt(folders[how], how)
    before = {k: digest(v) for k, v in folders.items()}
    ckpt = digest(run)
    cases = [
        base,                                              # 0: no --resume: refused
        base + ["--resume", "--batch", "32"],              # 1: other batch
        base + ["--resume", "--seed", "1"],                # 2: other seed
        *[["learn", "gridworld", *TINY, "--out", str(folders[h]), "--resume"]
          for h in folders],                               # 3-8: damaged checkpoints
        base + ["--resume", "--episodes", "32"],           # 9: shorter: refused
        base + ["--resume"],                               # 10: finished: read out again
        base + ["--resume", "--episodes", "128", "--json"],  # 11: extend to 128
        base + ["--force", "--seed", "3"],                 # 12: --force starts afresh
        base + ["--seed", "3", "--resume", "--json"],      # 13: finished: read out again
        ["learn", "gridworld", "--episodes", "32", "--out", str(run), "--resume"],
        # 14: shorter, no --batch given: says so, no word about a --batch
    ]
    res = run_cases([{"argv": c} for c in cases], tmp_path)
    refused(res[0], str(run), "--resume", "--force", "64 of 64 episodes")
    refused(res[1], "--resume", "learning.batch: 16 in the checkpoint, 32 now")
    refused(res[2], "--resume", "--seed: 0 in the checkpoint, 1 now")
    names = {"truncated": "checkpoint.npz", "empty": "checkpoint.npz",
             "garbage": "checkpoint.npz", "no_json": "checkpoint.json",
             "bad_json": "checkpoint.json", "foreign_json": "checkpoint.json"}
    for r, how in zip(res[3:9], folders, strict=True):
        refused(r, str(folders[how] / names[how]))
        assert digest(folders[how]) == before[how], how  # left intact
    refused(res[9], "--episodes 32", "cannot be shortened")
    # Resuming the finished run reads it out again: same tables, no NaN, timings kept.
    assert res[10]["rc"] == 0, res[10]["err"]
    assert "nan" not in res[10]["out"].lower()
    assert "64 episodes in" in res[10]["out"] and "0 in this run" in res[10]["out"]
    assert "reading out the verified basin: greedy rollouts from" in res[10]["err"]
    assert "verified read-out done in" in res[10]["err"]
    # res[11] extended it; summary.json now covers both runs
    assert res[11]["rc"] == 0, res[11]["err"]
    extended = strict_json(res[11]["out"])
    assert extended["episodes"] == 128 and extended["episodes_this_run"] == 64
    assert extended["resumed"] is True
    assert extended["seconds_total"] == pytest.approx(
        original["seconds_total"] + extended["seconds_this_run"])
    assert extended["episodes_per_s"] == pytest.approx(128 / extended["seconds_total"])
    # --force: a fresh run of 64 episodes with seed 3 replaced the checkpoint
    assert res[12]["rc"] == 0, res[12]["err"]
    meta = json.loads((run / "checkpoint.json").read_text())
    assert (meta["episodes"], meta["seed"]) == (64, 3)
    assert digest(run) != ckpt
    # Reading out a finished run again keeps the learning time it had (nothing learned).
    assert res[13]["rc"] == 0, res[13]["err"]
    again = strict_json(res[13]["out"])
    assert again["episodes_this_run"] == 0 and again["seconds_this_run"] == 0.0
    assert again["episodes_per_s_this_run"] is None and again["resumed"] is True
    assert again["seconds"] == pytest.approx(meta["seconds_total"])
    assert again["episodes_per_s"] == pytest.approx(64 / meta["seconds_total"])
    refused(res[14], "--resume --episodes 32", "a run of 64 episodes (64 done)",
            "cannot be shortened", "--episodes 64 or more")
    assert "--batch" not in res[14]["err"] and "warning" not in res[14]["err"]


def test_a_broken_problem_file_is_one_line_naming_file_line_and_error(tmp_path):
    """A problem file with a syntax error, a missing import or an exception while it runs
    ends in one error line naming the file, the line and the error; ``--debug`` adds the
    traceback (issue 27)."""
    files = {"syntax.py": "x = 1\ndef f(:\n    pass\n",
             "missing.py": "import os\nimport jaxbasin_no_such_module\n",
             "raises.py": "\n\nraise RuntimeError('bad parameter')\n"}
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    res = run_cases([{"argv": ["--problems", str(tmp_path / n), "systems"]} for n in files],
                    tmp_path)
    refused(res[0], f"problem file {tmp_path / 'syntax.py'}, line 2: SyntaxError")
    refused(res[1], "missing.py, line 2: ModuleNotFoundError", "jaxbasin_no_such_module")
    refused(res[2], "raises.py, line 3: RuntimeError: bad parameter")
    for r in res:
        assert len(r["err"].strip().splitlines()) == 1, r["err"]
    proc = subprocess.run([sys.executable, "-m", "jaxbasin.cli.main", "--debug", "--problems",
                           str(tmp_path / "missing.py"), "systems"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 2
    assert "Traceback" in proc.stderr and 'missing.py", line 2' in proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith("jaxbasin: error: problem file")


def test_extend_state_continues_a_run_to_more_episodes():
    """While every slot still holds an episode (an interrupted run), the total only decides
    future restarts: continuing with a larger total is exactly the uninterrupted longer
    run. A finished run is extended by fresh slots; with one slot nothing drains early, so
    that too is exactly the longer run (see ``LearnState.extended``)."""
    from jaxbasin.learn.qlearning import learn
    from jaxbasin.systems.gridworld.problem import gridworld_setup

    setup = gridworld_setup(batch=1)
    kw = {"seed": 4, "steps_per_chunk": 64}

    def stop_after_first(q, done, seconds, state):
        raise KeyboardInterrupt

    direct = learn(setup.task, setup.cfg, 200, **kw).q
    part = learn(setup.task, setup.cfg, 150, on_chunk=stop_after_first, **kw)
    assert part.interrupted and 0 < part.episodes < 150
    state = part.state.extended(setup.task, setup.cfg, 4, 200)
    assert np.array_equal(learn(setup.task, setup.cfg, 200, state=state, **kw).q, direct)
    finished = learn(setup.task, setup.cfg, 150, **kw)
    assert finished.episodes == 150
    state = finished.state.extended(setup.task, setup.cfg, 4, 200)
    assert np.array_equal(learn(setup.task, setup.cfg, 200, state=state, **kw).q, direct)
    with pytest.raises(ValueError, match="cannot be shortened"):
        finished.state.extended(setup.task, setup.cfg, 4, 100)


def test_connect_cache_corruption_names_the_file(tmp_path):
    """A damaged cached M-table or params.json is refused naming the file, left intact."""
    from jaxbasin.cli.main import build_parser
    from jaxbasin.core.jsonio import dumps
    from jaxbasin.systems.multi_surface_ball.commands import setup_from_args
    from jaxbasin.systems.multi_surface_ball.connect_run import cache_dir, cache_params

    argv = [*CONNECT, "--sequence", "2,3", "--grid", "16", "--episodes", "64",
            "--transition", "closed_form", "--no-figures", "--out"]
    setup = setup_from_args(build_parser().parse_args(argv + ["x"]))
    assert cache_params(setup)["jaxbasin"]  # the version is part of the key
    folders = []
    for name, table, params in (("bad_table", b"PK\x03\x04 truncated",
                                 dumps(cache_params(setup))), ("bad_params", None, "{")):
        folder = cache_dir(tmp_path / name, setup)
        folder.mkdir(parents=True)
        (folder / "params.json").write_text(params)
        if table is not None:
            (folder / "M2-3.npz").write_bytes(table)
        folders.append(folder)
    before = [digest(f) for f in folders]
    res = run_cases([{"argv": argv + [str(tmp_path / "bad_table")]},
                     {"argv": argv + [str(tmp_path / "bad_params")]}], tmp_path)
    refused(res[0], str(folders[0] / "M2-3.npz"), "delete it")
    refused(res[1], str(folders[1] / "params.json"), "not valid JSON")
    assert "jaxbasin: warning: --grid 16" in res[0]["err"]  # coarse: warned
    assert [digest(f) for f in folders] == before


def test_cache_key_includes_the_version(monkeypatch):
    import jaxbasin
    from jaxbasin.systems.multi_surface_ball.connect import MultiSurfaceSetup
    from jaxbasin.systems.multi_surface_ball.connect_run import cache_dir

    setup = MultiSurfaceSetup()
    now = cache_dir("c", setup)
    monkeypatch.setattr(jaxbasin, "__version__", "0.0.0-older")
    assert cache_dir("c", setup) != now


def test_seeds_do_not_alias_and_small_seeds_keep_their_keys():
    import jax

    from jaxbasin.learn.rng import run_keys

    for seed in (0, 5, 2**32 - 1):  # below 2^32: the key of PRNGKey(seed), as before
        old = jax.random.split(jax.random.PRNGKey(seed))
        assert np.array_equal(run_keys(seed)[0], old[0])
    keys = {tuple(np.asarray(run_keys(s)[0]).tolist()) for s in
            (0, 2**32, 2**33, 2**63 - 1, 2**63 - 2**32, 2**32 - 1)}
    assert len(keys) == 6
    with pytest.raises(ValueError, match=r"\[0, 2\^63\)"):
        run_keys(2**63)


def test_learn_footprint_matches_the_setups():
    """The sizes the CLI checks before building anything are the setups' sizes."""
    from jaxbasin.cli.learn import make_setup
    from jaxbasin.problems.checks import learn_footprint
    from jaxbasin.problems.registry import get
    from jaxbasin.systems.compass_walker.dynamics import CompassWalker
    from jaxbasin.systems.compass_walker.grid import thesis_walker_grid
    from jaxbasin.systems.compass_walker.problem import SLICE_POINTS

    for system, counts, passive in (("gridworld", (4, 6), False), ("cubic", (6, 8), True),
                                    ("cubic", (6, 8), False)):
        f = learn_footprint(get(system), counts, passive)
        s = make_setup(system, grid=counts, passive=passive, episodes=10)
        assert (f["n_tables"], f["cells"], f["actions"]) == (
            s.cfg.n_tables, s.task.grid.n_cells, s.task.n_actions), system
        assert f["readout_points"] == len(s.slice_states) == s.reference.size, system
    # The walker's setup simulates its references; its parts are checked instead.
    for passive, walker in ((False, CompassWalker()), (True, CompassWalker(torques=(0.0,)))):
        f = learn_footprint(get("compass-walker"), (4, 4, 3, 3), passive)
        assert (f["n_tables"], f["cells"], f["actions"]) == (
            1, thesis_walker_grid((4, 4, 3, 3)).n_cells, walker.actions.shape[0])
        assert f["readout_points"] == SLICE_POINTS ** 2


def test_multi_index_of_many_points_by_binary_search():
    """Above the compare-all limit cells come from a binary search: the same indices (NaN,
    ±0, ±inf, points on edges) without a points x edges array."""
    import jax.numpy as jnp

    from jaxbasin.core import grid as grid_mod

    g = grid_mod.graded_grid([1.0, 2.0], [1999, 7])
    rng = np.random.default_rng(0)
    x = rng.uniform(-2.5, 2.5, (20000, 2)).astype(np.float32)
    x[:1998, 0] = np.asarray(g.edges[0][1:-1], np.float32)
    x[-4:, 0] = [np.nan, -0.0, np.inf, -np.inf]
    assert x.shape[0] * 1998 > grid_mod._COMPARE_ALL_LIMIT  # the binary-search path
    got = np.asarray(g.multi_index(jnp.asarray(x)))
    for i, e in enumerate(g.edges):
        inner = np.asarray(e[1:-1], np.float32)
        want = (x[:, i, None] >= inner).sum(-1)  # the compare-all definition
        assert np.array_equal(got[:, i], want)


def test_progress_prints_plain_lines_off_a_terminal():
    import io

    from jaxbasin.cli.learn import Progress

    q = np.zeros((1, 4, 2), np.float32)
    stream = io.StringIO()
    p = Progress(1000, 0.01, stream=stream)
    for done in range(10, 1001, 10):  # 100 chunks, 0.01 s apart
        p(q, done, done / 1000, {})
    text = stream.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert 20 <= len(lines) <= 21  # every 5 %, and the end
    assert lines[-1].startswith("[" + "#" * 30 + "] 1,000/1,000")


@pytest.mark.parametrize("argv, have", [
    (["simulate", "cubic"], ("two-carts", "compass-contact", "four-link", "seven-link")),
    (["gait", "cubic", "--json"], ("compass-walker", "compass-contact")),
    (["connect", "cubic", "--sequence", "2,3"], ("multi-surface-ball",)),
    (["transitions", "two-carts", "--out", "x"], ("cubic", "compass-walker",
                                                  "multi-surface-ball")),
])
def test_a_system_without_the_plan_is_refused_naming_the_plan(argv, have, capsys):
    """``jaxbasin COMMAND SYSTEM`` for a registered system whose Problem lacks COMMAND's
    plan: one error line naming the plan and the systems that have it."""
    from jaxbasin.cli.main import main

    command, system = argv[:2]
    assert main(argv) == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines()
             if ln.startswith("jaxbasin: error:")]
    assert len(lines) == 1, lines
    assert f"{system} has no {command} plan (Problem.{command} is not set)" in lines[0]
    known = lines[0].split(f"jaxbasin {command} knows: ")[1].split(", ")
    assert set(have) <= set(known) and system not in known


def test_help_version_and_flight_names(capsys):
    from jaxbasin.cli.main import build_parser, main

    assert main(["bench", "--help"]) == 0
    help_text = " ".join(capsys.readouterr().out.split())
    assert "is set for you" in help_text and "before starting" not in help_text
    assert "closed_form" in help_text
    assert main(["learn", "--help"]) == 0
    assert "[0, 2^63)" in " ".join(capsys.readouterr().out.split())
    import jaxbasin

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"jaxbasin {jaxbasin.__version__}"
    parser = build_parser()
    # one spelling of the flight, as the API and the records spell it
    args = parser.parse_args([*CONNECT, "--sequence", "2,3", "--transition", "closed_form"])
    assert args.transition == "closed_form"
    assert parser.parse_args(["bench", "--flight", "closed_form"]).flight == "closed_form"
    with pytest.raises(SystemExit):
        parser.parse_args(["bench", "--flight", "closed-form"])


def test_entry_point_one_line_errors():
    """The installed ``jaxbasin`` script: an argparse error is one line."""
    exe = Path(sys.executable).with_name("jaxbasin")
    if not exe.exists():
        pytest.skip("the jaxbasin entry point is not installed in this environment")
    bad = subprocess.run([str(exe), "learn", "cubic", "--episodes", "-5"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert bad.stderr.strip().splitlines() == [
        "jaxbasin: error: argument --episodes: must be a positive integer, got '-5' "
        "(see 'jaxbasin learn --help')"]


def test_repeated_ctrl_c_ends_quietly(tmp_path):
    """Ctrl-C pressed again and again (stop at the chunk, then at once, then during the
    shutdown): exit status 130, the checkpoint kept, no traceback and no 'Exception ignored
    in atexit callback'."""
    out = tmp_path / "run"
    code = ("import runpy, signal, sys; "
            "signal.signal(signal.SIGINT, signal.default_int_handler); "
            "sys.argv = ['jaxbasin'] + sys.argv[1:]; "
            "runpy.run_module('jaxbasin.cli.main', run_name='__main__')")
    proc = subprocess.Popen([sys.executable, "-c", code, "learn", "gridworld", "--episodes",
                             "50000000", "--batch", "64", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while not (out / "checkpoint.json").exists() and time.time() < deadline:
        time.sleep(0.05)
    for _ in range(6):
        if proc.poll() is not None:
            break
        proc.send_signal(signal.SIGINT)
        time.sleep(0.15)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (proc.returncode, err[-2000:])
    assert "Traceback" not in err and "Exception ignored" not in err, err[-2000:]
    assert json.loads((out / "checkpoint.json").read_text())["episodes_done"] > 0


@pytest.mark.skipif(not os.path.exists("/proc/meminfo"), reason="Linux only")
def test_available_memory_reads_meminfo():
    from jaxbasin.problems.checks import available_memory

    with open("/proc/meminfo") as f:
        line = next(ln for ln in f if ln.startswith("MemAvailable:"))
    assert available_memory() == pytest.approx(int(line.split()[1]) * 1024, rel=0.2)


def test_sweep_warns_about_few_rounds(tmp_path):
    """A sweep whose episodes fill fewer than MIN_ROUNDS batches learns too small a basin:
    it says so before running (and does not when the rounds suffice)."""
    argv = ["sweep", "cubic", "--grids", "12", "--json", "--out"]
    few, enough = run_cases([
        {"argv": argv + [str(tmp_path / "few"), "--episodes-per-cell", "2"]},
        {"argv": argv + [str(tmp_path / "enough"), "--episodes-per-cell", "500"]}], tmp_path)
    assert few["rc"] == 0 and enough["rc"] == 0, (few["err"], enough["err"])
    assert "jaxbasin: warning: grid 12: 288 episodes (2 per start cell)" in few["err"]
    assert "fewer than 16" in few["err"]
    assert "warning" not in enough["err"]


def test_reproduce_counters_count_the_experiments_that_run():
    """Workers take the longest experiments first, so "start" events come in any index
    order; the counters still read [1/n], [2/n], ... in the order printed and the done
    count rises (issue 27: they read [11/11] first)."""
    import io
    from types import SimpleNamespace

    from jaxbasin.cli.reproduce import ProgressLines

    stream = io.StringIO()
    progress = ProgressLines(stream)
    entries = [SimpleNamespace(key=f"k{i}", figure=f"Fig. {i}") for i in range(3)]
    ok = {"status": "ok", "seconds": 1.0, "headline": "fine"}
    for kind, i in (("start", 2), ("start", 0), ("done", 2), ("start", 1), ("done", 1),
                    ("done", 0)):
        progress(kind, i, 3, entries[i], None if kind == "start" else ok)
    lines = stream.getvalue().splitlines()
    assert [ln.split()[0] for ln in lines] == ["[1/3]", "[2/3]", "[1/3]", "[3/3]", "[3/3]",
                                               "[2/3]"]
    assert lines[0].startswith("[1/3] Fig. 2 k2 ...")
    assert ["1 of 3 done" in lines[2], "2 of 3 done" in lines[4], "3 of 3 done" in lines[5]] \
        == [True] * 3


def test_reproduce_first_line_counts_what_runs():
    """The first line's count is the number of experiments the run runs (those left out at
    --quick are named, not counted)."""
    from jaxbasin.problems.reproduce import planned, reproductions

    runs, left_out = planned(None, None, quick=True)
    assert len(runs) + len(left_out) == len(reproductions())
    assert not set(e.key for e in runs) & set(e.key for e in left_out)
    assert all(e.opt_in or e.full_only for e in left_out)
