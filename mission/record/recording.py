"""Reading a flight folder back: its records, its video frames, its events and summary."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

import cv2
import numpy as np

from mission.types import CameraIntrinsics, RopeConstruction
from mission.record.jsonio import read_jsonl
from mission.record.records import CAMERA_FILE, DETECTIONS_FILE, EVENTS_FILE, FlightEvent, FlightFolderError, FlightSummary, MISSION_FILE, SUMMARY_FILE, TELEMETRY_FILE, VIDEO_FILE, _record_problem


JPEG_SOI = b"\xff\xd8"
JPEG_EOI = b"\xff\xd9"
VIDEO_CHUNK_BYTES = 1 << 20


def iter_jpegs(path: Path) -> Iterator[bytes]:
    """Each complete JPEG of an MJPEG stream, split on SOI/EOI markers; a cut-off last one is dropped."""
    buffer, pos = b"", 0
    with open(path, "rb") as video:
        while chunk := video.read(VIDEO_CHUNK_BYTES):
            buffer, pos = buffer[pos:] + chunk, 0
            while True:
                start = buffer.find(JPEG_SOI, pos)
                if start < 0:
                    pos = max(pos, len(buffer) - 1)  # keep a last 0xFF that may begin the next SOI
                    break
                end = buffer.find(JPEG_EOI, start + 2)
                if end < 0:
                    pos = start
                    break
                yield buffer[start:end + 2]
                pos = end + 2


def _read_json(path: Path, folder: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise FlightFolderError(f"{folder}: {path.name} is damaged: {exc}") from exc


def _camera_from_dict(raw: Any, folder: Path) -> CameraIntrinsics:
    try:
        return CameraIntrinsics(int(raw["width"]), int(raw["height"]), float(raw["fx"]), float(raw["fy"]), float(raw["cx"]), float(raw["cy"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise FlightFolderError(f"{folder}: {CAMERA_FILE} lacks width/height/fx/fy/cx/cy: {exc}") from exc


def _check_records(records: list[dict[str, Any]], folder: Path) -> None:
    for number, record in enumerate(records, start=1):
        problem = _record_problem(record)
        if problem:
            raise FlightFolderError(f"{folder}: {DETECTIONS_FILE} record {number} {problem}")


def _read_mission_text(folder: Path) -> str:
    try:
        return (folder / MISSION_FILE).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise FlightFolderError(f"{folder}: {MISSION_FILE} cannot be read: {exc}") from exc


def _summary_from_dict(raw: Any, folder: Path) -> FlightSummary:
    """``flight.json`` read back; ``rope_construction`` may be absent (a folder written before it was kept)."""
    try:
        required = {f.name: raw[f.name] for f in dataclasses.fields(FlightSummary) if f.name != "rope_construction"}
        construction = raw.get("rope_construction")
        return FlightSummary(**required, rope_construction=None if construction is None else RopeConstruction(**construction))
    except (KeyError, TypeError, AttributeError) as exc:
        raise FlightFolderError(f"{folder}: {SUMMARY_FILE} lacks a field or has a malformed one: {exc}") from exc


@dataclass(frozen=True)
class FlightRecording:
    """One flight folder read back: the mission as flown, the camera, the per-frame records and the summary."""

    flight_dir: Path
    mission_text: str
    camera: CameraIntrinsics | None  # None when no frame was recorded
    records: list[dict[str, Any]]  # detections.jsonl, complete lines only
    summary: FlightSummary | None  # None when the flight was killed before finish()

    @classmethod
    def open(cls, flight_dir: Path) -> "FlightRecording":
        """Read a flight folder; raises FlightFolderError with one line naming the folder and the problem."""
        folder = Path(flight_dir)
        if not folder.exists():
            raise FlightFolderError(f"{folder}: no such flight folder")
        if not folder.is_dir():
            raise FlightFolderError(f"{folder}: not a flight folder (not a directory)")
        for required in (MISSION_FILE, DETECTIONS_FILE):
            if not (folder / required).is_file():
                raise FlightFolderError(f"{folder}: not a flight folder (no {required})")
        records = read_jsonl(folder / DETECTIONS_FILE)
        _check_records(records, folder)
        camera_path = folder / CAMERA_FILE
        camera = _camera_from_dict(_read_json(camera_path, folder), folder) if camera_path.is_file() else None
        if records and camera is None:
            raise FlightFolderError(f"{folder}: {len(records)} frames recorded but no {CAMERA_FILE}")
        if records and not (folder / VIDEO_FILE).is_file():
            raise FlightFolderError(f"{folder}: {len(records)} frames recorded but no {VIDEO_FILE}")
        summary_path = folder / SUMMARY_FILE
        summary = _summary_from_dict(_read_json(summary_path, folder), folder) if summary_path.is_file() else None
        return cls(folder, _read_mission_text(folder), camera, records, summary)

    def frames(self, decode: Callable[[dict[str, Any]], bool] = lambda record: True) -> Iterator[tuple[dict[str, Any], np.ndarray | None]]:
        """(record, BGR image) per recorded frame, decoded lazily; frames whose JPEG is missing or damaged are skipped.

        Frames whose record ``decode`` refuses come with None for the image, without the cost of decoding.
        """
        video_path = self.flight_dir / VIDEO_FILE
        if not video_path.is_file():
            return
        by_index = {record["video_index"]: record for record in self.records}
        for index, jpeg in enumerate(iter_jpegs(video_path)):
            record = by_index.get(index)
            if record is None:
                continue
            if not decode(record):
                yield record, None
                continue
            image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
            if image is not None:
                yield record, image

    def events(self) -> list[FlightEvent]:
        """The flight's events, in the order they were recorded."""
        path = self.flight_dir / EVENTS_FILE
        try:
            return [FlightEvent(float(row["t_s"]), str(row["what"])) for row in read_jsonl(path)]
        except (KeyError, TypeError, ValueError) as exc:
            raise FlightFolderError(f"{path}: an event lacks its time or text: {exc!r}") from exc

    def telemetry(self) -> list[dict[str, Any]]:
        """The telemetry rows, one per tick."""
        return read_jsonl(self.flight_dir / TELEMETRY_FILE)
