"""The flight folder: written while flying so a crash or kill loses at most the last second, read back after.

Layout (one folder per flight, never overwritten)::

    mission.yaml       the mission file as flown
    camera.json        {width, height, fx, fy, cx, cy} of the first frame
    video.mjpg         every recorded frame: a plain MJPEG stream (concatenated JPEGs)
    detections.jsonl   one line per recorded frame (see ``FlightRecorder.record_frame``)
    telemetry.jsonl    one line per tick: every Telemetry field plus what the executive adds
    tree.jsonl         one line per change of the tree's statuses
    events.jsonl       one line per event: {"t_s", "what"}
    flight.json        the FlightSummary, written once at the end (absent if the flight was killed)
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Callable, Iterator

import cv2
import numpy as np

from mission.types import CameraIntrinsics, Frame, PerceptionResult, RopeDetection, Telemetry

MISSION_FILE = "mission.yaml"
CAMERA_FILE = "camera.json"
VIDEO_FILE = "video.mjpg"
DETECTIONS_FILE = "detections.jsonl"
TELEMETRY_FILE = "telemetry.jsonl"
TREE_FILE = "tree.jsonl"
EVENTS_FILE = "events.jsonl"
SUMMARY_FILE = "flight.json"

JPEG_QUALITY = 90
SYNC_INTERVAL_S = 1.0  # wall time between fsyncs: durability is about real seconds, not simulated ones
JPEG_SOI = b"\xff\xd8"
JPEG_EOI = b"\xff\xd9"
VIDEO_CHUNK_BYTES = 1 << 20


class FlightFolderError(Exception):
    """A flight folder that cannot be read: missing, not a folder, or damaged beyond a half-written end."""


@dataclass(frozen=True)
class FlightEvent:
    """Something worth telling the technician, at a flight time in seconds."""

    t_s: float
    what: str


@dataclass(frozen=True)
class FlightSummary:
    """How a flight ended: what ``flight.json`` holds and the report's header repeats."""

    mission: str
    outcome: str  # "complete" | "incomplete" | "unsafe"
    landed: bool
    flight_time_s: float
    battery_at_landing_pct: float
    landing_reason: str
    max_height_m: float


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


def camera_dict(intrinsics: CameraIntrinsics) -> dict[str, float]:
    """The ``camera.json`` form of ``intrinsics``."""
    return {
        "width": intrinsics.width_px,
        "height": intrinsics.height_px,
        "fx": intrinsics.fx_px,
        "fy": intrinsics.fy_px,
        "cx": intrinsics.cx_px,
        "cy": intrinsics.cy_px,
    }


def detection_dict(detection: RopeDetection) -> dict[str, Any]:
    """One entry of a ``detections.jsonl`` record's ``detections`` list."""
    return {
        "index": detection.index,
        "center_x_px": detection.center_x_px,
        "left_px": detection.left_px,
        "right_px": detection.right_px,
        "score": detection.score,
        "box_px": list(detection.box_px),
        "position_class": detection.position_class,
    }


def detection_from_dict(entry: dict[str, Any]) -> RopeDetection:
    """The RopeDetection a ``detections.jsonl`` entry was made from."""
    return RopeDetection(
        center_x_px=float(entry["center_x_px"]),
        left_px=float(entry["left_px"]),
        right_px=float(entry["right_px"]),
        score=float(entry["score"]),
        box_px=tuple(int(v) for v in entry["box_px"]),  # type: ignore[arg-type]
        index=entry.get("index"),
        position_class=entry.get("position_class"),
    )


class FlightRecorder:
    """Appends one flight to its own folder while flying, flushing every write and syncing about once a second."""

    def __init__(self, flight_dir: Path, mission_text: str) -> None:
        self.flight_dir = Path(flight_dir)
        if self.flight_dir.exists() and (not self.flight_dir.is_dir() or any(self.flight_dir.iterdir())):
            raise FileExistsError(f"{self.flight_dir}: flight folder already exists and is not empty; a flight is never overwritten")
        self.flight_dir.mkdir(parents=True, exist_ok=True)
        write_atomic(self.flight_dir / MISSION_FILE, mission_text)
        self._video: IO[bytes] = open(self.flight_dir / VIDEO_FILE, "xb")
        self._lines: dict[str, IO[str]] = {
            name: open(self.flight_dir / name, "x", encoding="utf-8", newline="\n")
            for name in (DETECTIONS_FILE, TELEMETRY_FILE, TREE_FILE, EVENTS_FILE)
        }
        self._frames_written = 0
        self._camera_written = False
        self._last_sync_s = time.monotonic()

    def record_frame(self, frame: Frame, telemetry: Telemetry, perception: PerceptionResult) -> None:
        """Append the frame to the video and its perception to ``detections.jsonl`` (the JPEG first)."""
        if not self._camera_written:
            write_atomic(self.flight_dir / CAMERA_FILE, json_text(camera_dict(frame.intrinsics), indent=2))
            self._camera_written = True
        self._video.write(frame.jpeg if frame.jpeg is not None else self._encode_jpeg(frame))
        self._video.flush()
        tracked = perception.tracked
        self._append(DETECTIONS_FILE, {
            "seq": frame.seq,
            "t_s": frame.time_s,
            "video_index": self._frames_written,
            "height_m": telemetry.height_m,
            "yaw_rad": telemetry.yaw_rad,
            "battery_pct": telemetry.battery_fraction * 100.0,
            "distance_cm": perception.distance_cm,
            "detections": [detection_dict(d) for d in perception.detections],
            "tracked": tracked.index if tracked is not None else None,
        })
        self._frames_written += 1

    @staticmethod
    def _encode_jpeg(frame: Frame) -> bytes:
        ok, jpeg = cv2.imencode(".jpg", frame.image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if not ok:
            raise ValueError(f"frame {frame.seq}: the image could not be encoded as JPEG")
        return jpeg.tobytes()

    def record_tick(self, telemetry: Telemetry, extra: dict[str, Any]) -> None:
        """Append one control tick: every Telemetry field plus ``extra`` (e.g. the command sent)."""
        self._append(TELEMETRY_FILE, {**dataclasses.asdict(telemetry), **extra})

    def record_tree(self, t_s: float, statuses: dict[str, str], tree_text: str) -> None:
        """Append a change of the tree: each behaviour's status and the rendered tree."""
        self._append(TREE_FILE, {"t_s": t_s, "statuses": statuses, "tree": tree_text})

    def record_event(self, t_s: float, what: str) -> None:
        """Append an event for the report (failsafe fired, rope lost, plugin trouble ...)."""
        self._append(EVENTS_FILE, {"t_s": t_s, "what": what})

    def finish(self, summary: FlightSummary) -> None:
        """Write ``flight.json`` atomically: its presence means the flight ended under control."""
        self._sync_all()
        write_atomic(self.flight_dir / SUMMARY_FILE, json_text(summary, indent=2))

    def close(self) -> None:
        """Sync and close every file; safe to call twice."""
        if self._video.closed:
            return
        self._sync_all()
        self._video.close()
        for handle in self._lines.values():
            handle.close()

    def __enter__(self) -> "FlightRecorder":
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def _append(self, name: str, record: dict[str, Any]) -> None:
        handle = self._lines[name]
        handle.write(json_text(record) + "\n")
        handle.flush()
        if time.monotonic() - self._last_sync_s >= SYNC_INTERVAL_S:
            self._sync_all()

    def _sync_all(self) -> None:
        for handle in (self._video, *self._lines.values()):
            if not handle.closed:
                handle.flush()
                os.fsync(handle.fileno())
        self._last_sync_s = time.monotonic()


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


FRAME_RECORD_KEYS = ("seq", "t_s", "video_index", "height_m", "distance_cm", "detections")


FRAME_RECORD_TYPES = {"seq": "whole", "t_s": "number", "video_index": "whole", "height_m": "number?", "distance_cm": "number?", "tracked": "whole?"}
DETECTION_TYPES = {"center_x_px": "number", "left_px": "number", "right_px": "number", "score": "number", "index": "whole?"}


def _type_problem(value: Any, kind: str) -> str | None:
    """Why ``value`` is not of ``kind`` ("number", "whole", with "?" also null), or None when it is."""
    if value is None and kind.endswith("?"):
        return None
    wanted = (int,) if kind.startswith("whole") else (int, float)
    if isinstance(value, bool) or not isinstance(value, wanted):
        return f"must be a {'whole number' if kind.startswith('whole') else 'number'} (got {json.dumps(value)[:40]})"
    return None


def _record_problem(record: Any) -> str | None:
    """What is wrong with one ``detections.jsonl`` record, or None."""
    if not isinstance(record, dict):
        return "is not an object"
    missing = [key for key in FRAME_RECORD_KEYS if key not in record]
    if missing:
        return f"lacks {', '.join(missing)}"
    for key, kind in FRAME_RECORD_TYPES.items():
        problem = _type_problem(record.get(key), kind)
        if problem:
            return f"{key} {problem}"
    if not isinstance(record["detections"], list):
        return "detections must be a list"
    for number, entry in enumerate(record["detections"]):
        problem = _detection_problem(entry)
        if problem:
            return f"detections[{number}] {problem}"
    return None


def _detection_problem(entry: Any) -> str | None:
    """What is wrong with one entry of a record's ``detections``, or None."""
    if not isinstance(entry, dict):
        return "is not an object"
    for key, kind in DETECTION_TYPES.items():
        problem = _type_problem(entry.get(key), kind)
        if problem:
            return f"{key} {problem}"
    box = entry.get("box_px")
    if not (isinstance(box, list) and len(box) == 4 and all(_type_problem(v, "number") is None for v in box)):
        return "box_px must be a list of 4 numbers"
    return None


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
    try:
        return FlightSummary(**{f.name: raw[f.name] for f in dataclasses.fields(FlightSummary)})
    except (KeyError, TypeError) as exc:
        raise FlightFolderError(f"{folder}: {SUMMARY_FILE} lacks a field: {exc}") from exc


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
