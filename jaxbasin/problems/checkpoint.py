"""Checkpoints of ``jaxbasin learn``: written after every chunk, never discarded silently.

A run folder holds ``checkpoint.npz`` (``LearnState.to_arrays``: the tables, the slots
in flight and the learning curve so far; about the table's size) and ``checkpoint.json``
(the settings and seed that made it, episodes done and of the run, learning seconds so far).
Both are written to a temporary file and renamed, so an interrupt leaves the previous pair.
Reading either fails with a ``ValueError`` naming the file, and leaves the files as they are.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from jaxbasin.core.jsonio import read_json, write_json

NPZ, META = "checkpoint.npz", "checkpoint.json"


def has_checkpoint(out) -> bool:
    """Whether folder ``out`` holds a checkpoint (either file)."""
    out = Path(out)
    return (out / NPZ).exists() or (out / META).exists()


def refuse_overwrite(out) -> None:
    """The error for a run without --resume into a folder holding a checkpoint."""
    out = Path(out)
    done = ""
    try:
        meta = read_json(out / META, "checkpoint")
        done = (f" of {int(meta['episodes_done']):,} of {int(meta['episodes']):,} episodes"
                if "episodes" in meta else f" of {int(meta['episodes_done']):,} episodes")
    except (ValueError, KeyError, TypeError):
        pass
    raise ValueError(f"{out} holds a checkpoint{done} ({NPZ}, {META}); --resume continues "
                     "it (with a larger --episodes it extends it), --force deletes it and "
                     "starts afresh, or give another --out")


def discard(out) -> None:
    """Delete the checkpoint in ``out`` (``--force``)."""
    for name in (NPZ, META):
        (Path(out) / name).unlink(missing_ok=True)


def save(out, settings: dict, seed: int, state, done: int, episodes: int,
         seconds_total: float | None) -> None:
    """Write the checkpoint of a run: ``state`` (a ``jaxbasin.learn.LearnState``) after
    ``done`` of ``episodes`` episodes and ``seconds_total`` seconds of learning (all runs of
    it)."""
    out = Path(out)
    tmp = out / "checkpoint.tmp.npz"
    np.savez(tmp, **state.to_arrays())
    tmp.replace(out / NPZ)
    write_json(out / META, {"settings": settings, "seed": seed, "episodes_done": done,
                            "episodes": episodes, "seconds_total": seconds_total})


def settings_differences(then, now, prefix: str = "") -> list[str]:
    """Where two settings dicts differ, as 'key: X in the checkpoint, Y now' lines."""
    if isinstance(then, dict) and isinstance(now, dict):
        diffs = []
        for k in list(then) + [k for k in now if k not in then]:
            name = f"{prefix}.{k}" if prefix else str(k)
            if k not in now:
                diffs.append(f"{name}: {then[k]!r} in the checkpoint, absent now")
            elif k not in then:
                diffs.append(f"{name}: absent in the checkpoint, {now[k]!r} now")
            else:
                diffs.extend(settings_differences(then[k], now[k], name))
        return diffs
    if then != now:
        show = [v if not isinstance(v, list) or len(v) <= 6 else f"{len(v)} values"
                for v in (then, now)]
        return [f"{prefix}: {show[0]!r} in the checkpoint, {show[1]!r} now"]
    return []


def read_meta(out) -> dict:
    """``checkpoint.json`` of ``out``, checked (ValueError naming the file)."""
    out = Path(out)
    path = out / META
    if not (out / NPZ).exists():
        raise ValueError(f"--resume: {out / NPZ} is missing (nothing to continue; run "
                         "without --resume, with --force if a checkpoint.json is left)")
    if not path.exists():
        raise ValueError(f"--resume: {path} is missing, so the settings of {out / NPZ} "
                         "cannot be checked; --force starts afresh (deleting it)")
    meta = read_json(path, "checkpoint")
    ok = (isinstance(meta, dict) and isinstance(meta.get("settings"), dict)
          and isinstance(meta.get("seed"), int) and isinstance(meta.get("episodes_done"), int))
    if not ok:
        raise ValueError(f"--resume: {path} lacks settings, seed or episodes_done; it is "
                         "not a jaxbasin checkpoint (--force starts afresh)")
    return meta


def check_meta(out, meta: dict, settings: dict, seed: int) -> None:
    """Refuse to resume with other settings or seed, saying which differ."""
    strip = {k: v for k, v in settings.items() if k != "episodes"}
    then = {k: v for k, v in meta["settings"].items() if k != "episodes"}
    from jaxbasin.core.jsonio import json_safe

    diffs = settings_differences(then, json_safe(strip))
    if meta["seed"] != seed:
        diffs.insert(0, f"--seed: {meta['seed']} in the checkpoint, {seed} now")
    if diffs:
        more = f" (and {len(diffs) - 3} more)" if len(diffs) > 3 else ""
        raise ValueError(f"--resume: the checkpoint in {out} was made with other settings: "
                         f"{'; '.join(diffs[:3])}{more}; use the same options, --force to "
                         "start afresh, or another --out")


def load_state(out, meta: dict, task, expected_q: tuple, batch: int):
    """The ``LearnState`` in ``checkpoint.npz`` (ValueError naming the file if it cannot be
    read or does not fit the task: its state layout, tables ``expected_q``, ``batch``
    slots)."""
    from jaxbasin.learn.resume import LearnState

    path = Path(out) / NPZ
    hint = "it is left as it is; --force deletes it and starts afresh"
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        state = LearnState.from_arrays(arrays, task)
    except KeyError as err:
        raise ValueError(f"{path} lacks the array {err}: not a jaxbasin checkpoint; "
                         f"{hint}") from None
    except Exception as err:  # truncated, empty or corrupted: zipfile, zlib, EOF, OS errors
        size = path.stat().st_size if path.exists() else 0
        raise ValueError(f"cannot read {path} ({size:,} bytes: {type(err).__name__}: "
                         f"{err}); {hint}") from None
    if tuple(state.q.shape) != tuple(expected_q):
        raise ValueError(f"{path} holds tables of shape {tuple(state.q.shape)}, the task "
                         f"needs {tuple(expected_q)}; {hint}")
    if np.shape(state.slots.episode) != (batch,):
        raise ValueError(f"{path} holds {np.size(state.slots.episode)} slots, the run has "
                         f"batch {batch}; {hint}")
    if not np.all(np.isfinite(state.q)):
        raise ValueError(f"{path} holds non-finite table values; {hint}")
    done = int(np.asarray(state.slots.finished))
    if done != meta["episodes_done"] and math.isfinite(done):
        # The .npz is renamed before the .json is written: a crash between leaves the newer
        # tables with the older count, which is harmless (the .npz is the truth).
        meta["episodes_done"] = done
    return state


__all__ = ["check_meta", "discard", "has_checkpoint", "load_state", "read_meta",
           "refuse_overwrite", "save", "settings_differences"]
