"""The numbers README.md, docs/*.md and benchmarks/RESULTS.md quote from runs are the numbers
in the results files those runs wrote (issue 27), so a stale claim fails here.

The files are committed under ``docs/results/``, each written by the command named in its
test (not edited by hand):

- ``reproduce_quick.json``: ``jaxbasin reproduce --quick`` (its ``reproduce.json``);
- ``sweep_cubic.json``: ``jaxbasin sweep cubic --json`` (the default sweep, which is also
  the ``sweep-cubic`` entry of a full ``jaxbasin reproduce``);
- ``bench_compass_walker.json``, ``bench_multi_surface_ball.json``: ``jaxbasin bench
  compass-walker --scipy-episodes 20 --json`` and ``jaxbasin bench multi-surface-ball
  --json`` (the engines against their NumPy and numba twins, issue 26);
- ``vibly_bench.json``: ``python benchmarks/vibly.py --systems slip,hovership --rounds 2``;
- ``benchmarks/deep_rl.json``: ``python benchmarks/deep_rl.py --seeds 3``.

The push-recovery and hj_reachability tables are checked the same way in
``tests/test_push_recovery.py`` and ``tests/test_hj_like_for_like.py``.

Each quoted number is read from the markdown with a regular expression and compared with the
file's value rounded to the digits quoted. Rerunning a command and committing its new file
makes every quote of it that no longer matches fail, naming the page and the quote.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"


def load(name: str):
    return json.loads((RESULTS / name).read_text())


def page(name: str) -> str:
    """The markdown page with its lines joined (a quote may wrap)."""
    return re.sub(r"\s+", " ", (ROOT / name).read_text())


def quoted(text: str, pattern: str, where: str) -> re.Match:
    m = re.search(pattern, text)
    assert m, f"{where}: the quote /{pattern}/ is gone; update this test with the page"
    return m


def same(quote: str, value: float, where: str) -> None:
    """``quote`` (e.g. '0.988', '161') equals ``value`` rounded to the quote's decimals."""
    decimals = len(quote.split(".")[1]) if "." in quote else 0
    assert f"{value:.{decimals}f}" == quote, \
        f"{where}: quotes {quote}, the results file says {value:.{decimals + 2}f}"


def test_same_checks_the_digits_quoted():
    same("0.988", 0.98849, "x")
    same("161", 160.6, "x")
    for quote, value in (("0.91", 0.988), ("161", 162.6), ("0.980", 0.9806)):
        with pytest.raises(AssertionError):
            same(quote, value, "x")


def test_readme_reproduce_quick_time_and_verdict():
    """The README's "Time, measured ..." of ``jaxbasin reproduce --quick``: wall clock, CPU
    seconds, the range of per-experiment seconds and "every criterion met"."""
    record = load("reproduce_quick.json")
    assert record["quick"] is True and not record["interrupted"]
    text = page("README.md")
    m = quoted(text, r"reproduce --quick`\): \*\*(\d+) s\*\* wall clock \((\d+) s of CPU in "
                     r"both processes; (\d+)–(\d+) s per experiment[^)]*\), ([^.]*)\.",
               "README.md")
    seconds = [r["seconds"] for r in record["experiments"]]
    same(m[1], record["seconds"], "README.md (reproduce --quick wall clock)")
    same(m[2], record["cpu_seconds"], "README.md (reproduce --quick CPU seconds)")
    same(m[3], min(seconds), "README.md (shortest experiment)")
    same(m[4], max(seconds), "README.md (longest experiment)")
    checks = [c for r in record["experiments"] for c in r.get("checks", [])]
    assert all(r["status"] == "ok" for r in record["experiments"])
    all_met = all(c["ok"] is not False for c in checks)
    assert ("every criterion met" in m[5]) == all_met, (m[5], [
        (r["key"], c["what"]) for r in record["experiments"] for c in r.get("checks", [])
        if c["ok"] is False])


def test_cubic_sweep_quotes():
    """The cubic sweep's IoUs wherever they are quoted: the README's "Does the basin
    converge" paragraph, its paragraph on the default reproduce run, RESULTS's table."""
    table = load("sweep_cubic.json")
    rows = table["rows"]
    assert [r["grid"][0] for r in rows] == [12, 24, 48, 96]
    ious = [r["iou"] for r in rows]
    readme = page("README.md")
    m = quoted(readme, r"the cubic system[^.]*?IoU (?:rises|goes) from ([\d.]+) to ([\d.]+) "
                       r"\(12 to 96 cells", "README.md")
    same(m[1], ious[0], "README.md (cubic sweep, 12 cells)")
    same(m[2], ious[-1], "README.md (cubic sweep, 96 cells)")
    m = quoted(readme, r"its IoU on the 96-cell grid \(([\d.]+)\) is not above the 12-cell "
                       r"grid's \(([\d.]+)\); all four grids lie within ([\d.]+)–([\d.]+)",
               "README.md")
    same(m[1], ious[-1], "README.md (default reproduce, 96 cells)")
    same(m[2], ious[0], "README.md (default reproduce, 12 cells)")
    same(m[3], min(ious), "README.md (lowest IoU of the sweep)")
    same(m[4], max(ious), "README.md (highest IoU of the sweep)")
    assert ious[-1] <= ious[0]  # the README says the finest is not above the coarsest
    results = (ROOT / "benchmarks" / "RESULTS.md").read_text()
    for row in rows:
        name = ",".join(map(str, row["grid"]))
        pattern = rf"\| {name} \| {row['cells']:,} \|[^\n]*\| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \|"
        assert len(re.findall(pattern, results)) == 1, (name, "one row in RESULTS.md")
        m = quoted(results, pattern, "benchmarks/RESULTS.md")
        for quote, key in zip(m.groups(), ("iou", "precision", "recall"), strict=True):
            same(quote, row[key], f"benchmarks/RESULTS.md (cubic sweep, grid {name}, {key})")
    assert f"{table['episodes_per_cell']} episodes per cell" in re.sub(r"\s+", " ", results)


def test_docs_quote_no_stale_learning_numbers():
    """docs/learning.md points to the README's table for the walker's measured read-outs
    instead of repeating them (two copies went stale apart: 0.941 / 0.785 there, 0.95 / 0.77
    in the README)."""
    text = page("docs/learning.md")
    assert "0.941" not in text and "0.785" not in text
    assert "README's table" in text


def test_readme_quotes_its_walker_time_once():
    """The introduction's learning time of the actuated walker is the table's (they said
    "about 3 s (1.6 M ep/s)" and 8.1 s)."""
    text = page("README.md")
    intro = quoted(text, r"takes ([\d.]+) s of learning here on 2 CPU cores", "README.md")
    row = quoted(text, r"\| compass walker, actuated, thesis grid \| 5·10\^6 \| ([\d.]+) \|",
                 "README.md")
    assert intro[1] == row[1]
    assert "1.6 million episodes/s" not in text


def _bench(name: str) -> dict:
    record = load(name)
    return (record[0] if isinstance(record, list) else record)


def test_engine_speed_quotes_are_the_bench_files():
    """The README's introduction and RESULTS's quiet-machine table (issue 26) quote
    ``jaxbasin bench compass-walker --scipy-episodes 20 --json`` and ``jaxbasin bench
    multi-surface-ball --json`` (``bench_compass_walker.json``,
    ``bench_multi_surface_ball.json``): the rates, the paired ratios and their medians."""
    walker = _bench("bench_compass_walker.json")
    row = walker["per_batch"][0]
    readme = page("README.md")
    m = quoted(readme, r"the engine ran ([\d.]+) M episodes/s: ([\d,]+)× a per-episode scipy "
                       r"loop and ([\d.]+)× a hand-vectorized NumPy learner, but only ([\d.]+)× "
                       r"a numba twin", "README.md")
    same(m[1], walker["episodes_per_s"] / 1e6, "README.md (engine rate)")
    scipy = walker["ratios"]["jax/scipy_per_episode"]
    assert m[2] == f"{round(scipy, -3):,.0f}", (m[2], scipy)
    same(m[3], walker["ratios"]["jax/numpy_vectorized"], "README.md (NumPy ratio)")
    same(m[4], row["numba_median_ratio"], "README.md (numba ratio)")
    results = page("benchmarks/RESULTS.md")
    m = quoted(results, r"\| ([\d.]+) M episodes/s \| numba twin ([\d.]+) M \| ([\d.]+) / "
                        r"([\d.]+) / ([\d.]+) \| \*\*([\d.]+)×\*\* \|", "RESULTS.md")
    same(m[1], walker["episodes_per_s"] / 1e6, "RESULTS.md (engine rate)")
    same(m[2], row["numba"]["episodes_per_s"] / 1e6, "RESULTS.md (numba rate)")
    for quote, ratio in zip(m.groups()[2:5], row["numba_paired_ratios"], strict=True):
        same(quote, ratio, "RESULTS.md (JAX / numba pair)")
    same(m[6], row["numba_median_ratio"], "RESULTS.md (JAX / numba median)")
    assert sorted(row["numba_paired_ratios"])[1] == row["numba_median_ratio"]
    m = quoted(results, r"NumPy compacting ([\d.]+) M \| ([\d.]+) / ([\d.]+) / ([\d.]+) \| "
                        r"\*\*([\d.]+)×\*\*", "RESULTS.md")
    same(m[1], row["numpy_vectorized"]["episodes_per_s"] / 1e6, "RESULTS.md (NumPy rate)")
    for quote, ratio in zip(m.groups()[1:4], row["paired_ratios"], strict=True):
        same(quote, ratio, "RESULTS.md (JAX / NumPy pair)")
    ball = _bench("bench_multi_surface_ball.json")
    brow = ball["per_batch"][0]
    m = quoted(results, r"\| ([\d.]+) M episodes/s \(([\d.]+)–([\d.]+) s per run\) \| NumPy "
                        r"bitset ([\d.]+) M \(([\d.]+)–([\d.]+) s per run\) \| ([\d.]+) / "
                        r"([\d.]+) / ([\d.]+) \| \*\*([\d.]+)×\*\*", "RESULTS.md")
    same(m[1], ball["episodes_per_s"] / 1e6, "RESULTS.md (M engine rate)")
    same(m[2], min(brow["runs_seconds"]), "RESULTS.md (M engine shortest run)")
    same(m[3], max(brow["runs_seconds"]), "RESULTS.md (M engine longest run)")
    same(m[4], ball["baselines"]["numpy_bitset"] / 1e6, "RESULTS.md (bitset rate)")
    same(m[5], min(brow["numpy_bitset"]["runs_seconds"]), "RESULTS.md (bitset shortest)")
    same(m[6], max(brow["numpy_bitset"]["runs_seconds"]), "RESULTS.md (bitset longest)")
    for quote, ratio in zip(m.groups()[6:9], brow["paired_ratios"], strict=True):
        same(quote, ratio, "RESULTS.md (M engine pair)")
    same(m[10], brow["median_ratio"], "RESULTS.md (M engine median)")


def test_vibly_table_is_the_bench_file():
    """RESULTS's "Viability kernels against vibly" table quotes ``python benchmarks/vibly.py
    --systems slip,hovership --rounds 2`` (``vibly_bench.json``): pairs, vibly's and our
    rates (wall and per CPU second), the two ratios, per system; the run's kernels agreed."""
    record = load("vibly_bench.json")
    results = page("benchmarks/RESULTS.md")
    for name in ("slip", "hovership"):
        r = record["systems"][name]
        label = "SLIP" if name == "slip" else "hovership"
        m = quoted(results, rf"\| {label} \| ([\d,]+) \| ([\d.,]+) \(([\d.]+) s\) \| "
                            r"([\d.,]+)[^|]*\| ([\d,]+) \(([\d,]+)\) \| ([\d,]+) \| "
                            r"\*\*([\d,]+)×\*\* \| \*\*([\d,]+)×\*\* \|", "RESULTS.md")
        where = f"RESULTS.md (vibly table, {label})"
        assert int(m[1].replace(",", "")) == r["vibly"]["pairs"] == r["ours"]["pairs"], where
        same(m[2].replace(",", ""), r["vibly"]["transitions_per_s"], where)
        same(m[3], r["vibly"]["compute_Q_map_s"], where)
        same(m[4].replace(",", ""), r["vibly"]["transitions_per_cpu_s"], where)
        rates = sorted(x["transitions_per_s"] for x in r["ours"]["rounds"])
        same(m[5].replace(",", ""), r["ours"]["transitions_per_s"], where)
        assert r["ours"]["transitions_per_s"] == rates[-1], where  # the best round
        same(m[6].replace(",", ""), rates[0], where)
        same(m[7].replace(",", ""), r["ours"]["transitions_per_cpu_s"], where)
        same(m[8].replace(",", ""), r["ratio"], where)
        same(m[9].replace(",", ""), r["ratio_cpu"], where)
        assert r["comparison"]["kernel_equal"], where


def test_deep_rl_table_is_the_results_file():
    """RESULTS's "Deep RL against the tabular basins" final-basin table quotes
    ``python benchmarks/deep_rl.py --seeds 3`` (``benchmarks/deep_rl.json``): per learner the
    policy rule's mean ± sd and min–max, and the any rule's mean ± sd over the seeds."""
    record = json.loads((ROOT / "benchmarks" / "deep_rl.json").read_text())["summary"]
    results = page("benchmarks/RESULTS.md")
    for key, label in (("tabular", r"tabular \(Q engine\)"), ("ppo", "PPO"), ("dqn", "DQN")):
        m = quoted(results, rf"\| {label} \| [\d,]+ \| [\d.]+ ± [\d.]+ \| (?:\*\*)?([\d.]+) ± "
                            r"([\d.]+)(?:\*\*)? \| ([\d.]+)–([\d.]+) \| ([\d.]+) ± ([\d.]+) \|",
                   "RESULTS.md")
        where = f"RESULTS.md (deep RL, {key})"
        p, a = record[key]["final_policy"], record[key]["final_any"]
        for quote, value in zip(m.groups(), (p["mean"], p["std"], p["min"], p["max"],
                                             a["mean"], a["std"]), strict=True):
            same(quote, value, where)
