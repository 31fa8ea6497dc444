"""Crash-safe JSON writing and reading for the flight folder: strict JSON, atomic files, JSON lines."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from mission.record.records import FlightFolderError



def json_safe(value: Any) -> Any:
    """``value`` with dataclasses, tuples and numpy values made plain, and non-finite floats made None."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return json_safe(dataclasses.asdict(value))
    if isinstance(value, dict):
        return {str(key): json_safe(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(item) for item in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, np.generic):
        return json_safe(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def json_text(value: Any, indent: int | None = None) -> str:
    """Strict JSON (no NaN) of ``value`` after ``json_safe``; anything else unknown is written as its str().

    Plain values are dumped directly (the common case, once per tick); only a value that needs it
    goes through ``json_safe``.
    """
    try:
        return json.dumps(value, indent=indent, allow_nan=False, ensure_ascii=False)
    except (TypeError, ValueError):
        return json.dumps(json_safe(value), indent=indent, allow_nan=False, ensure_ascii=False, default=str)


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write ``path`` so that readers see the old file or the whole new one, never a part (temp + os.replace)."""
    raw = data.encode("utf-8") if isinstance(data, str) else data
    handle, temp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(handle, "wb") as temp:
            temp.write(raw)
            temp.flush()
            os.fsync(temp.fileno())
        os.replace(temp_name, path)
    except BaseException:
        Path(temp_name).unlink(missing_ok=True)
        raise


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """The records of a JSON-lines file, skipping a half-written last line; other damage is a FlightFolderError."""
    if not path.exists():
        return []
    text = path.read_text(encoding="utf-8", errors="replace")
    lines = text.split("\n")
    records = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError as exc:
            if number == len(lines):  # the last line, with no newline after it: cut off by a kill
                break
            raise FlightFolderError(f"{path}:{number}: damaged line: {exc.msg}") from exc
    return records
