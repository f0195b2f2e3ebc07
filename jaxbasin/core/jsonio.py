"""JSON I/O for summaries, settings and checkpoints: NumPy and JAX values made plain,
written atomically, read with errors that name the file."""

from __future__ import annotations

import json
import math
from pathlib import Path


def json_safe(obj):
    """``obj`` with NaN and infinities replaced by None and NumPy values by Python ones, so
    that ``json.dumps(..., allow_nan=False)`` accepts it (strict JSON)."""
    import numpy as np

    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, np.generic):
        return json_safe(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if obj is None or isinstance(obj, bool | int | str):
        return obj
    return str(obj)


def dumps(obj, indent: int | None = 2) -> str:
    """Strict JSON of ``obj`` (see ``json_safe``)."""
    return json.dumps(json_safe(obj), indent=indent, allow_nan=False)


def write_json(path, obj) -> None:
    """Write ``obj`` as strict JSON to ``path`` atomically (a temporary file, then rename)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(dumps(obj))
    tmp.replace(path)


def read_json(path, what: str):
    """The JSON in ``path``; ValueError naming the file if it is missing or not JSON."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ValueError(f"{what} {path} is missing") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ValueError(f"cannot read {what} {path}: {err}") from None
    try:
        return json.loads(text)
    except ValueError as err:
        raise ValueError(f"{what} {path} is not valid JSON ({err})") from None
