"""The results file of a campaign: one JSON line per finished flight, appended as it finishes.

A killed campaign keeps every line it wrote (each is flushed and synced), so ``--resume`` flies only the
seeds the file lacks, and the campaign's table is computed from the file, not from memory. Every line
names the mission text it flew (a digest), so a file is never resumed with another mission.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path
from typing import IO, Any

from mission.sim.campaign import FlightScore

SCORE_FIELDS = tuple(field.name for field in dataclasses.fields(FlightScore))
OPTIONAL_FIELDS = {field.name for field in dataclasses.fields(FlightScore) if field.default is not dataclasses.MISSING}
"""Fields a results file of an older version may lack (their defaults stand in)."""


class ResultsError(Exception):
    """The results file cannot be used for this campaign (damaged, or another mission's)."""


def mission_digest(mission_text: str) -> str:
    """A short digest of the mission file's text: which mission a result line belongs to."""
    return hashlib.sha256(mission_text.encode("utf-8")).hexdigest()[:16]


def score_line(score: FlightScore, digest: str) -> str:
    """One line of the results file."""
    return json.dumps({"mission_digest": digest, **dataclasses.asdict(score)}, allow_nan=False) + "\n"


def read_scores(path: Path, digest: str) -> dict[int, FlightScore]:
    """The scores in a results file by seed (a later line for a seed wins); a half-written last line is
    skipped; a line of another mission or a damaged one is a ResultsError naming the line."""
    if not path.exists():
        return {}
    scores: dict[int, FlightScore] = {}
    lines = path.read_text(encoding="utf-8").split("\n")
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            entry = json.loads(line)
            score = FlightScore(**{name: entry[name] for name in SCORE_FIELDS if name in entry or name not in OPTIONAL_FIELDS})
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            if number == len(lines):  # no newline after it: cut off by a kill
                break
            raise ResultsError(f"{path}:{number}: not a campaign result: {exc}") from exc
        if entry.get("mission_digest") != digest:
            raise ResultsError(f"{path}:{number}: a result of another mission file (digest {entry.get('mission_digest')}, "
                               f"this one is {digest}); give the campaign another --out")
        scores[score.seed] = score
    return scores


def _drop_cut_off_line(path: Path) -> None:
    """Remove a half-written last line that a killed campaign left (it never was a result)."""
    if not path.exists():
        return
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as raw:
            raw.truncate(data.rfind(b"\n") + 1)


class ResultsWriter:
    """Appends score lines to the results file, each flushed and synced before the next flight is counted."""

    def __init__(self, path: Path, digest: str) -> None:
        self.path = path
        self.digest = digest
        path.parent.mkdir(parents=True, exist_ok=True)
        _drop_cut_off_line(path)
        self._handle: IO[str] = open(path, "a", encoding="utf-8", newline="\n")

    def add(self, score: FlightScore) -> None:
        """Append one finished flight."""
        self._handle.write(score_line(score, self.digest))
        self._handle.flush()
        os.fsync(self._handle.fileno())

    def close(self) -> None:
        self._handle.close()

    def __enter__(self) -> "ResultsWriter":
        return self

    def __exit__(self, *_exc: Any) -> None:
        self.close()
