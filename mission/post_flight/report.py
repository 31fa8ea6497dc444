"""The flight report: ``report.json`` (a superset of the DESIGN.md contract) and ``report.html`` for the engineer who
signs it, with each finding's evidence under ``evidence/``: a crop of the rope with the defect boxed and a mm scale,
and the whole frame it links to. Every file is written atomically.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterable, Mapping

import cv2
import numpy as np

from mission import __version__
from mission.post_flight.evidence import full_frame, rope_crop
from mission.post_flight.history import history_of
from mission.record.records import FlightEvent, FlightSummary
from mission.record.recording import FlightRecording
from mission.record.jsonio import json_safe, json_text, write_atomic
from mission.post_flight.inspection import Coverage, Finding, Inspection, RopeInspection, ungauged_spans_m
from mission.load.mission_file import Mission
from mission.post_flight.report_html import render_html
from mission.types import RopeConstruction
from mission.post_flight.verdicts import DIAMETER_SOURCE, headline, worst

REPORT_JSON = "report.json"
REPORT_HTML = "report.html"
EVIDENCE_DIR = "evidence"
KILLED_REASON = "flight record ended without landing"


@dataclass(frozen=True)
class RecordFacts:
    """What the record says about the flight beyond the mission file: when, on what, with which plugins."""

    started_at: str | None = None
    """ISO 8601 local time with its offset, of the take-off or the start of the recording."""
    simulated: bool = False
    plugin_versions: dict[str, str] = field(default_factory=dict)


def started_at_of(flight_dir: Path) -> str | None:
    """When a flight folder's recording started: its mission copy is the first file the recorder writes."""
    path = Path(flight_dir) / "mission.yaml"
    if not path.exists():
        return None
    return datetime.fromtimestamp(path.stat().st_mtime, timezone.utc).astimezone().isoformat(timespec="seconds")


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


def rope_number(mission: Mission, index: int) -> int:
    """The rope's number as the mission counts them: 1-based, from the side it names."""
    if mission.ropes.numbered_from == "right":
        return mission.ropes.count - index
    return index + 1


def severity_text(mission: Mission, finding: Finding) -> str:
    """A finding's severity in its unit: mm and % of nominal for under-size, wires per lay for broken wires."""
    nominal_mm = mission.ropes.nominal_diameter_mm
    if finding.kind == "undersize" and finding.local:
        return f"{100 * finding.severity:.1f} % thinner than the rope either side of it (its diameter not measured)"
    if finding.kind == "undersize":
        return f"{finding.severity * mission.ropes.reference_mm:.2f} mm thin, {100 * finding.severity * mission.ropes.reference_mm / nominal_mm:.1f} % of nominal"
    if finding.kind == "broken_wire":
        lay_m = mission.ropes.lay_length_mm / 1000
        return f"{finding.wires} broken wire(s) over {finding.to_m - finding.from_m:.2f} m; {finding.wires_per_lay} in one lay ({lay_m * 1000:.0f} mm)"
    extent_m = finding.to_m - finding.from_m
    return f"severity {finding.severity:.2f} (0 to 1) over {extent_m:.2f} m ({1000 * extent_m / nominal_mm:.0f} d)"


class EvidenceWriter:
    """Writes each finding's two images, from the recorded frames fetched in one pass over the video."""

    def __init__(self, out_dir: Path, recording: FlightRecording | None, findings: Iterable[Finding]) -> None:
        self.out_dir = out_dir
        wanted = {finding.evidence_seq for finding in findings if finding.evidence_image is None}
        self.frames: dict[int, np.ndarray] = {}
        if recording is not None and wanted:
            for record, image in recording.frames(decode=lambda record: record["seq"] in wanted):
                if image is not None:
                    self.frames[int(record["seq"])] = image

    def write(self, rope_number: int, finding: Finding, ordinal: int) -> tuple[str, str | None]:
        """Save the crop and the whole frame as PNGs; returns their paths relative to ``out_dir`` (no frame: None)."""
        kind = re.sub(r"[^A-Za-z0-9_-]+", "-", finding.kind)  # a plugin's kind must not name another folder
        stem = f"{EVIDENCE_DIR}/rope{rope_number}_{kind}_{ordinal:02d}_{finding.from_m:.2f}m"
        image = finding.evidence_image if finding.evidence_image is not None else self.frames.get(finding.evidence_seq)
        if image is None:  # the frame is gone (a damaged video): the finding stands, without a picture
            return self._png(f"{stem}.png", np.zeros((8, 8, 3), np.uint8), finding), None
        crop = self._png(f"{stem}.png", rope_crop(image, finding.site), finding)
        frame = self._png(f"{stem}_frame.png", full_frame(image, finding.site), finding)
        return crop, frame

    def _png(self, relative: str, image: np.ndarray, finding: Finding) -> str:
        ok, png = cv2.imencode(".png", image)
        if not ok:
            raise ValueError(f"evidence of frame {finding.evidence_seq} could not be encoded as PNG")
        write_atomic(self.out_dir / relative, png.tobytes())
        return relative


def rope_dict(mission: Mission, rope: RopeInspection, evidence: EvidenceWriter) -> dict[str, Any]:
    """One entry of the report's ``ropes``, writing its evidence images."""
    number = rope_number(mission, rope.index)
    defects = []
    for ordinal, finding in enumerate(rope.findings):
        crop, frame = evidence.write(number, finding, ordinal)
        defects.append({
            "kind": finding.kind,
            "from_m": finding.from_m,
            "to_m": finding.to_m,
            "severity": finding.severity,
            "severity_text": severity_text(mission, finding),
            "verdict": finding.verdict,
            "evidence": crop,
            "evidence_frame": frame,
            "frames": finding.frames,
            "evidence_seq": finding.evidence_seq,
        })
    diameter = rope.diameter
    reference_mm = mission.ropes.reference_mm
    return {
        "index": rope.index,
        "number": number,
        "verdict": rope.verdict.verdict,
        "verdict_text": rope.verdict.text,
        "unseen_m": [list(span) for span in rope.verdict.unseen_m],
        "reasons": [dataclasses.asdict(reason) for reason in rope.verdict.reasons],
        "diameter_mm": {
            "median": diameter.median_mm, "min": diameter.min_mm, "min_at_m": diameter.min_at_m,
            "loss_pct": None if diameter.min_mm is None else round(100 * (1 - diameter.min_mm / reference_mm), 2),
            "profile": [[round(h, 3), round(mm, 3)] for h, mm in diameter.points],
            "ungauged_m": [list(span) for span in ungauged_spans_m(diameter, mission.building.rope_length_m)],
        },
        "broken_wires": dataclasses.asdict(rope.broken_wires),
        "defects": defects,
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


def thresholds_dict(mission: Mission, inspection: Inspection) -> dict[str, Any]:
    """The discard criteria applied, with their sources, for the record."""
    rules = mission.inspection
    reference_mm = mission.ropes.reference_mm
    d_m = mission.ropes.nominal_diameter_mm / 1000
    limits = inspection.broken_wire_limits
    return {
        "diameter": {
            "nominal_mm": mission.ropes.nominal_diameter_mm,
            "reference_mm": reference_mm,
            "monitor_pct": rules.monitor_pct,
            "replace_pct": rules.undersize_pct,
            "monitor_below_mm": round(reference_mm * (1 - rules.monitor_pct / 100), 3),
            "replace_below_mm": round(reference_mm * (1 - rules.undersize_pct / 100), 3),
            "source": DIAMETER_SOURCE,
        },
        "broken_wires": {
            "per_6d": limits.per_6d, "per_30d": limits.per_30d, "per_6d_m": 6 * d_m, "per_30d_m": 30 * d_m, "source": limits.source,
        },
    }


def record_dict(mission: Mission, inspection: Inspection, facts: RecordFacts) -> dict[str, Any]:
    """What a signed record needs: when, where, by whom, on what, with which plugins and criteria."""
    pipeline = mission.pipeline
    names = sorted({pipeline.recognition, pipeline.distance, pipeline.diameter, *pipeline.defects})
    ropes = mission.ropes
    return {
        "started_at": facts.started_at,
        "building": mission.building.name,
        "lift": mission.building.lift,
        "inspector": mission.inspection.inspector,
        "simulated": facts.simulated,
        "drone": {"backend": mission.drone.backend, "uri": mission.drone.uri, "camera": mission.drone.camera.model_dump()},
        "pipeline": {
            "recognition": pipeline.recognition, "distance": pipeline.distance, "diameter": pipeline.diameter,
            "defects": list(pipeline.defects),
            "plugins": {name: facts.plugin_versions.get(name, "unknown") for name in names},
        },
        "ropescout_version": __version__,
        "ropes": {
            "count": ropes.count, "nominal_diameter_mm": ropes.nominal_diameter_mm, "reference_diameter_mm": ropes.reference_diameter_mm,
            "construction": ropes.construction_text, "construction_given": ropes.construction is not None, "lay": ropes.lay, "lay_length_mm": ropes.lay_length_mm, "strands": ropes.strands,
            "spacing_mm": ropes.spacing_mm, "numbered_from": ropes.numbered_from,
        },
        "thresholds": thresholds_dict(mission, inspection),
        "kinds": {kind.name: {"label": kind.label, "colour": kind.colour, "rule": kind.describe()} for kind in inspection.kinds},
    }


def event_dict(event: FlightEvent | Mapping[str, Any]) -> dict[str, Any]:
    """``{"t_s", "what"}`` of a FlightEvent or of an events.jsonl row."""
    if isinstance(event, FlightEvent):
        return {"t_s": event.t_s, "what": event.what}
    return {"t_s": float(event["t_s"]), "what": str(event["what"])}


def headline_of(report: dict[str, Any]) -> str:
    """The action first; a flight that did not land says so before anything else."""
    ropes = [(rope["number"], rope["verdict"], [tuple(span) for span in rope["unseen_m"]]) for rope in report["ropes"]]
    action = headline(ropes, report["coverage"]["rope_length_m"])
    if not report["landed"]:
        return f"Drone not landed safely ({report['landing_reason']}); {action[0].lower()}{action[1:]}"
    return action


def write_report(
    out_dir: Path,
    mission: Mission,
    summary: FlightSummary | None,
    inspection: Inspection,
    events: Iterable[FlightEvent | Mapping[str, Any]],
    recording: FlightRecording | None = None,
    facts: RecordFacts = RecordFacts(),
    history_dir: Path | None = None,
) -> dict[str, Any]:
    """Write report.json, report.html and the evidence images into ``out_dir``; returns the report.json content.

    ``events`` are the flight's own (``FlightRecording.events()``); the inspection's events are added to them.
    Evidence frames are read back from ``recording`` (findings that carry their image need none). Earlier
    inspections of the same lift under ``history_dir`` are compared with this one.
    """
    out_dir = Path(out_dir)
    (out_dir / EVIDENCE_DIR).mkdir(parents=True, exist_ok=True)
    all_events = [event_dict(e) for e in events] + [event_dict(e) for e in inspection.events]
    evidence = EvidenceWriter(out_dir, recording, [f for rope in inspection.ropes for f in rope.findings])
    report: dict[str, Any] = json_safe({
        **header_dict(mission, summary, inspection),
        "coverage": coverage_dict(inspection.coverage),
        "ropes": [rope_dict(mission, rope, evidence) for rope in inspection.ropes],
        "events": sorted(all_events, key=lambda e: e["t_s"]),
        "building": mission.building.name,
        "ropescout_version": __version__,
        "record": record_dict(mission, inspection, facts),
        "rope_construction": construction_dict(mission, inspection.construction),
    })
    report["action"] = worst(rope["verdict"] for rope in report["ropes"])
    report["headline"] = headline_of(report)
    if history_dir is not None and Path(history_dir).is_dir():
        history = history_of(report, Path(history_dir), exclude=out_dir)
        if history is not None:
            report["history"] = json_safe(history)
    write_atomic(out_dir / REPORT_JSON, json_text(report, indent=2) + "\n")
    write_atomic(out_dir / REPORT_HTML, render_html(report))
    return report


REPORT_PDF = "report.pdf"


class PdfUnavailable(Exception):
    """The PDF library is not installed."""


def write_pdf(out_dir: Path) -> Path:
    """``report.pdf`` from ``report.html`` in ``out_dir`` (images by their relative paths), with WeasyPrint.

    WeasyPrint lays out HTML and CSS for print without a browser; it is an optional extra (``ropescout[pdf]``).
    """
    try:
        import weasyprint
    except ImportError as exc:
        raise PdfUnavailable("a PDF needs WeasyPrint: pip install 'ropescout[pdf]'") from exc
    out_dir = Path(out_dir)
    pdf = weasyprint.HTML(filename=str(out_dir / REPORT_HTML), base_url=str(out_dir)).write_pdf()
    write_atomic(out_dir / REPORT_PDF, pdf)
    return out_dir / REPORT_PDF
