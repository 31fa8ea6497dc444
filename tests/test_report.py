"""The report: report.json has the DESIGN.md fields with their types, report.html escapes what it shows,
and evidence images are relative paths that exist."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from mission.record.records import FlightEvent, FlightSummary
from mission.post_flight.evidence import EvidenceSite
from mission.post_flight.inspection import Coverage, DiameterProfile, Finding, Inspection, RopeInspection
from mission.load.mission_file import Mission
from mission.post_flight.report import write_report
from mission.post_flight.verdicts import NOT_INSPECTED, REPLACE, Reason, RopeVerdict, builtin_kinds, mission_broken_wire_limits

NASTY = "<script>alert(1)</script>"
ROPE_LENGTH_M = 10.0


def mission(name: str = "shaft A") -> Mission:
    return Mission.model_validate({
        "mission": name,
        "building": {"rope_length_m": ROPE_LENGTH_M, "name": "Tower & <Annex>"},
        "ropes": {"count": 2},
        "stages": [{"name": "takeoff"}],
    })


def coverage(spans_m: list[tuple[float, float]]) -> Coverage:
    inspected_m = sum(hi - lo for lo, hi in spans_m)
    return Coverage(ROPE_LENGTH_M, spans_m, inspected_m, inspected_m / ROPE_LENGTH_M)


def inspection() -> Inspection:
    frame = np.full((240, 320, 3), 40, np.uint8)
    site = EvidenceSite((150, 100, 10, 30), 150.0, 160.0, 1.0)
    findings = [
        Finding(0, "rust", 4.0, 4.4, 0.7, 5, 120, site, REPLACE, evidence_image=frame),
        Finding(0, "undersize", 6.1, 6.3, 0.09, 3, 180, site, REPLACE, evidence_image=frame),
    ]
    profile = DiameterProfile(9.9, 9.1, 6.2, ((1.0, 9.9), (6.2, 9.1)))
    ropes = [
        RopeInspection(0, RopeVerdict(REPLACE, [(8.0, 10.0)], [Reason(REPLACE, "diameter", f"thin {NASTY}", 6.2)]),
                       coverage([(0.0, 8.0)]), profile, findings),
        RopeInspection(1, RopeVerdict(NOT_INSPECTED, [(2.0, 10.0)]), coverage([(0.0, 2.0)]), DiameterProfile(), []),
    ]
    events = [FlightEvent(30.0, f"defect plugin {NASTY} failed on frame 3: ValueError: x")]
    return Inspection(coverage([(0.0, 8.0)]), ropes, events, 100.0, 55.0, builtin_kinds(mission()), mission_broken_wire_limits(mission()))


SUMMARY = FlightSummary("shaft A", "complete", True, 412.5, 61.0, "mission complete", 8.1)


def test_report_json_has_every_design_field_with_its_type(tmp_path: Path) -> None:
    written = write_report(tmp_path, mission(), SUMMARY, inspection(), [FlightEvent(1.0, "took off"), {"t_s": 40.0, "what": "landed"}])
    report = json.loads((tmp_path / "report.json").read_text())
    assert report == written
    top = {"mission": str, "outcome": str, "landed": bool, "flight_time_s": float, "battery_at_landing_pct": float,
           "landing_reason": str, "coverage": dict, "ropes": list, "events": list}
    for key, kind in top.items():
        assert isinstance(report[key], kind), key
    assert report["outcome"] in ("complete", "incomplete", "unsafe")
    assert {k: type(v) for k, v in report["coverage"].items() if k != "spans_m"} == {"rope_length_m": float, "inspected_m": float, "fraction": float}
    assert [r["index"] for r in report["ropes"]] == [0, 1]
    for rope in report["ropes"]:
        assert isinstance(rope["index"], int) and rope["verdict"] in ("ok", "monitor", "replace", "not inspected")
        assert set(rope["diameter_mm"]) >= {"median", "min", "min_at_m"}
        assert all(rope["diameter_mm"][k] is None or isinstance(rope["diameter_mm"][k], float) for k in ("median", "min", "min_at_m"))
        assert all(isinstance(h, float) and isinstance(mm, float) for h, mm in rope["diameter_mm"]["profile"])
        for defect in rope["defects"]:
            assert defect["kind"] in ("rust", "rouge", "undersize", "broken_wire")
            assert defect["severity_text"] and defect["verdict"] in ("ok", "monitor", "replace")
            assert all(isinstance(defect[k], float) for k in ("from_m", "to_m", "severity"))
            assert isinstance(defect["evidence"], str)
    assert {k: report["ropes"][1]["diameter_mm"][k] for k in ("median", "min", "min_at_m")} == {"median": None, "min": None, "min_at_m": None}
    assert [(e["t_s"], e["what"][:11]) for e in report["events"]] == [(1.0, "took off"), (30.0, "defect plug"), (40.0, "landed")]


def test_evidence_paths_are_relative_and_exist(tmp_path: Path) -> None:
    report = write_report(tmp_path / "out", mission(), SUMMARY, inspection(), [])
    paths = [d["evidence"] for r in report["ropes"] for d in r["defects"]]
    frames = [d["evidence_frame"] for r in report["ropes"] for d in r["defects"]]
    assert len(paths) == 2 and len(set(paths)) == 2 and len(set(frames)) == 2
    page = (tmp_path / "out" / "report.html").read_text()
    for path, frame in zip(paths, frames):
        assert not Path(path).is_absolute() and path.startswith("evidence/") and path.endswith(".png")
        crop, whole = cv2.imread(str(tmp_path / "out" / path)), cv2.imread(str(tmp_path / "out" / frame))
        assert crop is not None and crop.shape[0] > 200 and crop.shape[1] < whole.shape[1]  # an enlarged crop of the rope
        assert whole.shape[:2] == (480, 640)  # the whole frame, twice its size
        assert f'src="{path}"' in page and f'href="{frame}"' in page


def test_html_escapes_mission_and_plugin_strings(tmp_path: Path) -> None:
    summary = FlightSummary(NASTY, "incomplete", True, 100.0, 12.0, "battery <low>", 3.0)
    write_report(tmp_path, mission(NASTY), summary, inspection(), [FlightEvent(2.0, "<b>gust</b>")])
    page = (tmp_path / "report.html").read_text()
    assert "<script>" not in page and "<b>gust" not in page and "<low>" not in page and "<Annex>" not in page
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in page and "battery &lt;low&gt;" in page
    assert "<svg" in page and page.count('class="rope"') == 2  # one strip per rope
    assert "Flight incomplete" in page and "Replace rope 1; rope 2 not inspected above 2.0 m" in page
    assert json.loads((tmp_path / "report.json").read_text())["mission"] == NASTY


def test_a_killed_flight_is_reported_unsafe(tmp_path: Path) -> None:
    report = write_report(tmp_path, mission(), None, inspection(), [])
    assert report["outcome"] == "unsafe" and report["landed"] is False
    assert report["landing_reason"] == "flight record ended without landing"
    assert report["flight_time_s"] == pytest.approx(100.0) and report["battery_at_landing_pct"] == pytest.approx(55.0)
    assert "Flight unsafe" in (tmp_path / "report.html").read_text() and report["headline"].startswith("Drone not landed safely")


def test_no_temporary_files_are_left_behind(tmp_path: Path) -> None:
    write_report(tmp_path, mission(), SUMMARY, inspection(), [])
    leftovers = [p.name for p in tmp_path.rglob("*") if p.name.endswith(".tmp")]
    assert leftovers == [] and (tmp_path / "report.json").is_file() and (tmp_path / "report.html").is_file()


def test_a_rope_measured_too_sparsely_for_a_profile_is_reported_not_crashed_on(tmp_path: Path) -> None:
    """A 40 cm stand-off gave each rope a median diameter but never three readings at one height, so no
    smallest point: the HTML said 'smallest None' with a TypeError and the report was half-written."""
    sparse = inspection()
    sparse.ropes[1] = RopeInspection(1, RopeVerdict(NOT_INSPECTED, [(2.0, 10.0)]), coverage([(0.0, 2.0)]), DiameterProfile(11.8), [])
    report = write_report(tmp_path, mission(), SUMMARY, sparse, [])
    assert report["ropes"][1]["diameter_mm"]["median"] == 11.8 and report["ropes"][1]["diameter_mm"]["min"] is None
    assert "median 11.80 mm; too few readings at any one height" in (tmp_path / "report.html").read_text()


def test_the_stretches_whose_diameter_was_not_gauged_are_reported(tmp_path: Path) -> None:
    """A rope filmed all the way up may still have its diameter read over part of it only (filmed too narrow
    where gusts widened the stand-off): the engineer must see where a thin section could have gone unseen."""
    report = write_report(tmp_path, mission(), SUMMARY, inspection(), [])
    gauged_rope, unmeasured_rope = report["ropes"]
    assert gauged_rope["diameter_mm"]["ungauged_m"] == [[0.0, 0.9], [1.1, 6.1], [6.3, ROPE_LENGTH_M]]
    assert unmeasured_rope["diameter_mm"]["ungauged_m"] == [[0.0, ROPE_LENGTH_M]]
    page = (tmp_path / "report.html").read_text()
    assert "at 6.20 m. Not gauged below 0.9 m, over 1.1 to 6.1 m and above 6.3 m." in page
    assert "Diameter: not measured." in page
