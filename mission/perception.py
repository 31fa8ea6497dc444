"""One perception step per new frame: find the ropes, number them left to right, range the tracked one.

The plugins answer "where are ropes in this image"; this module keeps their numbering stable from
frame to frame (ropes hang in a known order at a known spacing) and says where the rope group's
centre lies relative to the camera, which is what the tracking and the rope map steer by.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass, replace

from mission.mission_file import Mission
from mission.plugins import Pipeline
from mission.types import Frame, PerceptionResult, RopeDetection, Telemetry


@dataclass
class GroupEstimate:
    """Where the rope group was last seen: its centre's lateral offset (m, right positive) and range (m)."""

    lateral_m: float
    distance_m: float


class RopeIndexer:
    """Gives detections stable rope indices: by order when all ropes are in view, else by prediction."""

    def __init__(self, rope_count: int, spacing_m: float) -> None:
        self.rope_count = rope_count
        self.spacing_m = spacing_m

    def rope_offset_m(self, index: int) -> float:
        """Lateral offset of rope ``index`` from the group's centre."""
        return (index - (self.rope_count - 1) / 2) * self.spacing_m

    def assign(self, detections: list[RopeDetection], frame: Frame, last: GroupEstimate | None) -> list[RopeDetection]:
        """Detections left to right with ``index`` set where it can be told, None where it cannot."""
        ordered = sorted(detections, key=lambda d: d.center_x_px)
        if len(ordered) == self.rope_count:
            return [replace(d, index=i) for i, d in enumerate(ordered)]
        if last is None:
            return [replace(d, index=None) for d in ordered]
        return self._assign_by_prediction(ordered, frame, last)

    def _assign_by_prediction(self, ordered: list[RopeDetection], frame: Frame, last: GroupEstimate) -> list[RopeDetection]:
        intr = frame.intrinsics
        px_per_m = intr.fx_px / max(last.distance_m, 0.05)
        predicted_px = [intr.cx_px + px_per_m * (last.lateral_m + self.rope_offset_m(i)) for i in range(self.rope_count)]
        gate_px = 0.5 * self.spacing_m * px_per_m
        taken: set[int] = set()
        assigned = []
        for det in ordered:
            errors = [(abs(det.center_x_px - p), i) for i, p in enumerate(predicted_px) if i not in taken]
            error_px, index = min(errors, default=(float("inf"), None))
            if index is not None and error_px <= gate_px:
                taken.add(index)
                assigned.append(replace(det, index=index))
            else:
                assigned.append(replace(det, index=None))
        return assigned


class PerceptionStep:
    """Runs the mission's pipeline on a frame and keeps the rope group's estimate between frames."""

    def __init__(self, mission: Mission, pipeline: Pipeline) -> None:
        self.pipeline = pipeline
        self.indexer = RopeIndexer(mission.ropes.count, mission.ropes.spacing_mm / 1000)
        self.last_group: GroupEstimate | None = None

    def __call__(self, frame: Frame, telemetry: Telemetry | None) -> PerceptionResult:
        """Detections, the tracked rope (nearest the image centre), the group's range and offset.

        The ropes hang in one plane, so the group's range is the median of every numbered rope's:
        one rope that reads wrong (a rusty rope is not white to the paper's model) cannot steer the drone.
        """
        found = self.pipeline.find_ropes(frame, telemetry)
        detections = self.indexer.assign(found, frame, self.last_group)
        indexed = [d for d in detections if d.index is not None]
        if not indexed:
            return PerceptionResult(frame.seq, frame.time_s, tuple(detections))
        tracked = min(indexed, key=lambda d: abs(d.center_x_px - frame.intrinsics.cx_px))
        ranged = [(d, self.pipeline.distance_cm(frame, d, telemetry)) for d in indexed]
        ranged = [(d, cm) for d, cm in ranged if cm is not None and cm > 0]
        if not ranged:
            return PerceptionResult(frame.seq, frame.time_s, tuple(detections), tracked=tracked)
        distance_cm = statistics.median(cm for _d, cm in ranged)
        lateral_m = statistics.median(self._group_lateral_m(d, frame, distance_cm / 100) for d, _cm in ranged)
        self.last_group = GroupEstimate(lateral_m, distance_cm / 100)
        return PerceptionResult(frame.seq, frame.time_s, tuple(detections), distance_cm, tracked, lateral_m)

    def _group_lateral_m(self, rope: RopeDetection, frame: Frame, distance_m: float) -> float:
        """The group centre's lateral offset, right of the camera axis, from one numbered rope's pixel offset."""
        assert rope.index is not None
        rope_lateral_m = (rope.center_x_px - frame.intrinsics.cx_px) / frame.intrinsics.fx_px * distance_m
        return rope_lateral_m - self.indexer.rope_offset_m(rope.index)
