"""Values that cross layers: frames, telemetry, detections, defects, commands.

Plain frozen dataclasses in SI units unless a name says otherwise (``_px``, ``_cm``, ``_mm``, ``_pct``).
Plugins receive only these, never the simulator's ground truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

DefectKind = Literal["rust", "rouge", "undersize", "broken_wire"]
DEFECT_KINDS: tuple[str, ...] = ("rust", "rouge", "undersize", "broken_wire")


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of the camera in pixels."""

    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float

    @classmethod
    def from_fov(cls, width_px: int, height_px: int, hfov_deg: float, vfov_deg: float) -> "CameraIntrinsics":
        """Intrinsics of an ideal camera with the given size and fields of view."""
        fx = (width_px / 2) / math.tan(math.radians(hfov_deg) / 2)
        fy = (height_px / 2) / math.tan(math.radians(vfov_deg) / 2)
        return cls(width_px, height_px, fx, fy, width_px / 2, height_px / 2)

    @classmethod
    def ardrone_front(cls) -> "CameraIntrinsics":
        """The paper's camera: AR.Drone front camera, 320x240, 73.5 x 58.5 degrees."""
        return cls.from_fov(320, 240, 73.5, 58.5)


@dataclass(frozen=True, eq=False)
class Frame:
    """One camera image (HxWx3 uint8 BGR) with its capture time and sequence number.

    ``jpeg`` holds the bytes a camera that compresses to JPEG sent, so the flight log records them
    as they came instead of compressing the image a second time.
    """

    image: np.ndarray
    time_s: float
    seq: int
    intrinsics: CameraIntrinsics
    jpeg: bytes | None = None


@dataclass(frozen=True)
class Telemetry:
    """What the drone reports of itself: estimates, not truth."""

    time_s: float
    armed: bool
    flying: bool
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    velocity_forward_m_s: float
    velocity_right_m_s: float
    velocity_down_m_s: float
    height_m: float
    battery_fraction: float
    link_age_s: float
    crashed: bool = False
    range_forward_m: float | None = None


@dataclass(frozen=True)
class RopeDetection:
    """One rope found in a frame. ``index`` counts ropes left to right from 0, or is None if unknown."""

    center_x_px: float
    left_px: float
    right_px: float
    score: float
    box_px: tuple[int, int, int, int]
    index: int | None = None
    position_class: int | None = None

    @property
    def width_px(self) -> float:
        return self.right_px - self.left_px


@dataclass(frozen=True)
class Defect:
    """A finding on one rope in one frame (``from_m``/``to_m`` are heights above take-off, set by the host)."""

    kind: DefectKind
    severity: float
    rope: int | None = None
    from_m: float | None = None
    to_m: float | None = None
    box_px: tuple[int, int, int, int] | None = None
    diameter_mm: float | None = None
    evidence_seq: int | None = None


@dataclass(frozen=True)
class RopeGeometry:
    """What the mission says of the ropes in view, for perception: sizes in mm, None where unknown.

    Perception may use it to range by the strand pitch (lay length / strands) or by the spacing of
    neighbouring ropes, and to look only for ropes of the nominal size.
    """

    count: int | None = None
    nominal_diameter_mm: float | None = None
    reference_diameter_mm: float | None = None
    spacing_mm: float | None = None
    lay_length_mm: float | None = None
    strands: int | None = None


CommandKind = Literal["velocity", "hold", "takeoff", "land", "emergency_stop"]


@dataclass(frozen=True)
class Command:
    """What the tree asks of the drone in one tick: a body-frame velocity setpoint (m/s, rad/s; ``down`` is
    positive downward), or one of the drone's actions (``kind``). The executive clips, sends and records it."""

    forward_m_s: float = 0.0
    right_m_s: float = 0.0
    down_m_s: float = 0.0
    yaw_rate_rad_s: float = 0.0
    kind: CommandKind = "velocity"

    @classmethod
    def hold(cls) -> "Command":
        """Hold position (the drone's own position hold, on its own estimate)."""
        return cls(kind="hold")

    @classmethod
    def takeoff(cls) -> "Command":
        """Arm and take off to the backend's hover height."""
        return cls(kind="takeoff")

    @classmethod
    def land(cls) -> "Command":
        """Land where the drone is."""
        return cls(kind="land")

    @classmethod
    def emergency_stop(cls) -> "Command":
        """Cut the motors."""
        return cls(kind="emergency_stop")


def position_class(left_px: float, right_px: float, width_px: int) -> int:
    """The paper's seven-way horizontal position: the sum of the quarter (0..3) of each edge."""
    quarter = width_px / 4

    def area(x: float) -> int:
        return int(min(3, max(0, x // quarter)))

    return area(left_px) + area(right_px)


@dataclass(frozen=True)
class PerceptionResult:
    """What perception made of one frame: the ropes in view, the tracked one and its range.

    ``group_lateral_m`` is how far right of the camera axis the centre of the rope group lies.
    """

    frame_seq: int
    time_s: float
    detections: tuple[RopeDetection, ...] = field(default_factory=tuple)
    distance_cm: float | None = None
    tracked: RopeDetection | None = None
    group_lateral_m: float | None = None

    @property
    def rope_in_sight(self) -> bool:
        return self.distance_cm is not None and self.group_lateral_m is not None
