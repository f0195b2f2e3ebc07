"""Checks the command line makes before it computes anything: option values, sizes against
the machine's memory and the engine's int32 indexing, output folders, strict JSON.

Every check raises ``ValueError`` with one line naming the option, the value and what is
allowed; ``jaxbasin.cli.main.main`` prints it as ``jaxbasin: error: ...`` and exits with status 2.
Warnings (``warn``) are one line on stderr and never stop a run.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

#: Seeds are integers in [0, 2^63) (``jaxbasin.learn.rng.seed_key`` uses all 63 bits).
SEED_LIMIT = 1 << 63
#: The engine indexes tables by int32 flat indices s·A + a and numbers episodes in int32.
INT32_MAX = (1 << 31) - 1
#: Decisions per episode: stream indices 2·horizon + i are uint32 (``jaxbasin.learn.rng``).
HORIZON_LIMIT = 1 << 30
#: Learning keeps about this many table-sized float32 arrays alive at once: the tables, the
#: next chunk's tables (not donated, so an interrupt keeps the last chunk's), the scatter
#: rule's count array and the host copy written to the checkpoint. Measured: the peak RSS of
#: ``learn compass-walker`` grew by 570 MiB (3.0 tables) from the thesis grid (13 MB table)
#: to --grid 48,48,34,34 (202 MB); the 96-cell sweep grid's 3.3 GB table needed 13 GB.
TABLE_COPIES = 4
#: Bytes per episode slot while learning (states, ids, returns, the vmapped step's
#: temporaries): peak RSS grew by 300 bytes per slot from batch 65536 to 2^20 on the compass
#: walker (567 to 858 MiB); three times that, to be safe.
SLOT_BYTES = 1024
#: Warn when a run has fewer rounds (episodes / batch) than this: the slots of a round start
#: from the tables as they were, so with few rounds rewards travel back few cells. Measured
#: (IoU against the reference): passive walker, 10^4 episodes: 0.20 / 0.21 at 39 / 16 rounds,
#: 0.00 (an empty basin) at 8, 4, 1; cubic, 4·10^5: 0.97-0.98 at 98, 10, 4 rounds, 0.18 at
#: 1; actuated walker, 5·10^6: 0.66 at 76 and 19 rounds.
MIN_ROUNDS = 16


def warn(message: str) -> None:
    """One warning line on stderr."""
    print(f"jaxbasin: warning: {message}", file=sys.stderr, flush=True)


# ---- argparse types: the error names the option (argparse adds it) and what is allowed ----

def _int(text: str, allowed: str = "an integer") -> int:
    try:
        return int(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"must be {allowed}, got {text!r}") from None


def positive_int(text: str) -> int:
    """An integer >= 1 (``type=`` of an argparse option)."""
    v = _int(text, "a positive integer")
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return v


def nonnegative_int(text: str) -> int:
    """An integer >= 0."""
    v = _int(text, "an integer >= 0")
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}")
    return v


def seed_int(text: str) -> int:
    """A seed: an integer in [0, 2^63)."""
    v = _int(text, "an integer in [0, 2^63)")
    if not 0 <= v < SEED_LIMIT:
        raise argparse.ArgumentTypeError(f"must be an integer in [0, 2^63), got {text!r}")
    return v


def horizon_int(text: str) -> int:
    """Decisions per episode: an integer in [1, 2^30)."""
    v = positive_int(text)
    if v >= HORIZON_LIMIT:
        raise argparse.ArgumentTypeError(f"must be an integer in [1, 2^30), got {text!r}")
    return v


def finite_float(text: str) -> float:
    """A finite number (no nan, no inf)."""
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return v


def positive_float(text: str) -> float:
    """A finite number > 0."""
    v = finite_float(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return v


def check_seed(seed, option: str = "--seed") -> int:
    """``seed`` as an int in [0, 2^63), else ValueError naming ``option``."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < SEED_LIMIT:
        raise ValueError(f"{option} must be an integer in [0, 2^63), got {seed!r}")
    return seed


# ---- sizes -------------------------------------------------------------------------------

def available_memory() -> int | None:
    """Bytes the machine can give this process now: ``MemAvailable`` of /proc/meminfo, else
    the physical memory (sysconf), else None (then only the int32 limits are checked)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def format_bytes(n: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{int(n)} bytes"


def fitting_counts(counts, factor: float) -> tuple[int, ...]:
    """``counts`` scaled so that their product shrinks by about ``factor`` (< 1), keeping
    their proportions (each at least 1)."""
    scale = factor ** (1.0 / len(counts))
    return tuple(max(1, int(c * scale)) for c in counts)


def learn_footprint(problem, counts, passive: bool) -> dict:
    """Sizes of ``jaxbasin learn`` of ``problem`` on a grid with ``counts`` cells per axis,
    computed without building anything (``Problem.footprint``): tables (n_tables, cells,
    actions) and the read-out points (the slice the basin is read on and the reference
    computed there). Kept equal to the problems' setups by tests/test_cli_errors.py."""
    n_tables, n_actions, points, point_bytes = problem.footprint(counts, passive)
    cells = math.prod(counts)
    return {"n_tables": n_tables, "cells": cells, "actions": n_actions,
            "entries": cells * n_actions, "table_bytes": 4 * n_tables * cells * n_actions,
            "readout_points": points, "readout_bytes": points * point_bytes}


def check_learn_size(option: str, text: str, counts, footprint: dict, batch: int,
                     what: str = "grid", batch_text: str | None = None) -> None:
    """Refuse a table the engine cannot index (int32) or the machine cannot hold, blaming the
    option that drives the size.

    ``counts`` are the grid's cells per axis, ``text`` the grid option's value as typed;
    ``batch`` the episode slots and ``batch_text`` the ``--batch`` value as typed (None: the
    problem's default). When the slots (``SLOT_BYTES`` each) need more than the tables and
    the read-out together, the message names ``--batch`` and the batch that fits; otherwise
    it names ``option`` and the grid that fits."""
    entries = footprint["entries"]
    if footprint["cells"] > INT32_MAX or entries > INT32_MAX:
        fit = fitting_counts(counts, INT32_MAX / entries)
        raise ValueError(
            f"{option} {text}: {footprint['cells']:,} cells x {footprint['actions']} actions "
            f"= {entries:,} table entries, more than the engine's int32 indices allow "
            f"({INT32_MAX:,}); a {what} of about {','.join(map(str, fit))} fits")
    grid_bytes = TABLE_COPIES * footprint["table_bytes"] + footprint["readout_bytes"]
    slot_bytes = SLOT_BYTES * batch
    need = grid_bytes + slot_bytes
    have = available_memory()
    if have is None or need <= have:
        return
    if slot_bytes > grid_bytes:
        shown = f"--batch {batch_text}" if batch_text is not None else \
            f"the default batch {batch:,}"
        fit_batch = (have - grid_bytes) // SLOT_BYTES
        fits = (f"a --batch of about {fit_batch:,} fits" if fit_batch >= 1 else
                f"no batch fits next to the {what}'s {format_bytes(grid_bytes)}")
        raise ValueError(
            f"{shown}: {batch:,} episode slots need about {format_bytes(slot_bytes)} "
            f"({SLOT_BYTES} bytes each) and learning about {format_bytes(need)} in all, but "
            f"this machine has {format_bytes(have)} available; {fits}")
    budget = max(have - slot_bytes - footprint["readout_bytes"], 1)
    fit = fitting_counts(counts, budget / (TABLE_COPIES * footprint["table_bytes"]))
    raise ValueError(
        f"{option} {text}: the table alone is {format_bytes(footprint['table_bytes'])} "
        f"and learning needs about {format_bytes(need)}, but this machine has "
        f"{format_bytes(have)} available; a {what} of about "
        f"{','.join(map(str, fit))} fits")


def check_bytes(option: str, text: str, need: int, what: str, fits: str) -> None:
    """Refuse ``need`` bytes (for ``what``) above the available memory; ``fits`` says what
    would fit."""
    have = available_memory()
    if have is not None and need > have:
        raise ValueError(f"{option} {text}: {what} needs about {format_bytes(need)}, but "
                         f"this machine has {format_bytes(have)} available; {fits}")


# ---- files -------------------------------------------------------------------------------

def prepare_out(path, option: str = "--out") -> Path:
    """Create the output folder ``path`` (and its parents); ValueError naming ``option`` if
    it is a file, lies under a file, or cannot be created or written."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{option} {str(path)!r} is a file, not a folder; give a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        reason = err.strerror or str(err)
        if isinstance(err, FileExistsError | NotADirectoryError):
            reason = "a part of the path is a file"
        raise ValueError(f"{option} {str(path)!r}: cannot create the folder ({reason})") \
            from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise ValueError(f"{option} {str(path)!r}: the folder is not writable")
    return out


__all__ = ["available_memory", "check_learn_size", "check_seed", "finite_float",
           "learn_footprint", "positive_int", "prepare_out", "seed_int", "warn"]


def check_time_span(dt: float, t_final: float, dt_range, t_final_range, max_steps: int) -> None:
    """``--dt`` and ``--t-final`` of a simulation: each finite and in its ``(low, high]``
    range, ``dt <= t_final``, at most ``max_steps`` steps; ValueError naming the option."""
    for name, value, (low, high) in (("--dt", dt, dt_range),
                                     ("--t-final", t_final, t_final_range)):
        if not math.isfinite(value) or not low < value <= high:
            raise ValueError(f"{name} must be in ({low:g}, {high:g}], got {value!r}")
    if dt > t_final:
        raise ValueError(f"--dt {dt:g} must not exceed --t-final {t_final:g}")
    if t_final / dt > max_steps:
        raise ValueError(f"--t-final / --dt = {t_final / dt:.3g} steps; at most "
                         f"{max_steps:,} (raise --dt or lower --t-final)")
