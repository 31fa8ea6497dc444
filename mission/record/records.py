"""The records of a flight folder: file names, events, the summary, and the per-frame detection records."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any


from mission.types import CameraIntrinsics, RopeConstruction, RopeDetection


MISSION_FILE = "mission.yaml"
CAMERA_FILE = "camera.json"
VIDEO_FILE = "video.mjpg"
DETECTIONS_FILE = "detections.jsonl"
TELEMETRY_FILE = "telemetry.jsonl"
TREE_FILE = "tree.jsonl"
EVENTS_FILE = "events.jsonl"
SUMMARY_FILE = "flight.json"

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
    outcome: str  # "complete" | "incomplete" | "unsafe" | "grounded"
    landed: bool
    flight_time_s: float
    battery_at_landing_pct: float
    landing_reason: str
    max_height_m: float
    rope_construction: RopeConstruction | None = None
    """What the distance plugin measured of the ropes' construction over the flight (None: nothing, or a flight
    folder older than this field); its post-flight inspection is told it (``RopeGeometry.measured``)."""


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
    """One entry of a ``detections.jsonl`` record's ``detections`` list (``edge_blur_px`` only where the plugin
    said it: DESIGN's entry is unchanged for plugins that do not)."""
    entry = {
        "index": detection.index,
        "center_x_px": detection.center_x_px,
        "left_px": detection.left_px,
        "right_px": detection.right_px,
        "score": detection.score,
        "box_px": list(detection.box_px),
        "position_class": detection.position_class,
    }
    if detection.edge_blur_px is not None:
        entry["edge_blur_px"] = detection.edge_blur_px
    return entry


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
        edge_blur_px=entry.get("edge_blur_px"),
    )


FRAME_RECORD_KEYS = ("seq", "t_s", "video_index", "height_m", "distance_cm", "detections")


FRAME_RECORD_TYPES = {"seq": "whole", "t_s": "number", "video_index": "whole", "height_m": "number?", "distance_cm": "number?", "tracked": "whole?"}
DETECTION_TYPES = {"center_x_px": "number", "left_px": "number", "right_px": "number", "score": "number", "index": "whole?",
                   "edge_blur_px": "number?"}


_TYPES_OF_KIND = {"number": (int, float), "whole": (int,), "number?": (int, float, type(None)), "whole?": (int, type(None))}


def _type_problem(value: Any, kind: str) -> str | None:
    """Why ``value`` is not of ``kind`` ("number", "whole", with "?" also null), or None when it is."""
    if type(value) in _TYPES_OF_KIND[kind]:  # the common case first: a flight has many thousand of these
        return None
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
