# ruff: noqa: E501  (the printed markdown section keeps its lines)
"""Push-recovery basin of the four-link walker: the table-free reference, learning, the
read-outs against the reference, the reference's recall against a larger budget, figures.

    python benchmarks/push_recovery.py [--stage all|learn|verify|reference|recall|report]
        [--episodes N] [--first 2] [--ce-iterations 3] [--ce-population 16]
        [--ce-length 15] [--recall-first 3] [--recall-iterations 0]
        [--recall-population 32] [--recall-set ring|far] [--recall-part K/N]
        [--rows 15,14,...] [--merge-from FILE ...] [--out DIR]

Stages (issue 25, item 1; docs/multilink.md), each saving into DIR so that they can run as
separate processes and a rerun resumes:

- ``learn``: learn the table (``learn_push_basin``, no validation): DIR/table.npz,
  DIR/learn.json;
- ``verify``: the table's read-outs on the cell centres (``table_readouts``: max Q > eps,
  the verified read-out with and without the 3 s hold, the greedy policy):
  DIR/readouts.npz;
- ``reference``: ``push_reference`` on the 16 × 16 cell centres, one lean row (16 pushes)
  at a time (``--rows``: which, in which order), saved to DIR/reference.npz after each row.
  It takes no table. ``--merge-from``: rows another process computed;
- ``recall``: the pushes the reference does not recover but that touch a recovered one
  (8-neighbours) under a larger budget (every choice of the first ``--recall-first``
  decisions and a cross-entropy search of ``--recall-iterations`` ×
  ``--recall-population``); the pushes it finds are the reference's misses:
  DIR/recall.json (``--recall-part K/N``: every N-th of those pushes from the K-th, in
  DIR/recall_KofN.json, merged by ``report``; ``--recall-set far``: the other unrecovered
  pushes instead, DIR/far_recall*.json, not in the report);
- ``report``: the markdown section (benchmarks/RESULTS.md), DIR/push_recovery.json and
  the figure DIR/push_recovery_basin.png from the saved stages;
- ``all``: learn, verify, reference, recall, report.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

REF_KEYS = ("recovered", "exhaustive_count", "exhaustive", "ce_found", "ce_tried",
            "ce_recovered", "fell_all", "entered_count")


def reference_stage(args, out: Path) -> dict:
    """The table-free reference, row by row, resumable (DIR/reference.npz)."""
    from jaxbasin.systems.multilink.push_recovery import (
        DecisionRunner,
        cell_centres,
        push_points,
        push_recovery_task,
        push_reference,
    )

    task = push_recovery_task()
    lean, vel = cell_centres(task)
    ll, vv = np.meshgrid(lean, vel, indexing="ij")
    pts = push_points(task, ll.ravel(), vv.ravel()).reshape(len(lean), len(vel), -1)
    settings = {"first": args.first, "ce_length": args.ce_length,
                "ce_iterations": args.ce_iterations, "ce_population": args.ce_population,
                "seed": args.seed}
    path = out / "reference.npz"
    rows: dict = {}
    if path.exists():
        old = np.load(path, allow_pickle=False)
        if json.loads(str(old["settings"])) == settings:
            rows = {int(r): {k: old[k][i] for k in REF_KEYS}
                    for i, r in enumerate(old["rows"])}
            rows_sec = dict(zip(old["rows"].tolist(), old["row_seconds"].tolist(), strict=True))
        else:
            raise SystemExit(f"{path} has other settings ({old['settings']}); move it away")
    else:
        rows_sec = {}
    for extra in args.merge_from:  # rows computed by another process (same settings)
        other = np.load(extra, allow_pickle=False)
        if json.loads(str(other["settings"])) != settings:
            raise SystemExit(f"{extra} has other settings ({other['settings']})")
        for i, r in enumerate(other["rows"].tolist()):
            if r not in rows:
                rows[r] = {k: other[k][i] for k in REF_KEYS}
                rows_sec[r] = float(other["row_seconds"][i])
    order_todo = (range(len(lean)) if args.rows is None
                  else [int(r) for r in args.rows.split(",")])
    unsolved = 0
    runner = None
    for i in order_todo:
        if i in rows:
            continue
        runner = DecisionRunner(task) if runner is None else runner
        ref = push_reference(task, pts[i], runner=runner, **settings)
        rows[i] = {k: np.asarray(ref[k]) for k in REF_KEYS}
        rows_sec[i] = ref["seconds"]
        unsolved += ref["unsolved"]
        order = sorted(rows)
        np.savez(path, rows=np.asarray(order), row_seconds=np.asarray([rows_sec[r] for r in order]),
                 settings=json.dumps(settings),
                 **{k: np.stack([rows[r][k] for r in order]) for k in REF_KEYS})
        print(f"row {i} (lean {lean[i]:+.3f}): {int(rows[i]['recovered'].sum())} recovered, "
              f"{ref['seconds']:.0f} s, load {os.getloadavg()[0]:.1f}", flush=True)
    missing = sorted(set(range(len(lean))) - set(rows))
    if missing:
        raise SystemExit(f"reference rows {missing} not computed yet (run --stage reference)")
    full = {k: np.stack([rows[r][k] for r in range(len(lean))]) for k in REF_KEYS}
    full["row_seconds"] = np.asarray([rows_sec[r] for r in range(len(lean))])
    full["settings"] = settings
    return full


def recall_stage(args, out: Path, ref: dict) -> dict:
    """A larger budget on the unrecovered 8-neighbours of the reference (DIR/recall.json)."""
    from jaxbasin.systems.multilink.push_recovery import (
        cell_centres,
        push_points,
        push_recovery_task,
        push_reference,
    )

    t0 = time.perf_counter()
    rec = np.asarray(ref["recovered"], bool)
    grow = np.zeros_like(rec)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            sh = np.roll(np.roll(rec, di, 0), dj, 1)
            if di == 1:
                sh[0] = False
            if di == -1:
                sh[-1] = False
            if dj == 1:
                sh[:, 0] = False
            if dj == -1:
                sh[:, -1] = False
            grow |= sh
    ring = grow & ~rec
    if args.recall_set == "far":  # every other unrecovered push
        ring = ~grow & ~rec
    task = push_recovery_task()
    lean, vel = cell_centres(task)
    ll, vv = np.meshgrid(lean, vel, indexing="ij")
    idx = np.flatnonzero(ring.ravel())
    n_ring = idx.size
    part, n_parts = (int(x) for x in args.recall_part.split("/"))
    idx = idx[part::n_parts]
    pts = push_points(task, ll.ravel()[idx], vv.ravel()[idx])
    big = push_reference(task, pts, first=args.recall_first, ce_length=args.ce_length,
                         ce_iterations=args.recall_iterations,
                         ce_population=args.recall_population, seed=args.seed + 1)
    found = np.asarray(big["recovered"], bool)
    res = {"ring_pushes": int(n_ring), "part": args.recall_part, "pushes": int(idx.size),
           "found": int(found.sum()),
           "found_cells": [[float(ll.ravel()[k]), float(vv.ravel()[k])] for k in idx[found]],
           "found_exhaustive": int(np.asarray(big["exhaustive"]).sum()),
           "found_ce": int(np.asarray(big["ce_found"]).sum()),
           "reference_cells": int(rec.sum()),
           "recall_lower_bound": float(rec.sum() / (rec.sum() + found.sum())),
           "settings": {"first": args.recall_first, "ce_length": args.ce_length,
                        "ce_iterations": args.recall_iterations,
                        "ce_population": args.recall_population, "seed": args.seed + 1},
           "sequences": big["sequences"], "seconds": time.perf_counter() - t0}
    name = "recall.json" if n_parts == 1 else f"recall_{part}of{n_parts}.json"
    if args.recall_set == "far":
        name = f"far_{name}"
    (out / name).write_text(json.dumps(res, indent=2))
    return res


def merged_recall(out: Path):
    """DIR/recall.json, or the parts DIR/recall_KofN.json merged (None if incomplete)."""
    if (out / "recall.json").exists():
        return json.loads((out / "recall.json").read_text())
    parts = [json.loads(p.read_text()) for p in sorted(out.glob("recall_*of*.json"))]
    if not parts:
        return None
    n = int(parts[0]["part"].split("/")[1])
    if len(parts) != n:
        return None
    found = sum(p["found"] for p in parts)
    rec = parts[0]["reference_cells"]
    return {"ring_pushes": parts[0]["ring_pushes"], "found": found,
            "found_cells": [c for p in parts for c in p["found_cells"]],
            "found_exhaustive": sum(p["found_exhaustive"] for p in parts),
            "found_ce": sum(p["found_ce"] for p in parts), "reference_cells": rec,
            "recall_lower_bound": rec / (rec + found), "settings": parts[0]["settings"],
            "sequences": sum(p["sequences"] for p in parts),
            "seconds": sum(p["seconds"] for p in parts), "parts": n}


def learn_stage(args, out: Path) -> None:
    """Learn the table (no validation): DIR/table.npz (q, curve) and DIR/learn.json."""
    from jaxbasin.systems.multilink.push_recovery import PUSH_TOLERANCE, learn_push_basin

    res = learn_push_basin(episodes=args.episodes, batch=args.batch, seed=args.seed,
                           tolerance=PUSH_TOLERANCE, validate=False)
    np.savez(out / "table.npz", q=np.asarray(res["q"]), curve=np.asarray(res["curve"]))
    keep = {k: res[k] for k in ("episodes", "seconds", "compile_seconds", "episodes_per_s",
                                "eps", "counts", "batch", "settings")}
    (out / "learn.json").write_text(json.dumps(keep, indent=2, default=float))
    print(f"learned {res['episodes']} episodes in {res['seconds']:.1f} s "
          f"(+{res['compile_seconds']:.1f} s compile)", flush=True)


def verify_stage(out: Path) -> None:
    """The table's read-outs (``table_readouts``: max Q > eps, verified with and without the
    3 s hold, greedy) on the cell centres: DIR/readouts.npz. Needs DIR/table.npz."""
    from jaxbasin.systems.multilink.push_recovery import (
        push_recovery_config,
        push_recovery_task,
        table_readouts,
    )

    q = np.load(out / "table.npz")["q"]
    ro = table_readouts(push_recovery_task(), q, push_recovery_config().eps)
    np.savez(out / "readouts.npz", **ro)
    print(f"read-outs: {int(ro['verified'].sum())} verified (3 s hold), "
          f"{int(ro['verified_goal'].sum())} entering, {ro['seconds']:.0f} s", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--stage", choices=("all", "reference", "learn", "verify", "recall",
                                        "report"),
                    default="all")
    ap.add_argument("--episodes", type=int, default=2048)
    ap.add_argument("--batch", type=int, default=512)
    ap.add_argument("--first", type=int, default=2)
    ap.add_argument("--ce-iterations", type=int, default=3)
    ap.add_argument("--ce-population", type=int, default=16)
    ap.add_argument("--ce-length", type=int, default=15)
    ap.add_argument("--recall-first", type=int, default=3)
    ap.add_argument("--recall-iterations", type=int, default=0,
                    help="cross-entropy rounds of the recall check (0: exhaustive only)")
    ap.add_argument("--recall-population", type=int, default=32)
    ap.add_argument("--recall-set", choices=("ring", "far"), default="ring",
                    help="recall stage: the unrecovered pushes touching a recovered one "
                         "(ring, reported) or all the others (far: DIR/far_recall*.json)")
    ap.add_argument("--recall-part", default="0/1",
                    help="recall stage: K/N computes every N-th ring push from the K-th")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rows", default=None,
                    help="reference stage: the lean rows to compute, in order (e.g. 15,14,13)")
    ap.add_argument("--merge-from", nargs="*", default=[],
                    help="reference.npz files of other processes (same settings) to merge")
    ap.add_argument("--out", default="runs/push_recovery")
    args = ap.parse_args()

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if args.stage in ("learn", "all"):
        learn_stage(args, out)
        if args.stage == "learn":
            return
    if args.stage in ("verify", "all"):
        verify_stage(out)
        if args.stage == "verify":
            return
    ref = reference_stage(args, out)
    if args.stage == "reference":
        return
    if args.stage in ("recall", "all"):
        print(json.dumps(recall_stage(args, out, ref), indent=2))
        if args.stage == "recall":
            return

    from jaxbasin.systems.multilink.plots import plot_push_basin, plot_push_learning_curve
    from jaxbasin.systems.multilink.push_recovery import score_push_basin, tipping_energy

    reference = {k: ref[k].ravel() for k in REF_KEYS}
    reference["settings"] = ref["settings"]
    saved = np.load(out / "table.npz")
    res = json.loads((out / "learn.json").read_text())
    ro = np.load(out / "readouts.npz")
    readouts = {k: ro[k] for k in ro.files}
    readouts["seconds"] = float(readouts["seconds"])
    readouts["rollouts"] = int(readouts["rollouts"])
    val = score_push_basin(readouts, reference)
    recall = merged_recall(out)
    wall = time.perf_counter() - t0
    from jaxbasin.systems.multilink.dynamics import FourLinkWalker

    table_bytes = int(saved["q"].nbytes)
    count = ref["exhaustive_count"]
    record = {
        "episodes": res["episodes"], "batch": args.batch, "learn_seconds": res["seconds"],
        "compile_seconds": res["compile_seconds"], "episodes_per_s": res["episodes_per_s"],
        "validation_seconds": val["seconds"], "table_rollouts": val["rollouts"],
        "wall_seconds": wall, "reference_seconds": float(ref["row_seconds"].sum()),
        "reference_settings": ref["settings"],
        "reference_sequences": int(count.size * 5 ** ref["settings"]["first"]
                                   + ref["ce_tried"].sum()),
        "reference_cells": int(ref["recovered"].sum()),
        "reference_exhaustive_cells": int(ref["exhaustive"].sum()),
        "reference_ce_cells": int(ref["ce_found"].sum()),
        "exhaustive_count_median_recovered": float(np.median(count[count > 0])) if (count > 0).any() else 0.0,
        "exhaustive_count_min_recovered": int(count[count > 0].min()) if (count > 0).any() else 0,
        "entered_not_held_sequences": int((ref["entered_count"] - count).sum()),
        "precision": val["precision"], "recall": val["recall"], "iou": val["iou"],
        "learned_cells": int(val["learned"].sum()), "cells": int(val["learned"].size),
        "greedy_cells": int(val["greedy"].sum()),
        "verified_goal_cells": int(val["verified_goal"].sum()),
        "goal_precision": val["goal_precision"], "goal_recall": val["goal_recall"],
        "goal_not_held": val["goal_not_held"],
        "verified_cells": int(val["verified"].sum()),
        "verified_precision": val["verified_precision"],
        "verified_recall": val["verified_recall"], "verified_iou": val["verified_iou"],
        "verified_outside_reference": val["verified_outside_reference"],
        "recall_check": recall, "table_bytes": table_bytes,
        "tipping_energy_J": tipping_energy(FourLinkWalker()),
        "settings": res["settings"], "counts": list(res["counts"]),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores",
        "load_after": os.getloadavg(),
    }
    (out / "push_recovery.json").write_text(json.dumps(record, indent=2, default=float))
    plot_push_basin(val).savefig(out / "push_recovery_basin.png", dpi=120)
    plot_push_learning_curve(saved["curve"]).savefig(out / "push_recovery_curve.png", dpi=110)

    s = res["settings"]
    rs = ref["settings"]
    rc = recall or {}
    rcs = rc.get("settings", {})
    recall_budget = (f"every choice of the first {rcs['first']} decisions"
                     + (f", CE {rcs['ce_iterations']} × {rcs['ce_population']}"
                        if rcs["ce_iterations"] else ", no cross-entropy")) if rcs else "–"
    print(f"""## Push-recovery basin of the four-link walker (issue 15, item 4b; recovery redefined, issue 25)

`python benchmarks/push_recovery.py --episodes {args.episodes} --first {rs['first']} --ce-iterations {rs['ce_iterations']} --ce-population {rs['ce_population']}`
on {record['machine']} (shared with other jobs), JAX CPU float32.

Recovered: within {s['horizon_decisions']} decisions ({s['horizon_decisions'] * s['steps_per_decision'] * s['dt']:.0f} s) the walker enters the standing set
(both feet within {s['stand_gap'] * 1e3:g} mm of the ground, lean and joints within {s['stand_posture']:g} rad of the stance, kinetic
energy ≤ {s['stand_energy']:g} J, a tenth of the {record['tipping_energy_J']:.1f} J that tips the stance over a foot), and the standing
controller (holding PD alone) then keeps it there for {s['hold_decisions']} decisions ({s['hold_decisions'] * s['steps_per_decision'] * s['dt']:.0f} s).
Cells {res['counts'][0]} × {res['counts'][1]}, decision {s['steps_per_decision']} × {s['dt']} s, {s['sweeps']} sweeps, tolerance {s['tolerance']:g} m/s; learning α {s['alpha']}, γ {s['gamma']}, ε {s['explore']}, GOAL = entering the standing set.

| quantity | value |
|---|---:|
| reference: exhaustive sequences per push (first {rs['first']} decisions, then the standing controller) | {5 ** rs['first']} |
| reference: cross-entropy budget per unrecovered push (iterations × population, {rs['ce_length']} decisions) | {rs['ce_iterations']} × {rs['ce_population']} |
| reference: sequences simulated | {record['reference_sequences']} |
| reference time (s, incl. compile, summed over rows) | {record['reference_seconds']:.0f} |
| pushes recovered (reference) | {record['reference_cells']} / {record['cells']} |
| … by the exhaustive search / only by the cross-entropy search | {record['reference_exhaustive_cells']} / {record['reference_ce_cells']} |
| recovering exhaustive sequences per recovered push (median, min) | {record['exhaustive_count_median_recovered']:.0f}, {record['exhaustive_count_min_recovered']} |
| exhaustive sequences that enter the standing set but are not held | {record['entered_not_held_sequences']} |
| larger budget on the {rc.get('ring_pushes', '–')} unrecovered neighbours ({recall_budget}): pushes found | {rc.get('found', '–')} |
| reference recall, bounded by that budget | {rc.get('recall_lower_bound', float('nan')):.3f} |
| episodes learned | {record['episodes']} |
| learning time (s, excl. compile) / compile (s) | {record['learn_seconds']:.1f} / {record['compile_seconds']:.1f} |
| learned basin cells (max Q > eps) | {record['learned_cells']} / {record['cells']} |
| max-Q precision / recall / IoU | {record['precision']:.3f} / {record['recall']:.3f} / {record['iou']:.3f} |
| verified, task goal only (some first action, then greedy, enters the standing set) | {record['verified_goal_cells']} |
| … of which no witness is held 3 s | {record['goal_not_held']} |
| verified, witnesses re-checked with the 3 s hold | {record['verified_cells']} |
| verified precision / recall / IoU | {record['verified_precision']:.3f} / {record['verified_recall']:.3f} / {record['verified_iou']:.3f} |
| verified pushes outside the reference (reference misses) | {record['verified_outside_reference']} |
| greedy policy alone recovers | {record['greedy_cells']} |
| validation time (s, table rollouts incl. compile) | {record['validation_seconds']:.0f} |
""")


if __name__ == "__main__":
    main()
