"""The history of a lift: earlier inspections of the same building and lift, found in a folder of flights, compared
rope by rope: the smallest diameter then and now, the rate of loss per year (a least-squares line through every
inspection) and the date it reaches the discard limit at that rate, and findings that are new since the last one.

Simulated flights and real ones are never mixed: a lift's history is of one kind or the other.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any, Iterable

REPORT_JSON = "report.json"
MIN_SPAN_DAYS = 7.0
"""Inspections closer together than this give no rate of loss: the measurement noise would be the rate."""
SAME_PLACE_M = 0.3
"""A finding within this of one of the same kind in the last inspection is not new."""
DAYS_PER_YEAR = 365.25


@dataclass(frozen=True)
class PastInspection:
    """One report of a lift, with when it was flown and where its folder is."""

    folder: Path
    started_at: datetime
    report: dict[str, Any]


def lift_of(report: dict[str, Any]) -> tuple[str, str, bool] | None:
    """(building, lift, simulated) of a report, or None for a report that names neither or has no date."""
    record = report.get("record")
    if not isinstance(record, dict) or not record.get("started_at"):
        return None
    building, lift = str(record.get("building") or ""), str(record.get("lift") or "")
    if not (building or lift):
        return None
    return building, lift, bool(record.get("simulated"))


def read_reports(folder: Path) -> list[PastInspection]:
    """Every readable report.json under ``folder`` with a date, oldest first; damaged ones are skipped."""
    found = []
    for path in sorted(Path(folder).rglob(REPORT_JSON)):
        try:
            report = json.loads(path.read_text(encoding="utf-8"))
            started = started_at(report)
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if lift_of(report) is not None:
            found.append(PastInspection(path.parent, started, report))
    return sorted(found, key=lambda past: past.started_at)


def started_at(report: dict[str, Any]) -> datetime:
    """When a report's flight started, with its time zone: a time written without one (a report made by hand, or
    by another tool) is taken as this machine's local time, so that it still sorts among the others."""
    started = datetime.fromisoformat(report["record"]["started_at"])
    return started if started.tzinfo is not None else started.astimezone()


def same_lift(inspections: Iterable[PastInspection], report: dict[str, Any], exclude: Path | None = None) -> list[PastInspection]:
    """The inspections of the report's lift flown before it (``exclude``: its own folder)."""
    key = lift_of(report)
    started = started_at(report) if key else None
    return [
        past for past in inspections
        if key is not None and lift_of(past.report) == key and past.started_at < started
        and (exclude is None or past.folder.resolve() != Path(exclude).resolve())
    ]


def smallest_mm(report: dict[str, Any], number: int) -> float | None:
    rope = rope_by_number(report, number)
    return None if rope is None else rope.get("diameter_mm", {}).get("min")


def rope_by_number(report: dict[str, Any], number: int) -> dict[str, Any] | None:
    return next((rope for rope in report.get("ropes", []) if rope.get("number", rope.get("index", -1) + 1) == number), None)


def loss_rate_mm_per_year(points: list[tuple[datetime, float]]) -> float | None:
    """Slope of the least-squares line through (date, mm), in mm per year; None when the dates span too little."""
    if len(points) < 2:
        return None
    first = points[0][0]
    years = [(when - first).total_seconds() / 86400 / DAYS_PER_YEAR for when, _mm in points]
    if years[-1] * DAYS_PER_YEAR < MIN_SPAN_DAYS:
        return None
    mean_t, mean_mm = sum(years) / len(years), sum(mm for _w, mm in points) / len(points)
    spread = sum((t - mean_t) ** 2 for t in years)
    return sum((t - mean_t) * (mm - mean_mm) for t, (_w, mm) in zip(years, points)) / spread


def new_findings(report: dict[str, Any], last: dict[str, Any] | None, number: int) -> list[dict[str, Any]]:
    """This report's findings on a rope that the last inspection did not have near the same height."""
    rope = rope_by_number(report, number) or {}
    before = (rope_by_number(last, number) or {}).get("defects", []) if last else []
    return [
        finding for finding in rope.get("defects", [])
        if not any(old["kind"] == finding["kind"] and old["from_m"] - SAME_PLACE_M <= finding["to_m"]
                   and finding["from_m"] <= old["to_m"] + SAME_PLACE_M for old in before)
    ]


def rope_history(report: dict[str, Any], earlier: list[PastInspection], number: int) -> dict[str, Any]:
    """One rope's row: its smallest diameter then and now, the rate of loss, the projected date, new findings."""
    now = started_at(report)
    points = [(past.started_at, smallest_mm(past.report, number)) for past in earlier] + [(now, smallest_mm(report, number))]
    points = [(when, mm) for when, mm in points if mm is not None]
    limit_mm = report.get("record", {}).get("thresholds", {}).get("diameter", {}).get("replace_below_mm")
    rate = loss_rate_mm_per_year(points)
    change_text = "no diameter measured" if not points else (
        f"{points[0][1]:.2f} mm ({points[0][0]:%Y-%m-%d}) → {points[-1][1]:.2f} mm ({points[-1][0]:%Y-%m-%d}), "
        f"{points[-1][1] - points[0][1]:+.2f} mm" if len(points) > 1 else f"{points[0][1]:.2f} mm, no earlier measurement"
    )
    projected = None
    if rate is not None and rate < 0 and limit_mm is not None and points[-1][1] > limit_mm:
        projected = now + timedelta(days=(points[-1][1] - limit_mm) / -rate * DAYS_PER_YEAR)
    if rate is None:
        rate_text = f"needs inspections at least {MIN_SPAN_DAYS:g} days apart"
    else:
        rate_text = f"{-rate:.3f} mm per year" if rate < 0 else "no loss"
    if limit_mm is not None and points and points[-1][1] <= limit_mm:
        limit_text = "reached"
    else:
        limit_text = f"about {projected:%Y-%m-%d}" if projected else "not at this rate"
    new = new_findings(report, earlier[-1].report if earlier else None, number)
    return {
        "number": number,
        "smallest_mm": [[when.isoformat(), mm] for when, mm in points],
        "loss_mm_per_year": None if rate is None else -rate,
        "limit_reached_on": projected.date().isoformat() if projected else None,
        "new_findings": [{"kind": f["kind"], "from_m": f["from_m"], "to_m": f["to_m"]} for f in new],
        "change_text": change_text,
        "rate_text": rate_text,
        "limit_text": limit_text,
        "new_findings_text": ", ".join(f'{f["kind"]} at {f["from_m"]:.2f} m' for f in new) or "none",
    }


def history_of(report: dict[str, Any], folder: Path, exclude: Path | None = None) -> dict[str, Any] | None:
    """The report's ``history`` section from the earlier inspections of its lift under ``folder``, or None."""
    earlier = same_lift(read_reports(folder), report, exclude)
    if not earlier:
        return None
    numbers = [rope.get("number", rope["index"] + 1) for rope in report.get("ropes", [])]
    return {
        "inspections": [{"started_at": past.started_at.isoformat(timespec="minutes"), "flight": past.folder.name} for past in earlier],
        "ropes": [rope_history(report, earlier, number) for number in numbers],
    }


def history_table(folder: Path) -> str:
    """``ropescout history DIR``: per lift, each inspection's smallest diameter per rope, and the trend of the last."""
    inspections = read_reports(folder)
    lifts: dict[tuple[str, str, bool], list[PastInspection]] = {}
    for past in inspections:
        lifts.setdefault(lift_of(past.report), []).append(past)  # type: ignore[arg-type]
    if not lifts:
        return f"{folder}: no inspection reports with a building or lift and a date"
    blocks = []
    for (building, lift, simulated), pasts in sorted(lifts.items()):
        latest = pasts[-1].report
        numbers = [rope.get("number", rope["index"] + 1) for rope in latest.get("ropes", [])]
        title = f"{building or '?'}, {lift or '?'}" + (" (simulated flights)" if simulated else "")
        header = f"{'date':16}  {'action':8}  " + "  ".join(f"rope {n:<3} min mm" for n in numbers)
        rows = [title, header]
        for past in pasts:
            cells = []
            for n in numbers:
                mm = smallest_mm(past.report, n)
                cells.append(f"{'–' if mm is None else f'{mm:.2f}':>15}")
            rows.append(f"{past.started_at:%Y-%m-%d %H:%M}  {str(past.report.get('action', '?')):8}  " + "  ".join(cells))
        for n in numbers:
            row = rope_history(latest, pasts[:-1], n)
            rows.append(f"  rope {n}: {row['change_text']}; loss {row['rate_text']}; limit {row['limit_text']}; "
                        f"new findings: {row['new_findings_text']}")
        blocks.append("\n".join(rows))
    return "\n\n".join(blocks)
