"""``jaxbasin reproduce``: the runner of the thesis's experiments the library implements,
and the helpers their entries share; it returns plain data (``jaxbasin.problems.report``
writes ``report.md``, ``report.html`` and ``reproduce.json`` from it).

An entry (``Reproduction``) names the thesis's figures and section, quotes or paraphrases
the thesis's claim, gives the command that reruns it at full size, and has a function
``run(quick, out) -> Outcome``: it computes at the embedded defaults (thesis sizes, or the
smaller ``quick`` sizes it documents), writes its PNGs into the folder ``out`` and returns
our numbers, the comparisons with a ground truth (``Check``: analytic formula, exact or
simulated reference) or the reason none exists, the figures and the settings.

The entries belong to the systems: a system's package declares them on its ``Problem``
(``reproductions=(Reproduction(...), ...)``, by convention the tuple ``REPRODUCTIONS`` of
``jaxbasin/systems/<name>/reproduce.py``; a ``--problems`` file may declare them too).
Adding an experiment is adding an entry to that tuple. The runner finds them through the
problem registry (``registry.with_plan("reproduce")``): problems in their order
(``Problem.order``), each problem's entries in the order given; keys are unique across all
problems. ``reproduce(out, systems=[names], only=[keys])`` runs a subset.

The entries call the functions the other commands call (e.g. ``Problem.make_setup``,
``run_experiment``, ``write_outputs``, ``sweep``, ``run_balance``), never copies of them;
the steps several entries share are here (``learn_run``, ``sweep_run``, ``basin_checks``,
``learn_numbers``, ``learn_settings``, ``bracket_scores``, ``save_png``).

An entry may be left out of a run: ``full_only`` (a reason) leaves it out at ``--quick``,
``opt_in`` out of every run unless ``--only`` names it (e.g. the balance entry, longer than
the rest of a full run together); the report lists each left-out entry under "Not
reproduced" with the reason and the command that runs it.
"""

from __future__ import annotations

import math
import time
import traceback
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from jaxbasin.core.machine import machine


@dataclass(frozen=True)
class Check:
    """One comparison of our number with a ground truth.

    what: the quantity; ours: our value; reference: the ground truth's value (a number) or
    what it is (text); criterion: what counts as agreement, in words (e.g. ">= 0.95",
    "|error| <= one cell = 0.039"); error: |ours - reference| or 1 - score where that is
    meaningful (None otherwise); ok: whether the criterion holds (None: no criterion, the
    number is reported only)."""

    what: str
    ours: Any
    reference: Any
    criterion: str = ""
    error: float | None = None
    ok: bool | None = None


@dataclass
class Outcome:
    """What an entry's ``run`` returns: ``headline`` (our number(s) in one line),
    ``numbers`` (named values), ``checks`` (ground-truth comparisons), ``no_reference`` (why
    a part has no ground truth; None if every part has one), ``figures`` (PNG paths),
    ``settings`` (everything that made the numbers), ``note`` (how to read the numbers
    where they differ from the ground truth, and why)."""

    headline: str
    numbers: dict = field(default_factory=dict)
    checks: list[Check] = field(default_factory=list)
    no_reference: str | None = None
    figures: list[str] = field(default_factory=list)
    settings: dict = field(default_factory=dict)
    note: str = ""


@dataclass(frozen=True)
class Reproduction:
    """A thesis experiment as ``jaxbasin reproduce`` runs it (module docstring).

    key: short name for ``--only`` (a word); figure: the thesis's figures, e.g.
    "Fig. 5.3a/b"; title: what it is; section: the thesis section; claim: the thesis's claim
    (quoted or paraphrased); command: the command that reruns it at full size;
    run(quick, out) -> Outcome; quick: what ``--quick`` changes (empty: nothing); systems:
    the registered problems it exercises (the report names those no entry covers);
    full_only: why ``--quick`` leaves it out (empty: it runs at --quick); opt_in: why only
    ``--only KEY`` runs it (empty: every run does). A left-out entry is named in the
    report's "Not reproduced" list with the reason and its command; naming it in ``only``
    runs it (at full size: it has no quick size). quick_seconds: roughly what it takes at
    ``--quick`` on 2 cores; with several jobs the longest start first, so that no long
    entry starts last (the report keeps the problems' order)."""

    key: str
    figure: str
    title: str
    section: str
    claim: str
    command: str
    run: Callable[[bool, Path], Outcome]
    quick: str = ""
    systems: tuple[str, ...] = ()
    full_only: str = ""
    opt_in: str = ""
    quick_seconds: float = 0.0

    def __post_init__(self):
        if not self.key or " " in self.key or "," in self.key:
            raise ValueError(f"key must be a word without commas, got {self.key!r}")


def replace_fields(entry: Reproduction, **changes) -> Reproduction:
    """A copy of ``entry`` with ``changes`` (e.g. ``full_only="..."``)."""
    import dataclasses

    return dataclasses.replace(entry, **changes)


def _owned_entries() -> list[tuple[str, Reproduction]]:
    """(problem name, entry) of every problem's entries: problems in order
    (``Problem.order``), each one's entries in the order given. ValueError for a key two
    problems use, or for something that is not a ``Reproduction``."""
    from jaxbasin.problems import registry

    by_key: dict[str, Reproduction] = {}
    owner: dict[str, str] = {}
    out = []
    for problem in registry.with_plan("reproduce"):
        for entry in problem.reproductions:
            key = getattr(entry, "key", None)
            if key in by_key and by_key[key] is not entry:
                raise ValueError(f"reproduction key {key!r} of {problem.name} is already the "
                                 f"key of an entry of {owner[key]}: keys must be unique")
            if key in by_key:
                continue  # the same entry declared by two problems: run it once
            registry.add_unique(by_key, key, entry, Reproduction)
            owner[key] = problem.name
            out.append((problem.name, entry))
    return out


def reproduction_systems() -> list[str]:
    """The names of the problems that declare reproduction entries, in order."""
    return list(dict.fromkeys(name for name, _ in _owned_entries()))


def owned_reproductions(systems=None) -> list[tuple[str, Reproduction]]:
    """(problem name, entry) of all entries, or of those of the problems named in
    ``systems`` (in the problems' order whatever the order given). ValueError naming the
    systems that have entries for a name that is not one of them."""
    owned = _owned_entries()
    if systems is None:
        return owned
    systems = [s.strip() for s in systems if s.strip()]
    have = list(dict.fromkeys(name for name, _ in owned))
    if not systems:
        raise ValueError(f"no system given; systems with reproduction entries: "
                         f"{', '.join(have)}")
    for name in systems:
        if name not in have:
            from jaxbasin.problems import registry

            why = "has no reproduction entries (Problem.reproductions is empty)" \
                if name in registry.names() else "is not a registered system"
            raise ValueError(f"{name} {why}; systems with reproduction entries: "
                             f"{', '.join(have)}")
    return [(name, e) for name, e in owned if name in systems]


def reproductions(only=None, systems=None) -> list[Reproduction]:
    """The entries (all, those of the problems named in ``systems``, and of those the ones
    whose keys are in ``only``), in the problems' order, then each problem's. ValueError
    naming the known keys for an unknown one."""
    entries = [e for _, e in owned_reproductions(systems)]
    if only is None:
        return entries
    only = [k.strip() for k in only if k.strip()]
    known = [e.key for e in entries]
    unknown = [k for k in only if k not in known]
    if unknown or not only:
        raise ValueError(f"--only {','.join(only)}: unknown experiment(s) "
                         f"{', '.join(unknown) or '(none given)'}; known: "
                         f"{', '.join(known)}")
    return [e for e in entries if e.key in only]


# ---- checks ------------------------------------------------------------------------------


def at_least(what: str, ours: float, bound: float, reference: Any = 1.0) -> Check:
    """``ours >= bound`` (a score such as IoU or recall; reference: its perfect value)."""
    return Check(what, float(ours), reference, f">= {bound:g}",
                 float(reference) - float(ours) if isinstance(reference, float | int) else None,
                 bool(ours >= bound))


def within(what: str, ours: float | None, reference: float, tolerance: float,
           tolerance_text: str | None = None) -> Check:
    """``|ours - reference| <= tolerance`` (ours None: not found, fails)."""
    text = tolerance_text or f"{tolerance:g}"
    if ours is None or not math.isfinite(float(ours)):
        return Check(what, ours, float(reference), f"|error| <= {text}", None, False)
    err = abs(float(ours) - float(reference))
    return Check(what, float(ours), float(reference), f"|error| <= {text}", err,
                 bool(err <= tolerance))


def basin_checks(label: str, summary: dict, reference: str, recall: float | None = None,
                 iou: float | None = None) -> list[Check]:
    """The comparisons of a ``jaxbasin learn`` summary with its reference basin: IoU,
    precision, recall of the max-Q read-out (criteria where given) and the precision of the
    verified read-out (>= 0.99: every verified point has a witness trajectory, so it must
    lie in the true basin)."""
    checks = [
        at_least(f"{label}: IoU (max_a Q > eps) vs {reference}", summary["iou"], iou)
        if iou is not None else Check(f"{label}: IoU (max_a Q > eps) vs {reference}",
                                      summary["iou"], 1.0, "", 1.0 - summary["iou"]),
        Check(f"{label}: precision (max_a Q > eps)", summary["precision"], 1.0, "",
              1.0 - summary["precision"]),
        at_least(f"{label}: recall (max_a Q > eps)", summary["recall"], recall)
        if recall is not None else Check(f"{label}: recall (max_a Q > eps)",
                                         summary["recall"], 1.0, "", 1.0 - summary["recall"]),
    ]
    ver = summary.get("verified")
    if ver is not None:
        checks.append(at_least(f"{label}: precision of the verified basin (witnessed)",
                               ver["precision"], 0.99))
        checks.append(Check(f"{label}: IoU of the verified basin", ver["iou"], 1.0, "",
                            1.0 - ver["iou"]))
    return checks


def basin_scores(summary: dict) -> str:
    """IoU, precision and recall of a ``jaxbasin learn`` summary in one line (and the
    verified read-out's IoU where it has one)."""
    line = (f"IoU {summary['iou']:.3f}, precision {summary['precision']:.3f}, recall "
            f"{summary['recall']:.3f}")
    if "verified" in summary:
        line += f" (verified IoU {summary['verified']['iou']:.3f})"
    return line


# ---- shared steps ------------------------------------------------------------------------


def learn_run(system: str, out: Path, passive: bool = False, extras: bool = True,
              **options) -> tuple[Any, dict]:
    """What ``jaxbasin learn SYSTEM`` computes and writes (``q.npz``, ``basin.npz``, the
    figures, ``summary.json``; no checkpoint), at the problem's defaults changed by
    ``options`` (grid, batch, horizon, episodes). Returns (Experiment, summary)."""
    from jaxbasin.core.jsonio import write_json
    from jaxbasin.problems import registry
    from jaxbasin.problems.outputs import write_outputs
    from jaxbasin.problems.setup import run_experiment

    problem = registry.get(system, "q")
    Path(out).mkdir(parents=True, exist_ok=True)
    setup = problem.make_setup(passive=passive, **options)
    exp = run_experiment(setup)
    summary = write_outputs(exp, problem, out, extras=extras)
    write_json(Path(out) / "summary.json", summary)
    return exp, summary


def learn_settings(summary: dict) -> dict:
    """A summary without its numbers: the settings that made it."""
    drop = {"seconds", "compile_seconds", "episodes_per_s", "basin_cells", "iou", "precision",
            "recall", "learned_points", "reference_points", "points", "verified",
            "slice_points_in_basin", "interrupted", "figures", "pd_basins", "pd_seconds"}
    return {k: v for k, v in summary.items() if k not in drop}


def learn_numbers(summary: dict) -> dict:
    """The numbers of a ``jaxbasin learn`` summary (episodes, times, basin size, scores)."""
    keys = ("episodes", "seconds", "compile_seconds", "episodes_per_s", "basin_cells", "iou",
            "precision", "recall")
    return {k: summary[k] for k in keys if k in summary} | (
        {"verified": summary["verified"]} if "verified" in summary else {})


def save_png(fig, out: Path, name: str) -> str:
    """``jaxbasin.plots.save_figure`` (imported when first called: the entries' modules are
    imported with the problems, before any figure is drawn); returns the path."""
    from jaxbasin.plots import save_figure

    return save_figure(fig, out, name)


def sweep_run(system: str, quick_grids, quick_per_cell):
    """An entry's ``run(quick, out)`` for ``jaxbasin sweep SYSTEM``: the problem's sweep plan
    (its grids and episodes per cell; ``quick``: ``quick_grids`` at ``quick_per_cell``),
    ``sweep.json``, the figure, the recall on every grid (>= 0.95) and the IoU converging
    (finest above coarsest)."""
    def run(quick: bool, out: Path) -> Outcome:
        from jaxbasin.core.jsonio import write_json
        from jaxbasin.plots import plot_sweep
        from jaxbasin.problems.sweep import sweep, sweep_curves, sweep_problem

        plan = sweep_problem(system).sweep
        grids = quick_grids if quick else plan.grids
        per_cell = quick_per_cell if quick else plan.episodes_per_cell
        rows = sweep(system, grids, per_cell)
        table = {"system": system, "episodes_per_cell": per_cell, "seed": 0,
                 "rows": [r.as_dict() for r in rows]}
        write_json(out / "sweep.json", table)
        fig = save_png(plot_sweep(sweep_curves(rows), system), out, "sweep.png")
        checks = [at_least(f"grid {','.join(map(str, r.grid))}: recall vs the reference",
                           r.recall, 0.95) for r in rows]
        first, last = rows[0], rows[-1]
        checks.append(Check("IoU on the finest grid vs the coarsest (converging)", last.iou,
                            first.iou, "finest > coarsest", None, bool(last.iou > first.iou)))
        return Outcome(
            "IoU " + " → ".join(f"{r.iou:.3f}" for r in rows) + " for "
            + " → ".join(str(r.grid[0]) for r in rows) + " cells on the first axis",
            table, checks, None, [fig],
            {"system": system, "grids": list(grids), "episodes_per_cell": per_cell,
             "seed": 0})
    return run


def bracket_scores(mask, reference) -> dict:
    """Precision, recall and IoU of a basin ``mask`` against ``reference`` (same shape,
    bool), and its point count."""
    from jaxbasin.basins.basin import compare_masks

    c = compare_masks(mask, reference)
    return {"precision": c.precision, "recall": c.recall, "iou": c.iou,
            "points": int(np.sum(mask))}


#: Figures of the thesis's experiments that no entry draws, and why.
NOT_REPRODUCED = (
    ("Fig. 6.8", "the simulated trajectory of three cycles 2→3→1→2: the library has no "
                 "experiment for it yet (the cycle's feasibility is Fig. 6.9's verdict)"),
    ("Fig. 6.6, 6.7, 6.10, 6.11", "schematics, nothing to compute"),
    ("Fig. 5.7a", "a 3-D surface of max_a Q on the slice: the same values are the colours of "
                  "the actuated basin figure (Fig. 5.6b)"),
)


# ---- the runner --------------------------------------------------------------------------


def _json_ready(value):
    if isinstance(value, Check):
        return asdict(value)
    if isinstance(value, dict):
        return {str(k): _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_ready(v) for v in value]
    return value


def run_one(entry: Reproduction, out, quick: bool = False) -> dict:
    """Run one entry into ``out/<key>``; returns its record (plain data): the entry's
    fields, ``status`` ("ok" or "failed", with ``error``), ``seconds`` (wall clock,
    compiling included), ``cpu_seconds`` (CPU time of the process, all threads: on a shared
    machine the wall clock grows with the load, this does not) and the outcome's fields
    (figure paths relative to ``out``)."""
    folder = Path(out) / entry.key
    folder.mkdir(parents=True, exist_ok=True)
    return run_entry(entry, folder, quick)


def run_entry(entry: Reproduction, folder, quick: bool = False) -> dict:
    """``run_one`` with the entry's files in ``folder`` (which becomes ``out/<key>``: the
    figure paths read ``<key>/...``)."""
    folder = Path(folder)
    record = {k: getattr(entry, k) for k in ("key", "figure", "title", "section", "claim",
                                             "command", "quick", "systems")}
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        outcome = entry.run(quick, folder)
        if not outcome.checks and not outcome.no_reference:
            raise ValueError(f"experiment {entry.key!r} returned no comparison with a ground "
                             "truth and no reason why none exists (Outcome.no_reference)")
    except Exception as err:  # one failed experiment must not lose the others' report
        record.update(status="failed", seconds=time.perf_counter() - t0,
                      cpu_seconds=time.process_time() - c0,
                      error=f"{type(err).__name__}: {err}",
                      traceback=traceback.format_exc(limit=8))
        return record
    record.update(status="ok", seconds=time.perf_counter() - t0,
                  cpu_seconds=time.process_time() - c0, **_json_ready(asdict(outcome)))
    record["figures"] = [_figure_path(entry.key, folder, p) for p in record["figures"]]
    return record


def _figure_path(key: str, folder: Path, path) -> str:
    try:
        return f"{key}/{Path(path).resolve().relative_to(folder.resolve()).as_posix()}"
    except ValueError:  # drawn outside the entry's folder
        return str(path)


def reproduce_task(settings: dict, folder) -> dict:
    """One entry as a task (``jaxbasin.cluster.Task``'s ``fn``): the entry
    ``settings["key"]`` at ``settings["quick"]`` with its files in ``folder``; returns its
    record (``run_entry``). The JSON files the entry wrote name ``out/<key>``, not the
    staging folder they were written in."""
    record = run_entry(reproductions([settings["key"]])[0], folder, settings["quick"])
    staging, final = str(folder), str(Path(folder).with_name(settings["key"]))
    for path in Path(folder).rglob("*.json"):
        text = path.read_text()
        if staging in text:
            path.write_text(text.replace(staging, final))
    return record


def planned(only=None, systems=None, quick: bool = False):
    """(the entries a run of these options runs, the entries it leaves out): ``opt_in``
    ones, and ``full_only`` ones at ``quick``, are left out unless ``only`` names them."""
    entries = reproductions(only, systems)
    left_out = [] if only is not None else [e for e in entries
                                            if e.opt_in or (quick and e.full_only)]
    return [e for e in entries if e not in left_out], left_out


def reproduce(out, quick: bool = False, only=None, on_event=None, jobs: int = 1,
              systems=None, backend=None, resume: bool = False) -> dict:
    """Run the entries (all, those of the problems named in ``systems``, and of those the
    keys in ``only``) into ``out``; returns the run's record (plain data, what
    ``reproduce.json`` holds): ``quick``, ``only``, ``systems``, ``jobs``, ``machine``,
    ``seconds`` (wall clock), ``cpu_seconds`` (summed over the experiments' processes),
    ``experiments`` (one ``run_one`` record each, in the problems' order, then each
    problem's), ``uncovered`` (registered systems no entry exercises), ``left_out`` (keys of
    the entries this run leaves out: ``opt_in`` ones, and ``full_only`` ones at ``quick``;
    ``only`` naming them runs them) and ``not_reproduced`` (those entries with their reason
    and command, then ``NOT_REPRODUCED``).

    Each entry is a task (``reproduce_task``, ``jaxbasin.cluster``) with its result folder
    ``out/<key>``, run on ``backend`` (default: ``jobs`` local processes; ``jobs`` > 1
    needs entries declared by problems the workers load too: built-in ones, or problem
    files loaded with ``registry.load_problem_files``), the longest (``quick_seconds``)
    first. ``resume``: the entries that finished ("ok") under ``out`` with the same
    settings are not rerun. ``on_event(kind, i, n, entry, record)`` is called with kind
    "start" and "done" (record None at "start"). Ctrl-C stops the run; the finished
    experiments are kept (``interrupted`` True)."""
    import shutil

    from jaxbasin.cluster.backends import LocalBackend
    from jaxbasin.cluster.tasks import Task, read_record, result_folder, run_tasks
    from jaxbasin.problems.distribute import worker_init
    from jaxbasin.problems.registry import names

    entries, left_out = planned(only, systems, quick)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0, c0 = time.perf_counter(), time.process_time()
    started = time.strftime("%Y-%m-%d %H:%M:%S")
    records, interrupted = {}, False
    if backend is None:
        backend = LocalBackend(jobs if jobs > 1 and len(entries) > 1 else 1)
    pooled = not (isinstance(backend, LocalBackend) and backend.jobs == 1)
    tasks = [Task(e.key, reproduce_task, {"key": e.key, "quick": bool(quick)},
                  cost=e.quick_seconds) for e in entries]
    index = {t.key: i for i, t in enumerate(tasks)}
    if resume:  # a failed experiment is run again
        for t in tasks:
            old = read_record(result_folder(out, t.key))
            if old is not None and old.get("summary", {}).get("status") != "ok":
                shutil.rmtree(result_folder(out, t.key))

    def start(task):
        if on_event:
            on_event("start", index[task.key], len(entries), entries[index[task.key]], None)

    def done(task, record, reused):
        i = index[task.key]
        records[i] = record["summary"] | ({"reused": True} if reused else {})
        if on_event:
            on_event("done", i, len(entries), entries[i], records[i])

    try:
        run_tasks(tasks, out, backend, resume=resume, init=worker_init(), on_start=start,
                  on_done=done)
    except KeyboardInterrupt:
        interrupted = True
    owned = owned_reproductions()
    covered = {s for _, e in owned for s in e.systems} | {name for name, _ in owned}
    ordered = [records[i] for i in sorted(records)]
    parent = time.process_time() - c0
    return {"quick": bool(quick), "only": None if only is None else [e.key for e in entries],
            "systems": None if systems is None else
            list(dict.fromkeys(name for name, _ in owned_reproductions(systems))),
            "jobs": jobs, **({} if isinstance(backend, LocalBackend) else
                             {"scheduler": backend.describe().get("scheduler")}),
            "started": started, "machine": machine(),
            "seconds": time.perf_counter() - t0,
            "cpu_seconds": parent + (sum(r["cpu_seconds"] for r in ordered) if pooled
                                     else 0.0),
            "interrupted": interrupted, "experiments": ordered,
            "uncovered": [n for n in names() if n not in covered],
            "left_out": [e.key for e in left_out],
            "not_reproduced": [list(x) for x in left_out_notes(left_out, quick)]
            + [list(x) for x in NOT_REPRODUCED]}


def left_out_notes(entries, quick: bool) -> list[tuple[str, str]]:
    """(figure, why) of the entries a run leaves out: opt-in ones, and full-size-only ones
    at ``--quick``; each names the command that runs it."""
    notes = []
    for e in entries:
        why = e.opt_in or (e.full_only if quick else "")
        kind = "opt-in, left out of every run unless named" if e.opt_in else \
            "left out at --quick"
        notes.append((f"{e.figure} (`{e.key}`, {e.title})",
                      f"{kind}: {why}. `jaxbasin reproduce --only {e.key}` runs it "
                      f"(the experiment alone: `{e.command}`)"))
    return notes


__all__ = ["NOT_REPRODUCED", "Check", "Outcome", "Reproduction", "at_least", "basin_checks",
           "basin_scores", "bracket_scores", "learn_numbers", "learn_run", "learn_settings",
           "left_out_notes", "owned_reproductions", "planned", "replace_fields", "reproduce",
           "reproduce_task", "reproduction_systems", "reproductions", "run_entry", "run_one",
           "save_png", "sweep_run",
           "within"]
