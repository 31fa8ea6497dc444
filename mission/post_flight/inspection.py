"""Post-flight inspection: run the defect detectors over a recorded flight and turn per-frame defects into
per-rope findings by height, a diameter profile, coverage and a verdict per rope.

Geometry: a frame taken at height ``h`` from distance ``d`` sees the rope over the image rows 0..H, and
image row ``r`` lies at height ``h + d * (cy - r) / fy`` (rows above the principal point are higher).
"""

from __future__ import annotations

import math
import statistics
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Protocol, Sequence

import cv2
import numpy as np

from mission.record.records import FlightEvent, detection_from_dict
from mission.record.recording import FlightRecording
from mission.load.mission_file import Mission
from mission.types import CameraIntrinsics, Defect, Frame, RopeDetection

Span = tuple[float, float]  # (from_m, to_m), heights above take-off

EVIDENCE_MARGIN_PX = 12
EVIDENCE_BOX_BGR = (0, 0, 255)
SEVERE_COLOUR_DEFECT = 0.5
MIN_INSPECTED_FRACTION = 0.5


class DefectSource(Protocol):
    """One defect detector: its findings on one rope in one recorded frame."""

    def defects(self, frame: Frame, detection: RopeDetection, distance_cm: float | None) -> list[Defect]: ...


class InspectionPlugins(Protocol):
    """The post-flight plugin jobs (``mission.host.pipeline.Pipeline`` is one): each defect detector by name, so
    that a failure can be pinned on its plugin, and the diameter measurement."""

    def defect_sources(self) -> list[tuple[str, DefectSource]]: ...

    def diameter_mm(self, frame: Frame, detection: RopeDetection, distance_cm: float | None) -> float | None: ...


UNDERSIZE_WINDOW_M = 0.1
"""Half-height of the stretch of rope whose median diameter confirms a thin reading."""

@dataclass(frozen=True, eq=False)
class Observation:
    """One defect seen on one rope in one frame, placed by height, with a crop of the frame around it."""

    rope: int
    kind: str
    from_m: float
    to_m: float
    severity: float
    seq: int
    crop: np.ndarray


@dataclass(frozen=True, eq=False)
class Finding:
    """A defect on one rope over a height range, merged from the frames that saw it."""

    rope: int
    kind: str
    from_m: float
    to_m: float
    severity: float  # median over the observations
    frames: int
    evidence_seq: int  # the frame with the highest severity
    evidence_image: np.ndarray  # BGR crop of that frame with the defect's box drawn


@dataclass(frozen=True)
class DiameterProfile:
    """Measured rope diameter along the rope; all None when no detector measured it."""

    median_mm: float | None = None
    min_mm: float | None = None
    min_at_m: float | None = None


@dataclass(frozen=True)
class Coverage:
    """How much of ``[0, rope_length_m]`` was seen, as merged spans, metres and fraction."""

    rope_length_m: float
    spans_m: list[Span]
    inspected_m: float
    fraction: float


@dataclass(frozen=True)
class RopeInspection:
    """Everything the inspection concluded about one rope."""

    index: int
    verdict: str  # "ok" | "replace" | "not inspected"
    coverage: Coverage
    diameter: DiameterProfile
    findings: list[Finding]


@dataclass(frozen=True)
class Inspection:
    """The result of a post-flight inspection, ready for the report."""

    coverage: Coverage
    ropes: list[RopeInspection]
    events: list[FlightEvent]
    recorded_s: float  # time from the first to the last recorded frame
    last_battery_pct: float | None  # battery in the last recorded frame


def rope_verdict(coverage_fraction: float, findings: Sequence[Finding]) -> str:
    """The technician's call on one rope.

    "not inspected" when less than half of it was seen; otherwise "replace" on any under-size or broken
    wire, or on rust/rouge with a median severity above 0.5; otherwise "ok".
    """
    if coverage_fraction < MIN_INSPECTED_FRACTION:
        return "not inspected"
    for finding in findings:
        if finding.kind in ("undersize", "broken_wire"):
            return "replace"
        if finding.kind in ("rust", "rouge") and finding.severity > SEVERE_COLOUR_DEFECT:
            return "replace"
    return "ok"


def row_height_m(row_px: float, height_m: float, distance_m: float, camera: CameraIntrinsics) -> float:
    """Height of the rope point imaged on ``row_px`` (rows above the principal point are higher)."""
    return height_m + distance_m * (camera.cy_px - row_px) / camera.fy_px


def view_span_m(height_m: float, distance_m: float, camera: CameraIntrinsics) -> Span:
    """The stretch of rope a whole frame covers, about ``height_m +- distance * tan(vfov / 2)``."""
    return (row_height_m(camera.height_px, height_m, distance_m, camera), row_height_m(0, height_m, distance_m, camera))


def box_span_m(box_px: tuple[int, int, int, int], height_m: float, distance_m: float | None, camera: CameraIntrinsics) -> Span:
    """The heights an (x, y, w, h) box covers; just ``height_m`` when the distance is unknown."""
    _x, y, _w, h = box_px
    if distance_m is None:
        return (height_m, height_m)
    return (row_height_m(y + h, height_m, distance_m, camera), row_height_m(y, height_m, distance_m, camera))


def merge_spans_m(spans: Iterable[Span], gap_m: float = 0.0) -> list[Span]:
    """The union of ``spans`` as sorted disjoint spans, also joining spans less than ``gap_m`` apart."""
    merged: list[Span] = []
    for lo, hi in sorted(spans):
        if merged and lo - merged[-1][1] < max(gap_m, 1e-9):
            merged[-1] = (merged[-1][0], max(merged[-1][1], hi))
        else:
            merged.append((lo, hi))
    return merged


def coverage_of(spans: Iterable[Span], rope_length_m: float) -> Coverage:
    """Coverage of ``[0, rope_length_m]`` by ``spans``."""
    clipped = [(max(lo, 0.0), min(hi, rope_length_m)) for lo, hi in merge_spans_m(spans)]
    kept = [(lo, hi) for lo, hi in clipped if hi > lo]
    inspected_m = sum(hi - lo for lo, hi in kept)
    return Coverage(rope_length_m, kept, inspected_m, inspected_m / rope_length_m)


def evidence_crop(image: np.ndarray, box_px: tuple[int, int, int, int]) -> np.ndarray:
    """A crop of ``image`` around ``box_px`` with the box drawn, for the report's evidence."""
    x, y, w, h = box_px
    margin = max(EVIDENCE_MARGIN_PX, max(w, h) // 2)
    rows, cols = image.shape[:2]
    x0, y0 = max(0, x - margin), max(0, y - margin)
    x1, y1 = min(cols, x + w + margin), min(rows, y + h + margin)
    crop = image[y0:max(y1, y0 + 1), x0:max(x1, x0 + 1)].copy()
    cv2.rectangle(crop, (x - x0 - 1, y - y0 - 1), (x - x0 + w, y - y0 + h), EVIDENCE_BOX_BGR, 1)  # just outside the box
    return crop


def group_findings(observations: Sequence[Observation], merge_gap_m: float, min_frames: int) -> list[Finding]:
    """Merge observations per rope and kind along the height, dropping groups seen in fewer than ``min_frames`` frames."""
    by_rope_kind: dict[tuple[int, str], list[Observation]] = defaultdict(list)
    for observation in observations:
        by_rope_kind[(observation.rope, observation.kind)].append(observation)
    findings = []
    for (rope, kind), members in sorted(by_rope_kind.items()):
        for group in _height_groups(members, merge_gap_m):
            frames = {o.seq for o in group}
            if len(frames) < min_frames:
                continue
            best = max(group, key=lambda o: o.severity)
            findings.append(Finding(
                rope=rope,
                kind=kind,
                from_m=min(o.from_m for o in group),
                to_m=max(o.to_m for o in group),
                severity=float(statistics.median(o.severity for o in group)),
                frames=len(frames),
                evidence_seq=best.seq,
                evidence_image=best.crop,
            ))
    return findings


def _height_groups(observations: Sequence[Observation], merge_gap_m: float) -> list[list[Observation]]:
    groups: list[list[Observation]] = []
    top_m = 0.0
    for observation in sorted(observations, key=lambda o: o.from_m):
        if groups and observation.from_m - top_m < max(merge_gap_m, 1e-9):
            groups[-1].append(observation)
            top_m = max(top_m, observation.to_m)
        else:
            groups.append([observation])
            top_m = observation.to_m
    return groups


def diameter_profile(samples: Sequence[tuple[float, float]]) -> DiameterProfile:
    """Median and minimum of (height_m, diameter_mm) samples, and where the minimum is."""
    if not samples:
        return DiameterProfile()
    at_m, min_mm = min(samples, key=lambda sample: sample[1])
    return DiameterProfile(float(statistics.median(mm for _h, mm in samples)), float(min_mm), float(at_m))




@dataclass
class _Collector:
    """What the frame loop accumulates."""

    camera: CameraIntrinsics
    reference_mm: float
    undersize_limit_mm: float
    sources: list[tuple[str, DefectSource]]
    diameter: Callable[[Frame, RopeDetection, float | None], float | None]
    seen_any: list[Span] = field(default_factory=list)
    seen_by_rope: dict[int, list[Span]] = field(default_factory=lambda: defaultdict(list))
    diameters: dict[int, list[tuple[float, float]]] = field(default_factory=lambda: defaultdict(list))
    observations: list[Observation] = field(default_factory=list)
    thin_readings: list[Observation] = field(default_factory=list)
    events: list[FlightEvent] = field(default_factory=list)
    failed_plugins: set[str] = field(default_factory=set)
    last_distance_m: float | None = None

    def add_frame(self, record: dict[str, Any], image: np.ndarray | None) -> None:
        """Count the frame's view towards coverage and, if its image is given, run the detectors on it."""
        if record["height_m"] is None:  # no height estimate (written as null): the frame cannot be placed
            return
        height_m = float(record["height_m"])
        if record["distance_cm"] is not None:
            self.last_distance_m = float(record["distance_cm"]) / 100.0
        distance_m = self.last_distance_m  # ropes hang in one plane: the last distance stands in for a missing one
        detections = [detection_from_dict(entry) for entry in record["detections"]]
        ropes_seen = {d.index for d in detections if d.index is not None}
        if record.get("tracked") is not None:
            ropes_seen.add(int(record["tracked"]))
        if distance_m is not None and (detections or ropes_seen):
            view = view_span_m(height_m, distance_m, self.camera)
            self.seen_any.append(view)
            for rope in ropes_seen:
                self.seen_by_rope[rope].append(view)
        if image is None:
            return
        frame = Frame(image=image, time_s=float(record["t_s"]), seq=int(record["seq"]), intrinsics=self.camera)
        for detection in detections:
            if detection.index is not None:
                self._add_defects(frame, detection, detection.index, record["distance_cm"], height_m, distance_m)

    def _add_defects(
        self, frame: Frame, detection: RopeDetection, rope: int, recorded_cm: float | None, height_m: float, distance_m: float | None
    ) -> None:
        for defect in self._defects(frame, detection, recorded_cm):
            box = defect.box_px or detection.box_px
            from_m, to_m = box_span_m(box, height_m, distance_m, self.camera)
            crop = evidence_crop(frame.image, box)
            self.observations.append(Observation(rope, defect.kind, from_m, to_m, float(defect.severity), frame.seq, crop))
        self._add_diameter(frame, detection, rope, recorded_cm, height_m)

    def _add_diameter(self, frame: Frame, detection: RopeDetection, rope: int, recorded_cm: float | None, height_m: float) -> None:
        """One diameter sample at the middle row's height; below the limit it is an under-size observation."""
        try:
            diameter_mm = self.diameter(frame, detection, recorded_cm)
        except Exception as exc:  # a plugin's bug must not end the inspection
            self._plugin_failed("diameter", frame, exc)
            return
        if diameter_mm is None:
            return
        if isinstance(diameter_mm, bool) or not isinstance(diameter_mm, (int, float)):
            self._plugin_failed("diameter", frame, TypeError(f"returned {type(diameter_mm).__name__}, not a number of mm or None"))
            return
        self.diameters[rope].append((height_m, float(diameter_mm)))
        if diameter_mm < self.undersize_limit_mm:
            severity = 1.0 - diameter_mm / self.reference_mm
            crop = evidence_crop(frame.image, detection.box_px)
            self.thin_readings.append(Observation(rope, "undersize", height_m, height_m, severity, frame.seq, crop))

    def undersize_observations(self) -> list[Observation]:
        """Thin readings where the rope's median diameter within ``UNDERSIZE_WINDOW_M`` is also below the limit.

        One frame's width is a pixel or two: a single thin reading is noise, a thin section reads thin
        in every frame that sees it.
        """
        confirmed = []
        for reading in self.thin_readings:
            near = [d for h, d in self.diameters[reading.rope] if abs(h - reading.from_m) <= UNDERSIZE_WINDOW_M]
            if statistics.median(near) < self.undersize_limit_mm:
                confirmed.append(reading)
        return confirmed

    def _defects(self, frame: Frame, detection: RopeDetection, distance_cm: float | None) -> list[Defect]:
        """Every defect plugin's findings; one that raises, or returns anything but ``Defect``s, is an event
        and gives none for this frame (the other plugins' findings stand)."""
        found: list[Defect] = []
        for name, source in self.sources:
            try:
                answer = list(source.defects(frame, detection, distance_cm))
                wrong = [item for item in answer if not isinstance(item, Defect)]
                if wrong:
                    raise TypeError(f"returned {type(wrong[0]).__name__} {wrong[0]!r:.60}, not a mission.api.Defect")
                found.extend(answer)
            except Exception as exc:  # a plugin's bug must not end the inspection
                self._plugin_failed(name, frame, exc)
        return found

    def _plugin_failed(self, name: str, frame: Frame, exc: Exception) -> None:
        """Log a plugin's failure once per plugin and go on."""
        if name not in self.failed_plugins:
            self.failed_plugins.add(name)
            self.events.append(FlightEvent(frame.time_s, f"defect plugin {name} failed on frame {frame.seq}: {type(exc).__name__}: {exc}"))


class HeightSampler:
    """Picks, per ``step_m`` of height, the recorded frame that saw the ropes closest (every frame for 0).

    Consecutive frames overlap almost wholly, so running the detectors on each adds time, not
    evidence; the closest view has the most pixels across each rope.
    """

    def __init__(self, records: Sequence[dict[str, Any]], step_m: float) -> None:
        self.step_m = step_m
        best: dict[int, tuple[float, int]] = {}
        for record in records:
            if step_m <= 0 or record.get("height_m") is None or not record.get("detections"):
                continue
            height_bin = round(float(record["height_m"]) / step_m)
            distance_cm = record.get("distance_cm")
            rank = float(distance_cm) if distance_cm is not None else math.inf
            if height_bin not in best or rank < best[height_bin][0]:
                best[height_bin] = (rank, record["video_index"])
        self._chosen = {video_index for _rank, video_index in best.values()}

    def __call__(self, record: dict[str, Any]) -> bool:
        return self.step_m <= 0 or record["video_index"] in self._chosen


def mission_camera(mission: Mission) -> CameraIntrinsics:
    """The intrinsics the mission file's camera section describes."""
    spec = mission.drone.camera
    return CameraIntrinsics.from_fov(spec.width_px, spec.height_px, spec.hfov_deg, spec.vfov_deg)


def inspect_flight(recording: FlightRecording, mission: Mission, plugins: InspectionPlugins) -> Inspection:
    """Run every defect detector over every recorded rope and conclude per rope: findings, diameter, coverage, verdict."""
    camera = recording.camera or mission_camera(mission)  # no camera.json only when no frame was recorded
    limit_mm = mission.ropes.reference_mm * (1 - mission.inspection.undersize_pct / 100)
    collector = _Collector(camera, mission.ropes.reference_mm, limit_mm, plugins.defect_sources(), plugins.diameter_mm)
    sampler = HeightSampler(recording.records, mission.inspection.height_step_cm / 100)
    for record, image in recording.frames(decode=sampler):
        collector.add_frame(record, image)
    length_m = mission.building.rope_length_m
    observations = collector.observations + collector.undersize_observations()
    findings = group_findings(observations, mission.inspection.merge_gap_m, mission.inspection.min_frames)
    ropes = []
    for index in sorted(set(range(mission.ropes.count)) | set(collector.seen_by_rope) | {f.rope for f in findings}):
        rope_coverage = coverage_of(collector.seen_by_rope.get(index, []), length_m)
        rope_findings = [f for f in findings if f.rope == index]
        ropes.append(RopeInspection(
            index=index,
            verdict=rope_verdict(rope_coverage.fraction, rope_findings),
            coverage=rope_coverage,
            diameter=diameter_profile(collector.diameters.get(index, [])),
            findings=rope_findings,
        ))
    records = recording.records
    return Inspection(
        coverage=coverage_of(collector.seen_any, length_m),
        ropes=ropes,
        events=collector.events,
        recorded_s=float(records[-1]["t_s"] - records[0]["t_s"]) if records else 0.0,
        last_battery_pct=records[-1].get("battery_pct") if records else None,
    )
