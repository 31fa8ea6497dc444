"""Labelled frames: the folder format of DESIGN.md (read and write) and the simulator sweep that fills one.

A folder holds the images, ``labels.jsonl`` (one object per image: the ropes in view, left to right, with
their axis, envelope, distance, diameters and defects, and the position class) and ``camera.json`` (the
intrinsics). A simulated folder also has ``sweep.jsonl``: how each frame was made (what is in view,
distance, tilt, blur, noise, JPEG quality, torch), for breaking figures down by condition. Readers accept
any folder in the format: every label field may be null, and ``camera.json`` may be missing.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from mission.types import DEFECT_KINDS, CameraIntrinsics

LABELS_FILE = "labels.jsonl"
CAMERA_FILE = "camera.json"
ARDRONE_HFOV_DEG, ARDRONE_VFOV_DEG = 73.5, 58.5
"""The camera assumed without ``camera.json`` (the AR.Drone front camera), scaled to the image's size."""
class FramesFolderError(Exception):
    """A labelled-frames folder that cannot be read: one line, naming the file (and line) at fault."""


# ------------------------------------------------------------------------------------------ reading


@dataclass(frozen=True)
class RopeTruth:
    """One labelled rope; None wherever the label does not say. ``defect_kinds`` None means unknown.

    ``strands`` and ``lay_length_mm`` are the rope's construction (a real photograph may know it where it
    knows no distance): evaluation tells perception them as it tells the nominal diameter."""

    center_x_px: float | None
    left_px: float | None
    right_px: float | None
    distance_cm: float | None
    diameter_mm: float | None
    nominal_diameter_mm: float | None
    defect_kinds: frozenset[str] | None
    strands: int | None = None
    lay_length_mm: float | None = None


@dataclass(frozen=True)
class FrameLabel:
    """One line of ``labels.jsonl``. ``ropes`` is () for "no rope in view" and None for "unknown"."""

    image: str
    ropes: tuple[RopeTruth, ...] | None
    position_class: int | None
    camera: CameraIntrinsics | None = None
    """This image's camera, where the folder mixes cameras (it overrides ``camera.json``)."""

    @property
    def positions_known(self) -> bool:
        """Whether every rope in view is labelled with its axis, so detections can be scored."""
        return self.ropes is not None and all(rope.center_x_px is not None for rope in self.ropes)

    @property
    def defect_kinds(self) -> frozenset[str] | None:
        """The defect kinds on any rope of the frame (None unless every rope's defects are labelled)."""
        if self.ropes is None or any(rope.defect_kinds is None for rope in self.ropes):
            return None
        return frozenset(kind for rope in self.ropes for kind in rope.defect_kinds or ())


def read_labels(folder: Path) -> list[FrameLabel]:
    """Every frame label of ``folder``'s ``labels.jsonl``; raises ``FramesFolderError``."""
    path = Path(folder) / LABELS_FILE
    if not Path(folder).is_dir():
        raise FramesFolderError(f"{folder}: not a folder")
    if not path.is_file():
        raise FramesFolderError(f"{folder}: no {LABELS_FILE}; a labelled-frames folder has one line per image")
    labels = []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if line.strip():
            labels.append(_frame_label(line, f"{path}:{number}"))
    return labels


def read_camera(folder: Path) -> CameraIntrinsics | None:
    """The intrinsics in ``folder``'s ``camera.json``, or None without one; raises ``FramesFolderError``."""
    path = Path(folder) / CAMERA_FILE
    if not path.is_file():
        return None
    return _camera(_json_object(path.read_text(encoding="utf-8"), str(path)), str(path))


def _camera(record: Any, where: str) -> CameraIntrinsics:
    """The intrinsics of a ``camera.json`` object (or a label's ``camera``); raises ``FramesFolderError``."""
    try:
        return CameraIntrinsics(int(record["width"]), int(record["height"]), float(record["fx"]),
                                float(record["fy"]), float(record["cx"]), float(record["cy"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise FramesFolderError(f"{where}: needs numbers width, height, fx, fy, cx, cy ({type(exc).__name__}: {exc})") from None


def read_image(folder: Path, label: FrameLabel) -> np.ndarray:
    """The labelled image as HxWx3 uint8 BGR; raises ``FramesFolderError`` if it cannot be read."""
    path = Path(folder) / label.image
    image = cv2.imread(str(path), cv2.IMREAD_COLOR) if path.is_file() else None
    if image is None:
        raise FramesFolderError(f"{path}: missing or not an image")
    return image


def image_intrinsics(camera: CameraIntrinsics | None, image: np.ndarray, name: str) -> CameraIntrinsics:
    """The camera of one image: its label's or ``camera.json``'s (which must fit the image), else the AR.Drone's
    fields of view."""
    height_px, width_px = image.shape[:2]
    if camera is None:
        return CameraIntrinsics.from_fov(width_px, height_px, ARDRONE_HFOV_DEG, ARDRONE_VFOV_DEG)
    if (camera.width_px, camera.height_px) != (width_px, height_px):
        raise FramesFolderError(f"{name} is {width_px}x{height_px} but {CAMERA_FILE} says {camera.width_px}x{camera.height_px}")
    return camera


def _frame_label(line: str, where: str) -> FrameLabel:
    record = _json_object(line, where)
    image = record.get("image")
    if not isinstance(image, str) or not image:
        raise FramesFolderError(f"{where}: \"image\" must name the image file")
    ropes = record.get("ropes")
    if ropes is not None and not isinstance(ropes, list):
        raise FramesFolderError(f"{where}: \"ropes\" must be a list or null")
    klass = record.get("position_class")
    if klass is not None and (not isinstance(klass, int) or isinstance(klass, bool) or not 0 <= klass <= 6):
        raise FramesFolderError(f"{where}: \"position_class\" must be 0..6 or null")
    truths = None if ropes is None else tuple(_rope_truth(rope, f"{where}: ropes[{i}]") for i, rope in enumerate(ropes))
    camera = record.get("camera")
    return FrameLabel(image, truths, klass, None if camera is None else _camera(camera, f"{where}: camera"))


def _rope_truth(rope: Any, where: str) -> RopeTruth:
    if not isinstance(rope, dict):
        raise FramesFolderError(f"{where}: must be an object")
    fields = ("center_x_px", "left_px", "right_px", "distance_cm", "diameter_mm", "nominal_diameter_mm", "lay_length_mm")
    numbers = {name: _number(rope.get(name), f"{where}.{name}") for name in fields}
    for name in ("diameter_mm", "nominal_diameter_mm", "lay_length_mm"):
        if numbers[name] is not None and numbers[name] <= 0:
            raise FramesFolderError(f"{where}.{name}: must be positive or null, not {numbers[name]:g}")
    strands = rope.get("strands")
    if strands is not None and (not isinstance(strands, int) or isinstance(strands, bool) or not 3 <= strands <= 12):
        raise FramesFolderError(f"{where}.strands: must be a whole number 3..12 or null, not {strands!r}")
    defects = rope.get("defects")
    if defects is not None and not (isinstance(defects, list) and all(isinstance(d, dict) for d in defects)):
        raise FramesFolderError(f"{where}.defects: must be a list of objects or null")
    kinds = None if defects is None else frozenset(d.get("kind") for d in defects if d.get("kind") in DEFECT_KINDS)
    return RopeTruth(**numbers, defect_kinds=kinds, strands=strands)


def _number(value: Any, where: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise FramesFolderError(f"{where}: must be a number or null, not {value!r}")
    return float(value)


def _json_object(text: str, where: str) -> dict[str, Any]:
    try:
        record = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FramesFolderError(f"{where}: not JSON ({exc.msg} at column {exc.colno})") from None
    if not isinstance(record, dict):
        raise FramesFolderError(f"{where}: must be a JSON object")
    return record


# ------------------------------------------------------------------------------------------- sweep


def camera_record(intrinsics: CameraIntrinsics) -> dict[str, float]:
    """The ``camera.json`` object of some intrinsics."""
    return {"width": intrinsics.width_px, "height": intrinsics.height_px, "fx": intrinsics.fx_px,
            "fy": intrinsics.fy_px, "cx": intrinsics.cx_px, "cy": intrinsics.cy_px}
