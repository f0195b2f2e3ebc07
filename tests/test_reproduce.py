"""``jaxbasin reproduce``: the entries the problems declare (``Problem.reproductions``), the
runner and the report (report.md, self-contained report.html, reproduce.json), on the
cheapest real experiment (the gridworld, checked against an independent value iteration)
and on synthetic entries declared by a synthetic problem."""

import json
import re
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from jaxbasin.cli.main import main
from jaxbasin.problems import registry
from jaxbasin.problems import reproduce as rp
from jaxbasin.problems.problem import Problem
from jaxbasin.problems.registry import names
from jaxbasin.problems.report import report_blocks, to_markdown, verdict


def _value_iteration(rows, cols, goal, gamma, reward, sweeps=50):
    """Optimal values of the gridworld (moves N/W/S/E, a move off the grid stays put,
    arriving in the goal earns ``reward`` and ends the episode), by plain value iteration."""
    v = np.zeros((rows, cols))
    for _ in range(sweeps):
        new = np.zeros_like(v)
        for r in range(rows):
            for c in range(cols):
                if (r, c) == goal:
                    continue
                best = -np.inf
                for dr, dc in ((-1, 0), (0, -1), (1, 0), (0, 1)):
                    n = (min(max(r + dr, 0), rows - 1), min(max(c + dc, 0), cols - 1))
                    best = max(best, reward if n == goal else gamma * v[n])
                new[r, c] = best
        v = new
    return v


def _fake(key, checks, reason=None, fail=False):
    """A synthetic entry writing one PNG (no JAX): the report machinery alone."""
    def run(quick, out):
        if fail:
            raise RuntimeError("boom")
        import matplotlib.pyplot as plt

        from jaxbasin.plots import save_figure

        fig = plt.figure(figsize=(1, 1))
        path = save_figure(fig, out, "fake.png")
        return rp.Outcome(f"{key} headline", {"value": 1.5 if quick else 3.0}, checks, reason,
                          [path], {"quick": quick, "size": 7})
    return rp.Reproduction(key, "Fig. 0.0", f"fake {key}", "§0", "a claim", f"jaxbasin {key}",
                           run)


class _FakeSystem:
    state_names = ("x",)


@contextmanager
def declared(name, *entries, order=5000):
    """A synthetic problem declaring ``entries`` (``Problem.reproductions``), registered
    while the block runs."""
    problem = registry.register(Problem(name=name, description="synthetic", system=_FakeSystem,
                                        engine="simulate", reproductions=tuple(entries),
                                        order=order))
    try:
        yield problem
    finally:
        registry.PROBLEMS.pop(problem.name)


@pytest.fixture
def fakes():
    added = [_fake("fake-checked", [rp.at_least("score", 0.97, 0.95),
                                    rp.within("error", 0.2, 0.0, 0.1)]),
             _fake("fake-reason", [], "nothing to compare with"),
             _fake("fake-silent", []),
             _fake("fake-failing", [], "x", fail=True)]
    with declared("fake-system", *added):
        yield added


def test_check_helpers_judge_their_criteria():
    assert rp.at_least("s", 0.95, 0.95).ok and not rp.at_least("s", 0.9499, 0.95).ok
    assert rp.at_least("s", 0.9, 0.95).error == pytest.approx(0.1)
    c = rp.within("h", 3.8281, 3.84, 0.039)
    assert c.ok and c.error == pytest.approx(0.0119)
    assert not rp.within("h", 3.7, 3.84, 0.039).ok
    assert rp.within("h", None, 3.84, 0.039).ok is False  # not found: fails


def test_registry_entries_are_complete_and_cover_the_systems():
    entries = rp.reproductions()
    keys = [e.key for e in entries]
    assert {"gridworld", "cubic", "walker-passive", "walker-actuated", "bouncing-ball",
            "multi-surface", "sweep-cubic", "sweep-walker", "two-carts", "transitions",
            "compass-contact", "push-recovery", "balance"} <= set(keys)
    for e in entries:
        assert e.claim and e.section.startswith("§") and e.command.startswith("jaxbasin ")
    # the systems of the thesis's experiments are exercised; systems added later without an
    # entry are named in the report (``uncovered``, checked below)
    covered = {s for e in entries for s in e.systems}
    assert {"gridworld", "cubic", "compass-walker", "bouncing-ball", "multi-surface-ball",
            "two-carts", "four-link", "compass-contact"} <= covered
    assert [e.key for e in rp.reproductions(["cubic", "gridworld"])] == ["gridworld", "cubic"]
    with pytest.raises(ValueError, match="unknown experiment.*nope.*known: gridworld"):
        rp.reproductions(["nope"])


def test_entries_come_from_the_problems_in_their_order():
    """Each system's package declares its entries; they run in the problems' order
    (``Problem.order``), then in the order each problem gives them."""
    owned = rp.owned_reproductions()
    order = {p.name: p.order for p in registry.problems()}
    owners = [name for name, _ in owned]
    assert [order[n] for n in owners] == sorted(order[n] for n in owners)
    for name, entry in owned:
        assert entry in registry.get(name).reproductions
    assert [e.key for e in rp.reproductions(systems=["cubic"])] == \
        [e.key for e in registry.get("cubic").reproductions]
    # the systems named are run in the problems' order, whatever the order given
    both = rp.reproductions(systems=["compass-walker", "gridworld"])
    assert both[0].key == "gridworld" and {e.key for e in both[1:]} == {
        e.key for e in registry.get("compass-walker").reproductions}
    assert rp.reproduction_systems()[0] == "gridworld"
    assert [e.key for e in rp.reproductions(["cubic"], systems=["cubic"])] == ["cubic"]
    with pytest.raises(ValueError, match="known: cubic"):
        rp.reproductions(["gridworld"], systems=["cubic"])


def test_unknown_or_entry_less_systems_are_refused(capsys):
    without = [n for n in names() if not registry.get(n).reproductions]
    assert without  # e.g. a system added without an experiment
    with pytest.raises(ValueError, match=f"{without[0]} has no reproduction entries.*"
                                         "systems with reproduction entries: gridworld"):
        rp.reproductions(systems=[without[0]])
    with pytest.raises(ValueError, match="pogo is not a registered system; systems with "
                                         "reproduction entries: gridworld, "):
        rp.reproductions(systems=["pogo"])
    assert main(["reproduce", "pogo", "--list"]) == 2
    assert "systems with reproduction entries: gridworld" in capsys.readouterr().err
    assert main(["reproduce", "gridworld", "--list"]) == 0
    (line,) = capsys.readouterr().out.splitlines()
    assert line.split()[:2] == ["gridworld", "gridworld"]


def test_a_key_two_problems_declare_is_refused():
    with declared("fake-one", _fake("fake-twice", [])), \
            declared("fake-two", _fake("fake-twice", [])):
        with pytest.raises(ValueError, match="'fake-twice' of fake-two is already the key of "
                                             "an entry of fake-one"):
            rp.reproductions()


def test_report_of_synthetic_entries(tmp_path, fakes, capsys):
    out = tmp_path / "rep"
    status = main(["reproduce", "--quick", "--jobs", "1", "--only",
                   "fake-checked,fake-reason,fake-silent,fake-failing", "--out", str(out)])
    assert status == 1  # two entries failed: the silent one and the failing one
    record = json.loads((out / "reproduce.json").read_text())
    by_key = {r["key"]: r for r in record["experiments"]}
    assert list(by_key) == ["fake-checked", "fake-reason", "fake-silent", "fake-failing"]
    assert by_key["fake-checked"]["settings"] == {"quick": True, "size": 7}
    assert by_key["fake-checked"]["numbers"] == {"value": 1.5}
    checks = by_key["fake-checked"]["checks"]
    assert [c["ok"] for c in checks] == [True, False]
    assert verdict(by_key["fake-checked"]) == "1 of 2 criteria met"
    # an outcome with neither a comparison nor a reason is refused
    assert by_key["fake-silent"]["status"] == "failed"
    assert "no comparison with a ground truth" in by_key["fake-silent"]["error"]
    assert by_key["fake-failing"]["error"] == "RuntimeError: boom"
    md = (out / "report.md").read_text()
    assert "nothing to compare with" in md and "FAILED: RuntimeError: boom" in md
    html = (out / "report.html").read_text()
    images = re.findall(r'<img alt="[^"]*" src="([^"]+)"', html)
    assert len(images) == 2 and all(s.startswith("data:image/png;base64,") for s in images)
    assert "fake.png" in md and (out / "fake-checked" / "fake.png").is_file()
    err = capsys.readouterr().err
    assert "[1/4] Fig. 0.0 fake-checked ..." in err and "[4/4]" in err


def test_reproduce_gridworld_end_to_end(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["reproduce", "--quick", "--only", "gridworld", "--out", str(out)]) == 0
    record = json.loads((out / "reproduce.json").read_text())
    assert record["quick"] is True and record["machine"]["cores"] >= 1
    covered = {s for e in rp.reproductions() for s in e.systems}
    assert record["uncovered"] == [n for n in names() if n not in covered]
    (r,) = record["experiments"]
    assert r["status"] == "ok" and r["seconds"] > 0 and r["cpu_seconds"] > 0
    # the settings that made it: those jaxbasin learn writes
    summary = json.loads((out / "gridworld" / "summary.json").read_text())
    assert r["settings"]["learning"] == summary["learning"]
    assert r["settings"]["episodes"] == summary["episodes"] == 20_000
    assert r["numbers"]["iou"] == summary["iou"]
    # the reported value error against an independent value iteration on the saved table
    q = np.load(out / "gridworld" / "q.npz")["q"][0].max(-1).reshape(5, 5)
    lr = summary["learning"]
    exact = _value_iteration(5, 5, (2, 2), lr["gamma"], lr["reward"])
    free = np.ones((5, 5), bool)
    free[2, 2] = False
    err = np.abs(q - exact)[free].max()
    assert r["numbers"]["max_q_error"] == pytest.approx(err, abs=1e-9)
    assert err < 1e-3
    assert all(c["ok"] for c in r["checks"] if c["ok"] is not None)
    # report: every experiment row has a comparison or a stated reason; images embedded
    md = (out / "report.md").read_text()
    for path in re.findall(r"!\[[^]]*\]\(([^)]+)\)", md):
        assert (out / path).is_file()
    html = (out / "report.html").read_text()
    assert html.count('src="data:image/png;base64,') == len(r["figures"]) == 2
    assert "`jaxbasin learn gridworld`" in md
    blocks = report_blocks(record)
    assert to_markdown(blocks) == md
    assert "[1/1] Fig. 4.4 gridworld" in capsys.readouterr().err


def test_reproduce_errors(capsys, tmp_path):
    assert main(["reproduce", "--only", "gridworld,bogus", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("jaxbasin: error: --only gridworld,bogus: unknown experiment(s) "
                          "bogus; known: gridworld")
    file = tmp_path / "f"
    file.write_text("")
    assert main(["reproduce", "--only", "gridworld", "--out", str(file)]) == 2
    assert "is a file" in capsys.readouterr().err
    assert main(["reproduce", "--list"]) == 0
    listed = capsys.readouterr().out
    assert "jaxbasin learn compass-walker" in listed and Path(str(tmp_path)).exists()


def test_left_out_entries_are_named_with_their_command(tmp_path):
    """A full-size-only entry is left out at --quick and an opt-in one from every run; the
    report names both as left out, with the command that runs them; --only runs them."""
    checked = _fake("fake-checked", [rp.at_least("s", 1.0, 0.5)])
    slow = rp.replace_fields(_fake("fake-slow", [rp.at_least("s", 1.0, 0.5)]),
                             full_only="too slow for --quick")
    rare = rp.replace_fields(_fake("fake-rare", [rp.at_least("s", 1.0, 0.5)]),
                             opt_in="longer than all the rest")
    with declared("fake-left-out", checked, slow, rare):
        mine = ["fake-left-out"]  # this system's entries alone (``jaxbasin reproduce SYSTEM``)
        quick = rp.reproduce(tmp_path / "q", quick=True, systems=mine)
        full = rp.reproduce(tmp_path / "f", quick=False, systems=mine)
        named = rp.reproduce(tmp_path / "n", quick=True, only=["fake-slow", "fake-rare"])
    assert quick["systems"] == mine and named["systems"] is None
    assert [r["key"] for r in quick["experiments"]] == ["fake-checked"]
    assert quick["left_out"] == ["fake-slow", "fake-rare"]
    assert [r["key"] for r in full["experiments"]] == ["fake-checked", "fake-slow"]
    assert full["left_out"] == ["fake-rare"]
    assert [r["key"] for r in named["experiments"]] == ["fake-slow", "fake-rare"]
    assert named["left_out"] == []
    md = to_markdown(report_blocks(quick | {"command_line": "jaxbasin reproduce --quick"}))
    notes = md.split("## Not reproduced")[1]
    assert "`fake-slow`" in notes and "left out at --quick: too slow for --quick" in notes
    assert "`jaxbasin reproduce --only fake-slow`" in notes and "`jaxbasin fake-slow`" in notes
    assert "opt-in" in notes and "`jaxbasin reproduce --only fake-rare`" in notes
    assert "fake-slow" not in to_markdown(report_blocks(full)).split("## Not reproduced")[1]
