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
import os
import time
from pathlib import Path
from typing import IO, Any

import cv2

from mission.types import Frame, PerceptionResult, Telemetry
from mission.record.jsonio import json_text, write_atomic
from mission.record.records import CAMERA_FILE, DETECTIONS_FILE, EVENTS_FILE, FlightSummary, MISSION_FILE, SUMMARY_FILE, TELEMETRY_FILE, TREE_FILE, VIDEO_FILE, camera_dict, detection_dict

JPEG_QUALITY = 90
SYNC_INTERVAL_S = 1.0  # wall time between fsyncs: durability is about real seconds, not simulated ones
TELEMETRY_FIELDS = tuple(field.name for field in dataclasses.fields(Telemetry))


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
        row = {name: getattr(telemetry, name) for name in TELEMETRY_FIELDS}  # shallow: every field is a plain value
        row.update(extra)
        self._append(TELEMETRY_FILE, row)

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
