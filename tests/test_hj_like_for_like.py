"""The like-for-like hj_reachability comparison that benchmarks/RESULTS.md quotes is the one in
``docs/results/hj_like_for_like.json`` (written by ``benchmarks/hj_like_for_like.py``, whose
runs need hj_reachability and are not part of the suite): every quoted precision / recall of
the "Like for like" tables is the file's value rounded to the digits quoted, and the
closed-form claim behind "T = 10 is the fixed point" is recomputed here independently."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results" / "hj_like_for_like.json"


@pytest.fixture(scope="module")
def runs():
    return json.loads(RESULTS.read_text())["runs"]


@pytest.fixture(scope="module")
def section():
    text = (ROOT / "benchmarks" / "RESULTS.md").read_text()
    start = text.index("**Like for like**")
    return text[start:text.index("### Compass walker", start)]


def pair(text: str) -> tuple[str, str]:
    m = re.fullmatch(r"\s*([0-9.]+) / ([0-9.]+)\s*", text)
    assert m, f"not a 'P / R' pair: {text!r}"
    return m.group(1), m.group(2)


def same(quoted: str, value: float, where: str):
    digits = len(quoted.split(".")[1]) if "." in quoted else 0
    assert f"{value:.{digits}f}" == quoted, f"{where}: quoted {quoted}, file {value:.6f}"


def sweep_rows(runs):
    """Table rows of the sweeps; the first sweep's rows predate the ``substeps`` field and
    ran with the task's default (``CubicLinear.substeps`` = 4)."""
    for key in ("sweep", "sweep_substeps16", "sweep_1608"):
        for row in runs.get(key, {}).get("rows", []):
            yield {"substeps": 4, **row}


def test_the_sweep_table_quotes_the_file(runs, section):
    rows = re.findall(r"^\| (\d+)² \| (\d+) \| (\d+) \| ([0-9.]+) \| ([^|]+) \| ([^|]+) \|$",
                      section, re.M)
    assert len(rows) >= 11, "the sweep table is gone; update this test with the page"
    for n, k, sub, build, opt, pes in rows:
        match = [r for r in sweep_rows(runs) if (r["n"], r["samples"], r["substeps"])
                 == (int(n), int(k), int(sub))]
        assert len(match) == 1, f"no single run for {n}² K={k} substeps={sub}"
        r, where = match[0], f"{n}² K={k} substeps={sub}"
        same(build, r["build_s"][0], where + " build")
        sc = r["scores"]
        p, rc = pair(opt.split("(")[0])
        same(p, sc["fixed_raster402_point_optimistic"]["precision"], where)
        same(rc, sc["fixed_raster402_point_optimistic"]["recall"], where)
        if pes.strip() != "the same":
            p, rc = pair(pes)
            same(p, sc["fixed_raster402_point_pessimistic"]["precision"], where)
            same(rc, sc["fixed_raster402_point_pessimistic"]["recall"], where)
        else:  # K = 1: one sample, so both sides are one answer
            assert (sc["fixed_raster402_point_optimistic"]
                    == sc["fixed_raster402_point_pessimistic"])


def test_the_like_for_like_201_rows_quote_the_file(runs, section):
    hj = [r for r in runs["timing201"]["rows"] if r["tool"] != "table"
          and r.get("layout") == "centres"]
    edges = [r for r in runs["timing201"]["rows"] if r.get("layout") == "edges"]
    table = [r for r in runs["timing201"]["rows"] if r["tool"] == "table"]
    assert len(hj) == 2 and len(edges) == 1 and len(table) == 2
    line = re.search(r"^\| 201² \| hj, T = 10 \(T = 20, 40[^|]*\| ([^|]+) \| ([^|]+) \| "
                     r"([^|]+) \|", section, re.M)
    assert line, "the 201² hj row is gone"
    p, rc = pair(line.group(1))
    for r in hj:
        same(p, r["scores"]["T10_raster402"]["precision"], "hj 201²")
        same(rc, r["scores"]["T10_raster402"]["recall"], "hj 201²")
    for q, r in zip(line.group(3).split(";"), hj, strict=True):
        same(q.strip(), r["solve_s"], "hj 201² solve s")
    line = re.search(r"^\| 201² \| table hold 1[^|]*\| ([^|]+) \| ([^|]+) \| ([^|]+) \|",
                     section, re.M)
    assert line, "the 201² table row is gone"
    opt, pes = line.group(1).split(";")
    for r in table:
        for quoted, side in ((opt, "optimistic"), (pes, "pessimistic")):
            p, rc = pair(quoted)
            same(p, r["scores"][f"fixed_raster402_point_{side}"]["precision"], "table 201²")
            same(rc, r["scores"][f"fixed_raster402_point_{side}"]["recall"], "table 201²")
            same(p, r["scores"][f"T10_raster402_point_{side}"]["precision"], "table 201² T")
    for q, r in zip(line.group(3).split(";"), table, strict=True):
        same(q.strip(), r["build_s"][-1], "table 201² warm build s")
    p, rc = pair(re.search(r"run H's nodes \(201 from −2 to 2\) \| ([^|]+) \|",
                           section).group(1))
    same(p, edges[0]["scores"]["T10_raster402"]["precision"], "hj, run H's nodes")


def test_the_floor_counts_are_the_file(runs, section):
    floor = {r["substeps"]: r for r in runs["floor"]["rows"]}
    m = re.search(r"makes (\d+) points outside the\s+closed-form basin reachable in the task "
                  r"itself \(margins up to ([0-9.]+)\), (\d+) at 16 substeps, (\d+)\s+at 64",
                  section)
    assert m, "the floor sentence is gone"
    assert int(m.group(1)) == floor[4]["max_push_goal_outside_reference"]
    same(m.group(2), floor[4]["margin_max"], "floor margin")
    assert int(m.group(3)) == floor[16]["max_push_goal_outside_reference"]
    assert int(m.group(4)) == floor[64]["max_push_goal_outside_reference"]
    # a path inside the sink for less than one test interval: the margin is below it
    for r in floor.values():
        assert r["margin_max"] is None or r["margin_max"] < r["test_interval"]


def test_no_basin_point_needs_more_than_the_quoted_time():
    """6.70 time units (the page): the max push from x1 = -2 to the goal edge a - r, by a
    plain RK4 march in float64 (no project code), is the slowest optimal time of the window;
    every other start is faster (the x1 flow is scalar and the time decreasing in x1) and
    |x2| < r comes by ln(2 / 0.15) = 2.59."""
    f = lambda x: -x**3 + x + 0.5  # noqa: E731
    x, t, h = -2.0, 0.0, 1e-4
    while True:
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        nxt = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if nxt >= 0.85:
            t += h * (0.85 - x) / (nxt - x)
            break
        x, t = nxt, t + h
    assert t == pytest.approx(6.7043, abs=2e-4)
    assert math.log(2 / 0.15) < t < 10.0
    text = (ROOT / "benchmarks" / "RESULTS.md").read_text()
    assert "after 6.70\ntime units" in text or "after 6.70 time units" in text
    from jaxbasin.systems.cubic.dynamics import max_push_time

    xs = np.linspace(-2.0, 0.84, 200)
    times = max_push_time(1.0, 0.5, xs, 0.85)
    assert np.all(np.diff(times) < 0) and times[0] == pytest.approx(t, abs=2e-4)
