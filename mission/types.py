"""Values that cross layers: frames, telemetry, detections, defects, commands.

Plain frozen dataclasses in SI units unless a name says otherwise (``_px``, ``_cm``, ``_mm``, ``_pct``).
Plugins receive only these, never the simulator's ground truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

DefectKind = str
"""A defect's kind: one of ``DEFECT_KINDS`` or a kind a plugin registers (``ropescout_defect_kinds``)."""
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


@dataclass(frozen=True)
class Command:
    """A velocity setpoint in the body frame (m/s, rad/s); ``down`` is positive downward."""

    forward_m_s: float = 0.0
    right_m_s: float = 0.0
    down_m_s: float = 0.0
    yaw_rate_rad_s: float = 0.0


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


@dataclass(frozen=True)
class ExtentRule:
    """Judge a finding by severity and extent: monitor from ``monitor_severity``; replace when its severity is at
    least ``replace_severity`` over at least ``replace_extent_d`` nominal diameters of rope (never, if None)."""

    monitor_severity: float = 0.0
    replace_severity: float | None = None
    replace_extent_d: float = 0.0
    source: str = ""

    def judge(self, severity: float, extent_m: float, nominal_mm: float) -> str:
        """The verdict one finding earns: "ok", "monitor" or "replace"."""
        if self.replace_severity is not None and severity >= self.replace_severity and extent_m >= self.replace_extent_d * nominal_mm / 1000:
            return "replace"
        return "monitor" if severity >= self.monitor_severity else "ok"

    def describe(self) -> str:
        """The rule for people, as the report prints it."""
        monitor = "monitor at any severity" if self.monitor_severity <= 0 else f"monitor from severity {self.monitor_severity:g}"
        if self.replace_severity is None:
            replace = "never discards by itself"
        else:
            replace = f"discard at severity {self.replace_severity:g} or more over {self.replace_extent_d:g} d or more"
        return f"{monitor}; {replace}" + (f" ({self.source})" if self.source else "")


@dataclass(frozen=True)
class DefectKindSpec:
    """A defect kind the report knows: its label and colour, and the rule that judges its findings.

    Plugins register their own kinds with the hook ``ropescout_defect_kinds``; ``rule`` None is for the
    built-in kinds judged by their own criteria (diameter, broken wires), described by ``rule_text``.
    """

    name: str
    label: str
    colour: str
    rule: ExtentRule | None = None
    rule_text: str = ""

    def describe(self) -> str:
        """The rule for the report's list of discard criteria."""
        return self.rule.describe() if self.rule is not None else self.rule_text
