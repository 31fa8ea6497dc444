"""Post-flight inspection on a recorded flight with a fake defect detector whose truth is known."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from mission.record.recorder import FlightRecorder
from mission.record.records import FlightSummary
from mission.record.recording import FlightRecording
from mission.post_flight.inspection import (
    Finding,
    Inspection,
    box_span_m,
    coverage_of,
    inspect_flight,
    merge_spans_m,
)
from mission.load.mission_file import Mission
from mission.host.pipeline import Pipeline
from mission.tree.post_flight_nodes import measured_construction
from mission.types import (CameraIntrinsics, Defect, DefectKindSpec, ExtentRule, Frame, PerceptionResult, Reading, RopeConstruction, RopeDetection,
                           Telemetry, TrustEnvelope)

# fy = 2 * cy, so a frame taken from 0.4 m sees the rope over its height +- 0.2 m
CAMERA = CameraIntrinsics(320, 240, 200.0, 240.0, 160.0, 120.0)
DISTANCE_M = 0.4
ROPE_LENGTH_M = 8.0
RUST_M = (4.0, 4.4)  # the rust on rope 1
BLIP_M = 2.0  # a one-frame false alarm on rope 2
THIN_AT_M = {2.9: 9.0, 3.0: 9.0, 3.1: 9.2}  # rope 0 measures thin here (reference 10 mm, 6 % limit: 9.4 mm)
NOISY_AT_M = 4.5  # one frame reads rope 0 at 8 mm: one reading is noise, not a thin rope

# (height, ropes in view): 1.0 .. 5.0 m with ropes 0-2, then two frames with ropes 0, 1 and 3 higher up
PLAN = [(round(1.0 + 0.1 * i, 3), (0, 1, 2)) for i in range(41)] + [(7.0, (0, 1, 3)), (7.9, (0, 1))]


def mission(**inspection: float) -> Mission:
    return Mission.model_validate({
        "mission": "shaft A",
        "building": {"rope_length_m": ROPE_LENGTH_M},
        "ropes": {"count": 4},
        "stages": [{"name": "takeoff"}],
        "inspection": inspection,
    })


def rope_detection(index: int) -> RopeDetection:
    x = 60 + 60 * index
    return RopeDetection(x + 5.0, float(x), x + 10.0, 0.9, (x, 0, 10, 240), index=index)


def record_plan(folder: Path, plan: list[tuple[float, tuple[int, ...]]], summary: FlightSummary | None = None) -> FlightRecording:
    """A flight folder of one grey frame per ``(height, ropes in view)`` of ``plan``, closed with ``summary`` if given."""
    with FlightRecorder(folder, "mission: shaft A\n") as recorder:
        for seq, (height_m, ropes) in enumerate(plan):
            t_s = float(seq)
            image = np.full((240, 320, 3), 90, np.uint8)
            detections = tuple(rope_detection(i) for i in ropes)
            telemetry = Telemetry(t_s, True, True, 0, 0, 0, 0, 0, 0, height_m, 0.8 - 0.01 * seq, 0.0)
            result = PerceptionResult(seq, t_s, detections, distance_cm=DISTANCE_M * 100, tracked=detections[0])
            recorder.record_frame(Frame(image, t_s, seq, CAMERA), telemetry, result)
        if summary is not None:
            recorder.finish(summary)
    return FlightRecording.open(folder)


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> FlightRecording:
    return record_plan(tmp_path_factory.mktemp("flights") / "flight", PLAN)


def rows_of_m(low_m: float, high_m: float, height_m: float) -> tuple[int, int]:
    """Image rows (top, bottom) where heights low..high appear in a frame taken at ``height_m``."""
    def row(z_m: float) -> int:
        return round(CAMERA.cy_px - (z_m - height_m) * CAMERA.fy_px / DISTANCE_M)
    return row(high_m), row(low_m)


class FakeDetector:
    """Pipeline-like: rust on rope 1 over RUST_M, a blip on rope 2, and diameters (thin at THIN_AT_M) on rope 0."""

    defect_kinds = ()

    def defects(self, frame: Frame, detection: RopeDetection, distance_cm: float | None,
                detections: Sequence[RopeDetection] = ()) -> list[Defect]:
        assert distance_cm == pytest.approx(DISTANCE_M * 100) and frame.image.shape == (240, 320, 3)
        height_m = PLAN[frame.seq][0]
        view_low_m, view_high_m = height_m - DISTANCE_M / 2, height_m + DISTANCE_M / 2
        if detection.index == 1:
            low_m, high_m = max(RUST_M[0], view_low_m), min(RUST_M[1], view_high_m)
            if high_m - low_m > 0.01:
                top, bottom = rows_of_m(low_m, high_m, height_m)
                return [Defect("rust", 0.7, box_px=(int(detection.left_px), top, 10, bottom - top))]
        if detection.index == 2 and height_m == BLIP_M:
            return [Defect("rust", 0.9, box_px=(int(detection.left_px), 110, 10, 20))]
        return []

    def diameter_mm(self, frame: Frame, detection: RopeDetection, distance_cm: float | None,
                    detections: Sequence[RopeDetection] = ()) -> float | None:
        height_m = PLAN[frame.seq][0]
        if detection.index != 0:
            return None
        return 8.0 if height_m == NOISY_AT_M else THIN_AT_M.get(height_m, 10.0)

    def defect_sources(self) -> list[tuple[str, "FakeDetector"]]:
        return [(type(self).__name__, self)]


def test_a_rust_patch_becomes_one_finding_at_its_height(recording: FlightRecording) -> None:
    inspection = inspect_flight(recording, mission(), FakeDetector())
    rust = [f for rope in inspection.ropes for f in rope.findings if f.kind == "rust"]
    assert len(rust) == 1
    finding = rust[0]
    assert finding.rope == 1
    assert finding.from_m == pytest.approx(RUST_M[0], abs=0.2) and finding.to_m == pytest.approx(RUST_M[1], abs=0.2)
    assert finding.frames == 7 and finding.severity == pytest.approx(0.7)
    assert finding.site.rope_left_px == 120 and finding.site.box_px[0] == 120  # the evidence is on rope 1, boxed
    assert finding.verdict == "replace"  # 0.7 over about 40 diameters: heavy and long enough to discard


def test_min_frames_drops_a_one_frame_blip(recording: FlightRecording) -> None:
    def rope_2_rust(inspection: Inspection) -> list[Finding]:
        return [f for f in inspection.ropes[2].findings if f.kind == "rust"]

    assert rope_2_rust(inspect_flight(recording, mission(min_frames=2, min_frame_share=0), FakeDetector())) == []
    (blip,) = rope_2_rust(inspect_flight(recording, mission(min_frames=1, min_frame_share=0), FakeDetector()))
    assert blip.from_m == pytest.approx(BLIP_M, abs=0.05)


class Flicker(FakeDetector):
    """Pipeline-like: the rust on rope 1 reported only in every third frame (a misreading of the colour, as the
    default set's rouge beside the rust in the dim gusts-30m shaft: 2 of the 24 frames that looked there)."""

    def defects(self, frame: Frame, detection: RopeDetection, distance_cm: float | None,
                detections: Sequence[RopeDetection] = ()) -> list[Defect]:
        return super().defects(frame, detection, distance_cm, detections) if frame.seq % 3 == 0 else []


def test_a_finding_in_a_few_of_the_frames_that_looked_at_it_is_dropped(recording: FlightRecording) -> None:
    def rope_1_rust(inspection: Inspection) -> list[Finding]:
        return [f for f in inspection.ropes[1].findings if f.kind == "rust"]

    assert rope_1_rust(inspect_flight(recording, mission(), Flicker())) == []  # 2 of the 9 frames that looked: under 0.3
    (kept,) = rope_1_rust(inspect_flight(recording, mission(min_frame_share=0.2), Flicker()))
    assert kept.frames == 2
    (steady,) = rope_1_rust(inspect_flight(recording, mission(), FakeDetector()))  # every frame that saw it
    assert steady.frames == 7


class TwoSpots(FakeDetector):
    """Pipeline-like: two small rust spots on rope 1, at 1.0 m and 1.4 m (0.38 m apart)."""

    def defects(self, frame: Frame, detection: RopeDetection, distance_cm: float | None,
                detections: Sequence[RopeDetection] = ()) -> list[Defect]:
        if detection.index == 1 and PLAN[frame.seq][0] in (1.0, 1.4):
            return [Defect("rust", 0.4, box_px=(int(detection.left_px), 118, 10, 4))]
        return []

    def diameter_mm(self, frame: Frame, detection: RopeDetection, distance_cm: float | None,
                    detections: Sequence[RopeDetection] = ()) -> float | None:
        return None


@pytest.mark.parametrize(("merge_gap_m", "spans_m"), [(0.3, [(1.0, 1.0), (1.4, 1.4)]), (0.5, [(1.0, 1.4)])])
def test_merge_gap_joins_findings_closer_than_it(recording: FlightRecording, merge_gap_m: float, spans_m: list) -> None:
    inspection = inspect_flight(recording, mission(merge_gap_m=merge_gap_m, min_frames=1, min_frame_share=0), TwoSpots())
    found = [(f.from_m, f.to_m) for f in inspection.ropes[1].findings]
    assert found == [pytest.approx(span, abs=0.01) for span in spans_m]


class HueSplit(FakeDetector):
    """Pipeline-like, rope 1: a patch at 2.0-2.6 m read rouge in even frames and rust in the odd ones below 2.45 m,
    as a patch near the hue boundary between them is; and rust at 3.5-3.7 m beside rouge at 3.9-4.1 m."""

    def defects(self, frame: Frame, detection: RopeDetection, distance_cm: float | None,
                detections: Sequence[RopeDetection] = ()) -> list[Defect]:
        height_m = PLAN[frame.seq][0]
        box = (int(detection.left_px), 118, 10, 4)
        if detection.index != 1:
            return []
        if 2.0 <= height_m <= 2.6:
            return [Defect("rouge" if frame.seq % 2 == 0 or height_m > 2.45 else "rust", 0.6, box_px=box)]
        if 3.5 <= height_m <= 3.7 or 3.9 <= height_m <= 4.1:
            return [Defect("rust" if height_m < 3.8 else "rouge", 0.6, box_px=box)]
        return []

    def diameter_mm(self, frame: Frame, detection: RopeDetection, distance_cm: float | None,
                    detections: Sequence[RopeDetection] = ()) -> float | None:
        return None


def test_a_patch_read_rust_in_some_frames_and_rouge_in_others_is_one_finding_of_the_kind_more_frames_saw(
        recording: FlightRecording) -> None:
    inspection = inspect_flight(recording, mission(min_frames=1, min_frame_share=0), HueSplit())
    found = [(f.kind, f.from_m, f.to_m) for f in inspection.ropes[1].findings]
    assert found == [("rouge", pytest.approx(2.0, abs=0.01), pytest.approx(2.6, abs=0.01)),
                     ("rust", pytest.approx(3.5, abs=0.01), pytest.approx(3.7, abs=0.01)),
                     ("rouge", pytest.approx(3.9, abs=0.01), pytest.approx(4.1, abs=0.01))]


def test_coverage_is_the_union_of_views_within_the_rope(recording: FlightRecording) -> None:
    inspection = inspect_flight(recording, mission(), FakeDetector())
    # [0.8, 5.2] + [6.8, 7.2] + [7.7, 8.1] clipped to 8.0
    assert inspection.coverage.inspected_m == pytest.approx(4.4 + 0.4 + 0.3)
    assert inspection.coverage.fraction == pytest.approx(5.1 / ROPE_LENGTH_M)
    assert [r.coverage.inspected_m for r in inspection.ropes] == pytest.approx([5.1, 5.1, 4.4, 0.4])
    assert inspection.recorded_s == pytest.approx(len(PLAN) - 1)
    assert inspection.last_battery_pct == pytest.approx(100 * (0.8 - 0.01 * (len(PLAN) - 1)))


def test_each_rope_gets_its_verdict_and_diameter(recording: FlightRecording) -> None:
    inspection = inspect_flight(recording, mission(), FakeDetector())
    assert [r.verdict.verdict for r in inspection.ropes] == ["replace", "replace", "not inspected", "not inspected"]
    rope_0 = inspection.ropes[0]
    (thin,) = rope_0.findings  # 10 mm readings are measurements, and the one 8 mm reading is noise
    assert thin.kind == "undersize" and (thin.from_m, thin.to_m) == pytest.approx((2.9, 3.1), abs=0.06)
    assert thin.severity == pytest.approx(0.1)
    assert rope_0.diameter.median_mm == pytest.approx(10.0)
    assert rope_0.diameter.min_mm == pytest.approx(9.0)
    assert thin.from_m <= rope_0.diameter.min_at_m <= thin.to_m  # the smallest diameter is where the finding is
    assert inspection.ropes[2].diameter.median_mm is None


def test_rope_nobody_saw_is_not_inspected_over_the_stretches_missed(recording: FlightRecording) -> None:
    rope_2 = inspect_flight(recording, mission(), FakeDetector()).ropes[2]
    assert rope_2.findings == [] and rope_2.verdict.verdict == "not inspected"
    assert rope_2.verdict.unseen_m == [(0.0, 0.8), (5.2, 8.0)]
    assert rope_2.verdict.text == "not inspected over 0.0 to 0.8 m and over 5.2 to 8.0 m"


class Kinks(FakeDetector):
    """Pipeline-like: a plugin's own kind, 'kink', on rope 1 at 2 m."""

    def defects(self, frame: Frame, detection: RopeDetection, distance_cm: float | None,
                detections: Sequence[RopeDetection] = ()) -> list[Defect]:
        if detection.index == 1 and abs(PLAN[frame.seq][0] - 2.0) < 0.15:
            return [Defect("kink", 0.9, box_px=(int(detection.left_px), 110, 10, 20))]
        return []


def test_an_unregistered_kind_is_an_event_and_asks_to_monitor(recording: FlightRecording) -> None:
    inspection = inspect_flight(recording, mission(), Kinks())
    assert any("'kink'" in event.what and "no plugin registers" in event.what for event in inspection.events)
    (kink,) = inspection.ropes[1].findings
    assert kink.verdict == "monitor" and any(reason.criterion == "kink" for reason in inspection.ropes[1].verdict.reasons)


def test_a_registered_kind_is_judged_by_its_own_rule(recording: FlightRecording) -> None:
    kinks = Kinks()
    kinks.defect_kinds = (DefectKindSpec("kink", "kink", "#00aa88", ExtentRule(replace_severity=0.5)),)
    inspection = inspect_flight(recording, mission(), kinks)
    assert not any("kink" in event.what for event in inspection.events)
    assert inspection.ropes[1].findings[0].verdict == "replace" and inspection.ropes[1].verdict.verdict == "replace"


def test_the_inspection_is_told_what_flight_json_says_the_flight_measured_of_the_ropes(tmp_path: Path) -> None:
    """The ropes' measured construction reaches the inspection's plugins from the flight's record, not from a
    memory of the flight, and the report gives that construction."""
    measured = RopeConstruction(8.12, 0.02, None, None, None, 400)
    summary = FlightSummary("shaft A", "complete", True, 5.0, 80.0, "mission complete", 1.4, measured)
    recording = record_plan(tmp_path / "flight", PLAN[:5], summary)
    told = []

    class Told(FakeDetector):
        def told_measured(self, construction: RopeConstruction | None) -> "Told":
            told.append(construction)
            return self

    inspection = inspect_flight(recording, mission(), Told())
    assert told == [measured] and inspection.construction == measured


@pytest.mark.parametrize("answer", [ZeroDivisionError("no pitch"), {"strand_pitch_mm": 8.1}])
def test_a_distance_plugin_that_cannot_say_its_rope_construction_is_an_event_not_a_lost_record(answer) -> None:
    """Closing the flight's record asks the distance plugin what it measured; a plugin that raises, or answers
    anything but a ``RopeConstruction``, is an event and the record is closed without it."""
    events: list[str] = []

    class Plugins:
        def rope_construction(self):
            if isinstance(answer, Exception):
                raise answer
            return answer

    ctx = SimpleNamespace(event=events.append)
    assert measured_construction(ctx, Plugins()) is None  # type: ignore[arg-type]
    assert len(events) == 1 and "rope construction failed" in events[0]


def test_geometry_rows_above_centre_are_higher() -> None:
    low_m, high_m = box_span_m((0, 0, 10, 60), 3.0, 0.4, CAMERA)  # the top quarter of the image
    assert (low_m, high_m) == pytest.approx((3.1, 3.2))
    assert box_span_m((0, 0, 10, 60), 3.0, None, CAMERA) == (3.0, 3.0)


def test_span_union_and_clipping() -> None:
    assert merge_spans_m([(2, 3), (0, 1), (0.5, 1.5)]) == [(0, 1.5), (2, 3)]
    assert merge_spans_m([(0, 1), (1.2, 2)], gap_m=0.3) == [(0, 2)]
    coverage = coverage_of([(-1, 1), (3, 5), (4, 12)], 10.0)
    assert coverage.spans_m == [(0, 1), (3, 10)] and coverage.inspected_m == 8 and coverage.fraction == 0.8
    assert coverage_of([], 10.0).inspected_m == 0


def test_a_failing_plugin_is_reported_once_and_the_others_go_on(recording: FlightRecording) -> None:
    fake = FakeDetector()

    def broken(**_kwargs: object) -> list[list[Defect]]:
        raise ZeroDivisionError("division by zero")

    def working(frame: Frame, detection: RopeDetection, distance_cm: float | None, **_kwargs: object) -> list[list[Defect]]:
        return [fake.defects(frame, detection, distance_cm)]

    pipeline = Pipeline(
        name="broken+fake",
        recognise=lambda **_: [],
        distance=lambda **_: None,
        diameter=lambda frame, detection, distance_cm, **_kwargs: fake.diameter_mm(frame, detection, distance_cm),
        defect_callers=[("broken", broken, None), ("fake", working, None)],
        recognition_options=None,
        distance_options=None,
        diameter_options=None,
    )
    inspection = inspect_flight(recording, mission(), pipeline)
    assert [e.what for e in inspection.events] == ["defect plugin broken failed on frame 0: ZeroDivisionError: division by zero"]
    assert [r.verdict.verdict for r in inspection.ropes] == ["replace", "replace", "not inspected", "not inspected"]


def test_a_detector_that_returns_dicts_is_an_event_and_the_others_findings_stand(recording: FlightRecording) -> None:
    """Issue 10: a defect detector returning a dict instead of a Defect crashed the whole inspection."""
    fake = FakeDetector()

    def dicts(**_kwargs: object) -> list[list[dict]]:
        return [[{"kind": "rust", "severity": 0.5}]]

    def working(frame: Frame, detection: RopeDetection, distance_cm: float | None, **_kwargs: object) -> list[list[Defect]]:
        return [fake.defects(frame, detection, distance_cm)]

    pipeline = Pipeline(
        name="dicts+fake",
        recognise=lambda **_: [],
        distance=lambda **_: None,
        diameter=lambda frame, detection, distance_cm, **_kwargs: "10 mm",  # not a number either
        defect_callers=[("dicts", dicts, None), ("fake", working, None)],
        recognition_options=None,
        distance_options=None,
        diameter_options=None,
    )
    inspection = inspect_flight(recording, mission(), pipeline)
    events = [e.what for e in inspection.events]
    assert any(e.startswith("defect plugin dicts failed on frame 0: TypeError: returned dict") and "not a mission.api.Defect" in e
               for e in events)
    assert any(e.startswith("defect plugin diameter failed on frame 0: TypeError: returned str") for e in events)
    assert inspection.ropes[1].verdict.verdict == "replace"  # the working detector's rust on rope 1 stands


def test_a_failing_pipeline_like_object_does_not_stop_the_inspection(recording: FlightRecording) -> None:
    class Exploding(FakeDetector):
        def defects(self, frame: Frame, detection: RopeDetection, distance_cm: float | None,
                detections: Sequence[RopeDetection] = ()) -> list[Defect]:
            raise RuntimeError("boom")

        def diameter_mm(self, frame: Frame, detection: RopeDetection, distance_cm: float | None,
                    detections: Sequence[RopeDetection] = ()) -> float | None:
            return None

    inspection = inspect_flight(recording, mission(), Exploding())
    assert [e.what for e in inspection.events] == ["defect plugin Exploding failed on frame 0: RuntimeError: boom"]
    assert inspection.coverage.inspected_m == pytest.approx(5.1)


def test_the_detectors_and_the_diameter_are_told_every_rope_the_frame_recorded(recording: FlightRecording) -> None:
    """A plugin may find the frame's ropes where the flight recorded them (ranging needs the neighbours): each
    call about one rope is told all of the frame's, that rope among them."""
    told: list[tuple[str, int, int | None, list[int | None]]] = []

    class Listening(FakeDetector):
        def defects(self, frame: Frame, detection: RopeDetection, distance_cm: float | None,
                    detections: Sequence[RopeDetection] = ()) -> list[Defect]:
            told.append(("defects", frame.seq, detection.index, [d.index for d in detections]))
            assert detection in detections
            return []

        def diameter_mm(self, frame: Frame, detection: RopeDetection, distance_cm: float | None,
                        detections: Sequence[RopeDetection] = ()) -> float | None:
            told.append(("diameter", frame.seq, detection.index, [d.index for d in detections]))
            return None

    inspect_flight(recording, mission(), Listening())
    assert {kind for kind, *_ in told} == {"defects", "diameter"}
    assert all(ropes == list(PLAN[seq][1]) for _kind, seq, _rope, ropes in told)


def test_a_flight_without_frames_inspects_nothing(tmp_path: Path) -> None:
    FlightRecorder(tmp_path / "empty", "mission: x\n").close()
    inspection = inspect_flight(FlightRecording.open(tmp_path / "empty"), mission(), FakeDetector())
    assert inspection.coverage.inspected_m == 0 and inspection.recorded_s == 0 and inspection.last_battery_pct is None
    assert {r.verdict.verdict for r in inspection.ropes} == {"not inspected"}


class NarrowAbove:
    """Pipeline-like, rope 0 only: 10 mm where it is filmed wide enough to gauge, 6 % thin and loose where it is not
    (the trusted width is 6.5 px; 10 mm shows 6.7 px at 30 cm, 5 px at 40), and 10 % thinner still over ``THIN_M``."""

    THIN_M = (3.4, 4.2)
    defect_kinds = ()

    def __init__(self, heights_m: list[float]) -> None:
        self.heights_m = heights_m
        self.rng = np.random.default_rng(1)

    def defects(self, frame, detection, distance_cm, detections=()) -> list[Defect]:
        return []

    def defect_sources(self) -> list[tuple[str, "NarrowAbove"]]:
        return [(type(self).__name__, self)]

    def trust(self) -> TrustEnvelope:
        return TrustEnvelope(min_width_px=6.5, max_relative_sigma=0.08)

    def diameter_reading(self, frame, detection, distance_cm, detections=()) -> Reading:
        height_m = self.heights_m[frame.seq]
        thin = 0.9 if self.THIN_M[0] <= height_m <= self.THIN_M[1] else 1.0
        loose = distance_cm > 35
        mm = 10.0 * (0.94 if loose else 1.0) * thin * (1 + 0.02 * self.rng.standard_normal())
        return Reading(mm, (0.09 if loose else 0.02) * mm)

    diameter_mm = diameter_reading


def test_a_thin_section_filmed_too_narrow_above_gauged_rope_is_compared_with_the_gauged_rope_below(tmp_path: Path) -> None:
    """Campaign seed 98: a 10 % section on a rope filmed too narrow to gauge from 3 m up, and gauged below, had no
    loose rope below it to be judged against, and was missed. The gauged readings are rope either side too."""
    heights_m = [round(0.5 + 0.02 * i, 2) for i in range(376)]  # 0.5 to 8 m, one frame per 2 cm
    with FlightRecorder(tmp_path / "flight", "mission: shaft A\n") as recorder:
        for seq, height_m in enumerate(heights_m):
            distance_cm = 30.0 if height_m < 3.0 else 40.0
            telemetry = Telemetry(float(seq), True, True, 0, 0, 0, 0, 0, 0, height_m, 0.8, 0.0)
            detection = RopeDetection(160.0, 155.0, 165.0, 0.9, (155, 0, 10, 240), index=0)
            result = PerceptionResult(seq, float(seq), (detection,), distance_cm=distance_cm, tracked=detection)
            recorder.record_frame(Frame(np.full((240, 320, 3), 90, np.uint8), float(seq), seq, CAMERA), telemetry, result)
    inspection = inspect_flight(FlightRecording.open(tmp_path / "flight"), mission(), NarrowAbove(heights_m))
    (thin,) = [f for f in inspection.ropes[0].findings if f.kind == "undersize"]
    assert thin.local and thin.from_m == pytest.approx(3.4, abs=0.15) and thin.to_m == pytest.approx(4.2, abs=0.15)
