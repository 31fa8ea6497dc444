"""Everything report.html shows from a mission file or from plugin output is escaped: a mission or building
called ``<script>...``, a plugin's defect kind and a plugin's error text never appear as markup."""

from __future__ import annotations

import html
import json
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import numpy as np

from mission import hookimpl
from mission.post_flight import inspect_and_report
from mission.record.recorder import FlightRecorder
from mission.record.records import FlightSummary
from mission.load.loader import load_mission_text
from mission.host.pipeline import Pipeline
from mission.host.manager import load_plugins
from mission.post_flight.report_html import render_html
from mission.types import CameraIntrinsics, Defect, Frame, PerceptionResult, RopeDetection, Telemetry
from mission.host.catalogue import plugin_catalogue

SCRIPT = "<script>alert(1)</script>"
IMG = '"><img src=x onerror=alert(2)>'
KIND = "../<b onmouseover=alert(3)>rust"
ERROR = "<iframe src=javascript:alert(4)>"
HOSTILE = (SCRIPT, IMG, KIND, ERROR)
CAMERA = CameraIntrinsics.ardrone_front()
ALLOWED_TAGS = {
    "html", "head", "meta", "title", "style", "body", "p", "table", "tr", "td", "th", "strong", "section", "div",
    "h2", "span", "a", "img", "svg", "rect", "line", "text", "ul", "li", "polyline", "circle",
}


class HostileDefects:
    """A third-party defect plugin whose output is markup."""

    @hookimpl
    def ropescout_detect_defects(self, frame: Frame, detection: RopeDetection, distance_cm: float | None, ropes: Any, options: Any) -> list[Defect]:
        return [Defect(kind=KIND, severity=0.9, box_px=(150, 60, 20, 40))]  # type: ignore[arg-type]


class BrokenDefects:
    """A third-party defect plugin that fails with markup in its message."""

    @hookimpl
    def ropescout_detect_defects(self, frame: Frame, detection: RopeDetection, distance_cm: float | None, ropes: Any, options: Any) -> list[Defect]:
        raise ValueError(ERROR)


MISSION = f"""
mission: {json.dumps(SCRIPT)}
building: {{name: {json.dumps(IMG)}, rope_length_m: 3}}
stages: [takeoff, land, inspect]
pipeline: {{defects: [hostile, broken]}}
"""


class Markup(HTMLParser):
    """Every tag and attribute of a page, and its text."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.tags: list[tuple[str, list[tuple[str, str | None]]]] = []
        self.text: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append((tag, attrs))

    def handle_data(self, data: str) -> None:
        self.text.append(data)


def record_flight(folder: Path, mission_text: str) -> None:
    """A short recorded climb along one bright rope, with an event and a landing reason that are markup."""
    rope = RopeDetection(160.0, 155.0, 165.0, 0.9, (155, 0, 10, 240), index=0, position_class=3)
    with FlightRecorder(folder, mission_text) as recorder:
        for seq in range(6):
            image = np.full((CAMERA.height_px, CAMERA.width_px, 3), 30, np.uint8)
            image[:, 155:165] = 220
            telemetry = Telemetry(seq / 18, True, True, 0.0, 0.0, 0.0, 0.0, 0.0, -0.2, 1.0 + 0.05 * seq, 0.9, 0.01)
            recorder.record_frame(Frame(image, seq / 18, seq, CAMERA), telemetry, PerceptionResult(seq, seq / 18, (rope,), 25.0, tracked=rope))
        recorder.record_event(0.1, f"perception failed on frame 2: ValueError: {ERROR}")
        recorder.finish(FlightSummary(SCRIPT, "incomplete", True, 20.0, 90.0, f"Track up: {IMG}", 1.3))


def assert_no_markup_from(page: str) -> None:
    """The page's tags are the report's own, with no event handlers, and each hostile text shows as text."""
    parser = Markup()
    parser.feed(page)
    assert {tag for tag, _ in parser.tags} <= ALLOWED_TAGS
    assert not [name for _, attrs in parser.tags for name, _ in attrs if name.startswith("on")]
    for hostile in HOSTILE:
        assert hostile not in page
    shown = "".join(parser.text)
    for hostile in (SCRIPT, IMG, ERROR):
        assert hostile in shown


def test_mission_names_plugin_output_and_events_are_escaped_in_report_html(tmp_path: Path) -> None:
    pm = load_plugins()
    pm.register(HostileDefects(), name="hostile")
    pm.register(BrokenDefects(), name="broken")
    mission = load_mission_text(MISSION, tmp_path / "hostile.yaml", plugin_catalogue(pm)).mission
    folder = tmp_path / "flight"
    record_flight(folder, MISSION)
    report = inspect_and_report(folder, folder, mission, Pipeline.from_mission(pm, mission))
    assert [d["kind"] for rope in report["ropes"] for d in rope["defects"]] == [KIND]
    assert any(ERROR in event["what"] and "broken" in event["what"] for event in report["events"])
    page = (folder / "report.html").read_text(encoding="utf-8")
    assert_no_markup_from(page)
    assert KIND in html.unescape(page)
    evidence = report["ropes"][0]["defects"][0]["evidence"]
    assert (folder / evidence).resolve().parent == (folder / "evidence").resolve()  # the kind cannot climb out


def test_every_string_field_of_a_report_is_escaped() -> None:
    rope = {
        "index": IMG, "verdict": SCRIPT, "diameter_mm": {"median": None, "min": None, "min_at_m": None},
        "coverage": {"rope_length_m": 3.0, "inspected_m": 1.0, "fraction": 0.33, "spans_m": [[0.0, 1.0]]},
        "defects": [{"kind": KIND, "from_m": 0.5, "to_m": 0.7, "severity": 0.9, "evidence": IMG, "frames": SCRIPT}],
    }
    report = {
        "mission": SCRIPT, "building": IMG, "outcome": ERROR, "landed": True, "flight_time_s": 10.0,
        "battery_at_landing_pct": 80.0, "landing_reason": ERROR, "ropescout_version": SCRIPT,
        "coverage": {"rope_length_m": 3.0, "inspected_m": 1.0, "fraction": 0.33, "spans_m": [[0.0, 1.0]]},
        "ropes": [rope], "events": [{"t_s": 1.0, "what": ERROR}, {"t_s": 2.0, "what": IMG}],
    }
    assert_no_markup_from(render_html(report))
