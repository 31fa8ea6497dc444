"""Values that cross layers: frames, telemetry, detections, defects, commands.

Plain frozen dataclasses in SI units unless a name says otherwise (``_px``, ``_cm``, ``_mm``, ``_pct``).
Plugins receive only these, never the simulator's ground truth.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

DefectKind = str
"""A defect's kind: one of ``DEFECT_KINDS`` or a kind a plugin registers (``ropescout_defect_kinds``)."""
DEFECT_KINDS: tuple[str, ...] = ("rust", "rouge", "undersize", "broken_wire")


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of the camera in pixels."""

    width_px: int
    """Image width."""
    height_px: int
    """Image height."""
    fx_px: float
    """Focal length along x (columns), in pixels."""
    fy_px: float
    """Focal length along y (rows), in pixels."""
    cx_px: float
    """Column of the principal point."""
    cy_px: float
    """Row of the principal point."""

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

    def bearing_deg(self, column_px: float) -> float:
        """How far off the camera's axis, either side, the rays of image column ``column_px`` run."""
        return math.degrees(math.atan(abs(column_px - self.cx_px) / self.fx_px))


@dataclass(frozen=True, eq=False)
class Frame:
    """One camera image (HxWx3 uint8 BGR) with its capture time and sequence number.

    ``jpeg`` holds the bytes a camera that compresses to JPEG sent, so the flight log records them
    as they came instead of compressing the image a second time.
    """

    image: np.ndarray
    """The picture: height x width x 3, uint8, BGR (OpenCV's order)."""
    time_s: float
    """Capture time on the flight's clock (simulated or wall), in seconds."""
    seq: int
    """Sequence number of the frame, counting from 0; frames come in order."""
    intrinsics: CameraIntrinsics
    """The camera's pinhole intrinsics for this image."""
    jpeg: bytes | None = None
    """The camera's own JPEG bytes of this image, if it sent JPEG (recorded as they came); else None."""


@dataclass(frozen=True)
class Takeover:
    """The drone is in a flight mode the executive did not ask for: its autopilot's own failsafe, a pilot's mode
    switch or another ground station took control. ``lands``: the mode brings it down by itself (a landing or a
    return); ``by``: who, in the drone's words where it gave some."""

    mode: str
    """The flight mode the drone is in, by the autopilot's name (``LAND``, ``RTL``, ``LOITER``)."""
    lands: bool
    """The mode brings the drone down by itself (a landing or a return)."""
    by: str
    """Who took control, in the drone's words where it gave some."""


@dataclass(frozen=True)
class Refusal:
    """The drone refuses what it was asked (``what``: "take-off"), in its own words. ``final``: it has given up;
    otherwise it is not ready yet (its estimator or GPS still starting) and keeps trying."""

    what: str
    """What was refused ("take-off")."""
    reason: str
    """Why, in the drone's own words ("Arm: AHRS: waiting for home")."""
    final: bool
    """The drone has given up; False while it is not ready yet and keeps trying."""


@dataclass(frozen=True)
class VehiclePose:
    """Where the drone's own estimator says it is: north, east, down in its local frame (m) and its attitude
    (rad), at ``time_s``; ``flying`` as the drone says. What a camera source renders a simulated view from."""

    time_s: float
    """Time of the estimate on the flight's clock, in seconds."""
    north_m: float
    """North of the autopilot's local origin."""
    east_m: float
    """East of the autopilot's local origin."""
    down_m: float
    """Below the autopilot's local origin (positive down)."""
    roll_rad: float
    """Roll, right side down positive."""
    pitch_rad: float
    """Pitch, nose up positive."""
    yaw_rad: float
    """Heading, clockwise from north."""
    flying: bool
    """The drone says it is in the air."""


@dataclass(frozen=True)
class Telemetry:
    """What the drone reports of itself: estimates, not truth."""

    time_s: float
    """Time of the reading on the flight's clock, in seconds."""
    armed: bool
    """Motors armed."""
    flying: bool
    """In the air (the drone's own judgement)."""
    roll_rad: float
    """Roll, right side down positive."""
    pitch_rad: float
    """Pitch, nose up positive."""
    yaw_rad: float
    """Heading since take-off, clockwise seen from above positive."""
    velocity_forward_m_s: float
    """Velocity along the camera's view, in the body frame."""
    velocity_right_m_s: float
    """Velocity to the right, in the body frame."""
    velocity_down_m_s: float
    """Velocity downward (positive down)."""
    height_m: float
    """Height above the take-off point."""
    battery_fraction: float
    """Charge left, 0 to 1 (not a percentage: 0.87 is 87 %)."""
    link_age_s: float
    """Age of the newest telemetry from the drone: how stale the link is."""
    crashed: bool = False
    """The drone reports a crash."""
    range_forward_m: float | None = None
    """A forward range sensor's distance, if the drone has one; else None."""
    takeover: Takeover | None = None
    """Set while the drone is in a mode the executive did not ask for (real autopilots only)."""
    refusal: Refusal | None = None
    """Set while the drone refuses the last take-off (until the next is asked for)."""


@dataclass(frozen=True)
class RopeDetection:
    """One rope found in a frame. ``index`` counts ropes left to right from 0, or is None if unknown.

    ``edge_blur_px`` is how many columns its edges spread over (1 to 3 for a sharp edge, the blur's length
    under motion blur across the rope), None if the plugin does not say: the host checks it against the
    plugins' ``TrustEnvelope``."""

    center_x_px: float
    """Column of the rope's axis on the image's middle row."""
    left_px: float
    """Column of the rope's left outer edge (over the strand crests)."""
    right_px: float
    """Column of the rope's right outer edge."""
    score: float
    """Confidence, 0 to 1."""
    box_px: tuple[int, int, int, int]
    """(x, y, w, h) of the rope in the image, in pixels."""
    index: int | None = None
    """Which rope: 0 is the leftmost as the camera saw them at take-off; None if unknown."""
    position_class: int | None = None
    """The paper's seven-way horizontal position (0 far left .. 6 far right), or None."""
    edge_blur_px: float | None = None
    """How many columns the rope's edges spread over (sharpness); None: not said."""

    @property
    def width_px(self) -> float:
        return self.right_px - self.left_px


@dataclass(frozen=True)
class Defect:
    """A finding on one rope in one frame (``from_m``/``to_m`` are heights above take-off, set by the host)."""

    kind: DefectKind
    """What it is: 'rust', 'rouge', 'undersize', 'broken_wire', or a kind a plugin registers."""
    severity: float
    """0 to 1: colour strength for rust and rouge, the diameter loss as a fraction for undersize, a stroke's size for broken_wire."""
    rope: int | None = None
    """The rope's index, if the plugin knows it; the host sets it from the detection."""
    from_m: float | None = None
    """Lowest height of the defect above take-off; set by the host from box_px."""
    to_m: float | None = None
    """Highest height of the defect above take-off; set by the host from box_px."""
    box_px: tuple[int, int, int, int] | None = None
    """(x, y, w, h) of the defect in the frame; None: the whole detection's box."""
    diameter_mm: float | None = None
    """The rope's diameter there, if the plugin measured it."""
    evidence_seq: int | None = None
    """The frame it was seen in."""


@dataclass(frozen=True)
class Reading:
    """A measurement and its standard deviation, in the unit its hook names (``sigma`` None: not said).

    A distance or diameter hook may return a plain number (a reading of unknown uncertainty) or a Reading;
    the host weighs readings by their uncertainty where it combines them."""

    value: float
    """The measurement, in the hook's unit (cm for a distance, mm for a diameter)."""
    sigma: float | None = None
    """Its standard deviation in the same unit; None: not said."""


def as_reading(answer: "Reading | float | None") -> "Reading | None":
    """A distance or diameter hook's answer as a Reading (a plain number has no uncertainty); None stays None.
    Anything else is a plugin's mistake: a TypeError that names what it returned."""
    if answer is None or isinstance(answer, Reading):
        return answer
    if isinstance(answer, bool) or not isinstance(answer, numbers.Real):
        raise TypeError(f"returned {type(answer).__name__}, not a Reading, a number or None")
    return Reading(float(answer))


def nominal_width_px(nominal_mm: float, distance_cm: float, camera: "CameraIntrinsics") -> float:
    """The width in the image of a rope of ``nominal_mm`` seen ``distance_cm`` away across the view's middle."""
    return camera.fx_px * nominal_mm / (10 * distance_cm)


@dataclass(frozen=True)
class TrustEnvelope:
    """Where a plugin's distance and diameter readings hold: the host drops the readings of a rope seen
    outside it (any bound None: not limited). ``whole_rope``: only ropes with both edges in view."""

    distance_cm: tuple[float, float] | None = None
    """(near, far): the camera-to-rope distances at which the readings hold; None: any."""
    min_width_px: float | None = None
    """The narrowest rope in the image, in px, whose readings hold; None: any."""
    whole_rope: bool = False
    """Only ropes with both edges inside the image."""
    max_edge_blur_px: float | None = None
    """The most columns a rope's edges may spread over (``RopeDetection.edge_blur_px``); None: any."""
    max_bearing_deg: float | None = None
    """The widest angle off the camera's axis at which a rope's axis may lie (the limbs of a rope seen far to
    the side, and a real lens's distortion there); None: any."""
    max_relative_sigma: float | None = None
    """The loosest diameter reading (standard deviation over value) that gauges the rope; None: any. Readings
    looser than this, and those of ropes narrower than ``min_width_px`` but otherwise inside the envelope, are
    only compared with the same rope's readings either side of them (a local thinning)."""

    def gauges(self, reading: "Reading") -> bool:
        """Whether a diameter reading is tight enough to gauge the rope (``max_relative_sigma``; unstated passes)."""
        return self.max_relative_sigma is None or reading.sigma is None or reading.sigma <= self.max_relative_sigma * abs(reading.value)

    def admits(self, detection: "RopeDetection", distance_cm: float | None, camera: "CameraIntrinsics",
               nominal_mm: float | None = None) -> bool:
        """Whether a rope's reading, seen as ``detection`` ``distance_cm`` away by ``camera``, is inside the
        envelope (an unknown distance or blur passes the bound it cannot be checked against). With the rope's
        ``nominal_mm`` and the distance, ``min_width_px`` bounds the width a rope of that diameter shows there
        (``nominal_width_px``), not the detection's own: a thin section must not take its own readings out of
        the envelope, leaving the rope either side of it to be gauged and the section not."""
        if self.distance_cm is not None and distance_cm is not None and not self.distance_cm[0] <= distance_cm <= self.distance_cm[1]:
            return False
        width_px = detection.width_px
        if nominal_mm is not None and distance_cm is not None and distance_cm > 0:
            width_px = nominal_width_px(nominal_mm, distance_cm, camera)
        if self.min_width_px is not None and width_px < self.min_width_px:
            return False
        if self.whole_rope and (detection.left_px < 0 or detection.right_px > camera.width_px - 1):
            return False
        if self.max_bearing_deg is not None and camera.bearing_deg(detection.center_x_px) > self.max_bearing_deg:
            return False
        return not (self.max_edge_blur_px is not None and detection.edge_blur_px is not None
                    and detection.edge_blur_px > self.max_edge_blur_px)


@dataclass(frozen=True)
class RopeConstruction:
    """What a plugin measured of the ropes' construction in a flight: the strand pitch (lay length over
    strands) and, with the strands known, the lay length, each with its standard deviation, from how many
    measurements; None where it could not tell. A lay lengthening against the nominal is a discard sign."""

    strand_pitch_mm: float | None = None
    """Lay length over strands, as measured: the distance along the rope from one strand's crest to the next."""
    strand_pitch_sigma_mm: float | None = None
    """The strand pitch's standard deviation."""
    strands: int | None = None
    """The strands the lay length was reckoned with (as told); None: not told, no lay length."""
    lay_length_mm: float | None = None
    """The lay length measured: strand pitch times strands; None without the strands."""
    lay_length_sigma_mm: float | None = None
    """The lay length's standard deviation."""
    measurements: int = 0
    """How many measurements (one rope in one frame each) went into these."""


@dataclass(frozen=True)
class RopeGeometry:
    """What the mission says of the ropes in view, for perception: sizes in mm, None where unknown.

    Perception may use it to range by the strand pitch (lay length / strands) or by the spacing of
    neighbouring ropes, and to look only for ropes of the nominal size.
    """

    count: int | None = None
    """Ropes in the shaft."""
    nominal_diameter_mm: float | None = None
    """Catalogue diameter."""
    reference_diameter_mm: float | None = None
    """Diameter measured at installation, if the mission gives it."""
    spacing_mm: float | None = None
    """Centre-to-centre distance of neighbouring ropes."""
    lay_length_mm: float | None = None
    """Rope length of one turn of a strand."""
    strands: int | None = None
    """Outer strands."""
    measured: RopeConstruction | None = None
    """What the flight measured of these ropes' construction (``ropescout_rope_construction``, kept in
    ``flight.json``), told back to its post-flight inspection, so that the flight's report and a later
    ``ropescout inspect`` of its folder read alike; None in flight and for frames outside one."""


CommandKind = Literal["velocity", "hold", "takeoff", "land", "emergency_stop"]


@dataclass(frozen=True)
class Command:
    """What the tree asks of the drone in one tick: a body-frame velocity setpoint (m/s, rad/s; ``down`` is
    positive downward), or one of the drone's actions (``kind``). The executive clips, sends and records it."""

    forward_m_s: float = 0.0
    """Velocity along the camera's view."""
    right_m_s: float = 0.0
    """Velocity to the right."""
    down_m_s: float = 0.0
    """Velocity downward (positive down)."""
    yaw_rate_rad_s: float = 0.0
    """Turn rate, clockwise seen from above positive."""
    kind: CommandKind = "velocity"
    """What is asked: a velocity setpoint, or one of the drone's actions (the velocities are then unused)."""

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
    """The frame's sequence number."""
    time_s: float
    """The frame's capture time."""
    detections: tuple[RopeDetection, ...] = field(default_factory=tuple)
    """Every rope found, left to right."""
    distance_cm: float | None = None
    """Distance from the camera to the rope plane, or None."""
    tracked: RopeDetection | None = None
    """The rope the drone follows, or None."""
    group_lateral_m: float | None = None
    """How far right of the camera axis the centre of the rope group lies, or None."""
    distance_sigma_cm: float | None = None
    """The distance's standard deviation as the distance plugin gives it (the median rope's), or None if it does not."""

    @property
    def rope_in_sight(self) -> bool:
        return self.distance_cm is not None and self.group_lateral_m is not None


@dataclass(frozen=True)
class ExtentRule:
    """Judge a finding by severity and extent: monitor from ``monitor_severity``; replace when its severity is at
    least ``replace_severity`` over at least ``replace_extent_d`` nominal diameters of rope (never, if None)."""

    monitor_severity: float = 0.0
    """Findings from this severity ask to monitor the rope."""
    replace_severity: float | None = None
    """Findings from this severity, over replace_extent_d or more, discard it; None: never."""
    replace_extent_d: float = 0.0
    """The length of rope, in nominal diameters, a severe finding must cover to discard it."""
    source: str = ""
    """Where the numbers come from, for the report."""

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
    """The Defect.kind it registers."""
    label: str
    """The name the report shows."""
    colour: str
    """The report's colour, '#rrggbb'."""
    rule: ExtentRule | None = None
    """The ExtentRule that judges its findings (a plugin's kind needs one)."""
    rule_text: str = ""
    """What judges a built-in kind that has no rule (diameter, broken wires)."""

    def describe(self) -> str:
        """The rule for the report's list of discard criteria."""
        return self.rule.describe() if self.rule is not None else self.rule_text
