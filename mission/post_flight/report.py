"""The flight report: ``report.json`` (the DESIGN.md contract) and ``report.html`` for the technician,
with each finding's evidence crop under ``evidence/``. Every file is written atomically.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from typing import Any, Iterable, Mapping

import cv2

from mission import __version__
from mission.record.records import FlightEvent, FlightSummary
from mission.record.jsonio import json_safe, json_text, write_atomic
from mission.post_flight.inspection import Coverage, Finding, Inspection, RopeInspection
from mission.load.mission_file import Mission
from mission.post_flight.report_html import render_html
from mission.types import RopeConstruction

REPORT_JSON = "report.json"
REPORT_HTML = "report.html"
EVIDENCE_DIR = "evidence"
KILLED_REASON = "flight record ended without landing"


def header_dict(mission: Mission, summary: FlightSummary | None, inspection: Inspection) -> dict[str, Any]:
    """How the flight ended; a flight killed before ``finish()`` is unsafe and not landed."""
    if summary is None:
        return {
            "mission": mission.mission,
            "outcome": "unsafe",
            "landed": False,
            "flight_time_s": inspection.recorded_s,
            "battery_at_landing_pct": inspection.last_battery_pct,
            "landing_reason": KILLED_REASON,
            "max_height_m": None,
        }
    return dataclasses.asdict(summary)


def coverage_dict(coverage: Coverage) -> dict[str, Any]:
    """The report form of a coverage (``spans_m`` is an extra for the HTML strip)."""
    return {
        "rope_length_m": coverage.rope_length_m,
        "inspected_m": coverage.inspected_m,
        "fraction": coverage.fraction,
        "spans_m": [list(span) for span in coverage.spans_m],
    }


def write_evidence_png(out_dir: Path, finding: Finding, ordinal: int) -> str:
    """Save a finding's evidence crop as a PNG under ``evidence/``; returns its path relative to ``out_dir``."""
    kind = re.sub(r"[^A-Za-z0-9_-]+", "-", finding.kind)  # a plugin's kind must not name another folder
    relative = f"{EVIDENCE_DIR}/rope{finding.rope}_{kind}_{ordinal:02d}_{finding.from_m:.2f}m.png"
    ok, png = cv2.imencode(".png", finding.evidence_image)
    if not ok:
        raise ValueError(f"evidence of frame {finding.evidence_seq} could not be encoded as PNG")
    write_atomic(out_dir / relative, png.tobytes())
    return relative


def rope_dict(out_dir: Path, rope: RopeInspection) -> dict[str, Any]:
    """One entry of the report's ``ropes``, writing its evidence crops."""
    return {
        "index": rope.index,
        "verdict": rope.verdict,
        "diameter_mm": {"median": rope.diameter.median_mm, "min": rope.diameter.min_mm, "min_at_m": rope.diameter.min_at_m},
        "defects": [
            {
                "kind": finding.kind,
                "from_m": finding.from_m,
                "to_m": finding.to_m,
                "severity": finding.severity,
                "evidence": write_evidence_png(out_dir, finding, ordinal),
                "frames": finding.frames,
                "evidence_seq": finding.evidence_seq,
            }
            for ordinal, finding in enumerate(rope.findings)
        ],
        "coverage": coverage_dict(rope.coverage),
    }


def construction_dict(mission: Mission, construction: RopeConstruction | None) -> dict[str, Any]:
    """What the flight measured of the ropes' lay beside what the mission states (a lay lengthened against the
    nominal is a discard sign, ISO 4309); nulls where nothing was measured or stated."""
    stated = mission.ropes.model_fields_set
    measured = construction or RopeConstruction()
    return {
        "stated_lay_length_mm": mission.ropes.lay_length_mm if "lay_length_mm" in stated else None,
        "stated_strands": mission.ropes.strands if "strands" in stated else None,
        "measured_strand_pitch_mm": measured.strand_pitch_mm, "measured_strand_pitch_sigma_mm": measured.strand_pitch_sigma_mm,
        "measured_lay_length_mm": measured.lay_length_mm, "measured_lay_length_sigma_mm": measured.lay_length_sigma_mm,
        "measurements": measured.measurements,
    }


def event_dict(event: FlightEvent | Mapping[str, Any]) -> dict[str, Any]:
    """``{"t_s", "what"}`` of a FlightEvent or of an events.jsonl row."""
    if isinstance(event, FlightEvent):
        return {"t_s": event.t_s, "what": event.what}
    return {"t_s": float(event["t_s"]), "what": str(event["what"])}


def write_report(
    out_dir: Path,
    mission: Mission,
    summary: FlightSummary | None,
    inspection: Inspection,
    events: Iterable[FlightEvent | Mapping[str, Any]],
) -> dict[str, Any]:
    """Write report.json, report.html and the evidence crops into ``out_dir``; returns the report.json content.

    ``events`` are the flight's own (``FlightRecording.events()``); the inspection's events are added to them.
    """
    out_dir = Path(out_dir)
    (out_dir / EVIDENCE_DIR).mkdir(parents=True, exist_ok=True)
    all_events = [event_dict(e) for e in events] + [event_dict(e) for e in inspection.events]
    report: dict[str, Any] = json_safe({
        **header_dict(mission, summary, inspection),
        "coverage": coverage_dict(inspection.coverage),
        "ropes": [rope_dict(out_dir, rope) for rope in inspection.ropes],
        "events": sorted(all_events, key=lambda e: e["t_s"]),
        "building": mission.building.name,
        "ropescout_version": __version__,
        "rope_construction": construction_dict(mission, inspection.construction),
    })
    write_atomic(out_dir / REPORT_JSON, json_text(report, indent=2) + "\n")
    write_atomic(out_dir / REPORT_HTML, render_html(report))
    return report
