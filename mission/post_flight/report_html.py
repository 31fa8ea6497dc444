"""``report.html``: a self-contained page (inline CSS and SVG, evidence images by relative path) rendered
from the ``report.json`` content alone, so it can be rebuilt from a report. Every string is escaped.
"""

from __future__ import annotations

import html
from typing import Any

KIND_COLOURS = {"rust": "#c0571b", "rouge": "#c2185b", "undersize": "#1f6fd1", "broken_wire": "#7b1fa2"}
OTHER_KIND_COLOUR = "#555555"
OUTCOME_TEXT = {"complete": "Inspection complete", "incomplete": "Inspection incomplete", "unsafe": "Flight unsafe",
                "grounded": "Did not take off"}
VERDICT_CLASS = {"ok": "ok", "replace": "replace", "not inspected": "none"}

STRIP_HEIGHT_PX = 460
STRIP_WIDTH_PX = 270
STRIP_MARGIN_PX = 14
ROPE_X_PX = 58
ROPE_WIDTH_PX = 14
MARK_X_PX = 76  # one narrow column per kind, so overlapping findings of different kinds stay visible
MARK_WIDTH_PX = 6
MARK_COLUMN_PX = 8
LABEL_X_PX = MARK_X_PX + MARK_COLUMN_PX * (len(KIND_COLOURS) + 1) + 4
LABEL_SPACING_PX = 13
TICK_STEPS_M = (0.5, 1, 2, 5, 10, 20, 25, 50, 100)
MAX_TICKS = 10

CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 2rem; color: #222; max-width: 70rem; }
.outcome { font-size: 3rem; font-weight: 800; margin: 0 0 .5rem; padding: .4rem 1rem; border-radius: .4rem; display: inline-block; }
.outcome-complete { background: #dff3e3; color: #1b6b2f; }
.outcome-incomplete { background: #fff1d6; color: #8a5a00; }
.outcome-unsafe { background: #fbe0e0; color: #a11; }
.outcome-grounded { background: #e8e8ee; color: #334; }
.facts td { padding: .1rem 1.2rem .1rem 0; }
.coverage { font-size: 1.4rem; margin: 1rem 0; }
.verdict { font-weight: 700; padding: .1rem .5rem; border-radius: .3rem; }
.verdict-ok { background: #dff3e3; color: #1b6b2f; }
.verdict-replace { background: #fbe0e0; color: #a11; }
.verdict-none { background: #e6e6e6; color: #555; }
.rope { display: flex; gap: 2rem; align-items: flex-start; border-top: 1px solid #ccc; padding: 1rem 0; }
.rope h2 { margin-top: 0; }
table.findings { border-collapse: collapse; }
table.findings th, table.findings td { border-bottom: 1px solid #ddd; padding: .3rem .6rem; text-align: left; vertical-align: middle; }
.swatch { display: inline-block; width: .8rem; height: .8rem; border-radius: .15rem; margin-right: .3rem; vertical-align: -.05rem; }
img.thumb { height: 96px; image-rendering: pixelated; border: 1px solid #999; }
.events td { padding: .1rem 1rem .1rem 0; font-family: ui-monospace, monospace; }
.muted { color: #777; }
"""


def esc(value: Any) -> str:
    """``value`` as text safe inside HTML and attribute values."""
    return html.escape(str(value), quote=True)


def metres(value: float | None) -> str:
    """A height or length for people: ``4.25 m``, or a dash when unknown."""
    return "–" if value is None else f"{value:.2f} m"


def kind_column_x_px(kind: str) -> int:
    """Left edge of a kind's mark column in the rope strip (unknown kinds share the last column)."""
    kinds = list(KIND_COLOURS)
    return MARK_X_PX + MARK_COLUMN_PX * (kinds.index(kind) if kind in kinds else len(kinds))


def kind_colour(kind: str) -> str:
    """The colour that marks a defect kind in tables and strips."""
    return KIND_COLOURS.get(kind, OTHER_KIND_COLOUR)


def tick_step_m(rope_length_m: float) -> float:
    """The smallest round step that puts at most MAX_TICKS ticks on the rope."""
    return next((step for step in TICK_STEPS_M if rope_length_m / step <= MAX_TICKS), rope_length_m)


def spread_labels_px(wanted_px: list[float], spacing_px: float, low_px: float, high_px: float) -> list[float]:
    """Label positions near ``wanted_px`` (sorted ascending) at least ``spacing_px`` apart within [low, high]."""
    placed: list[float] = []
    for want in wanted_px:
        placed.append(max(want, placed[-1] + spacing_px) if placed else max(want, low_px))
    overflow = (placed[-1] - high_px) if placed else 0.0
    return [p - overflow for p in placed] if overflow > 0 else placed


def rope_strip_svg(rope: dict[str, Any], rope_length_m: float) -> str:
    """An SVG of one rope along its length: 0 m at the bottom, inspected spans dark, findings marked and labelled."""
    plot_px = STRIP_HEIGHT_PX - 2 * STRIP_MARGIN_PX

    def y_px(height_m: float) -> float:
        clamped = min(max(height_m, 0.0), rope_length_m)
        return STRIP_MARGIN_PX + (rope_length_m - clamped) / rope_length_m * plot_px

    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{STRIP_WIDTH_PX}" height="{STRIP_HEIGHT_PX}" '
        f'role="img" aria-label="rope {esc(rope["index"])} along its length">',
        f'<rect x="{ROPE_X_PX}" y="{STRIP_MARGIN_PX}" width="{ROPE_WIDTH_PX}" height="{plot_px}" fill="#d9d9d9">'
        "<title>not inspected</title></rect>",
    ]
    step_m = tick_step_m(rope_length_m)
    ticks_m = [i * step_m for i in range(int(rope_length_m / step_m + 1e-9) + 1)]
    if rope_length_m - ticks_m[-1] > step_m / 4:
        ticks_m.append(rope_length_m)
    for tick in ticks_m:
        y = y_px(tick)
        parts.append(f'<line x1="{ROPE_X_PX - 6}" y1="{y:.1f}" x2="{ROPE_X_PX}" y2="{y:.1f}" stroke="#888"/>')
        parts.append(f'<text x="{ROPE_X_PX - 9}" y="{y + 4:.1f}" font-size="11" text-anchor="end" fill="#555">{tick:g} m</text>')
    for lo, hi in rope["coverage"]["spans_m"]:
        parts.append(
            f'<rect x="{ROPE_X_PX}" y="{y_px(hi):.1f}" width="{ROPE_WIDTH_PX}" height="{max(y_px(lo) - y_px(hi), 1):.1f}" fill="#4a5563">'
            f"<title>inspected {esc(metres(lo))} to {esc(metres(hi))}</title></rect>"
        )
    defects = sorted(rope["defects"], key=lambda d: -(d["from_m"] + d["to_m"]))  # top of the strip first
    centres_px = [(y_px(d["from_m"]) + y_px(d["to_m"])) / 2 for d in defects]
    labels_px = spread_labels_px(centres_px, LABEL_SPACING_PX, STRIP_MARGIN_PX + 4, STRIP_HEIGHT_PX - 4)
    for defect, centre, label in zip(defects, centres_px, labels_px):
        colour, x_px = kind_colour(defect["kind"]), kind_column_x_px(defect["kind"])
        top, bottom = y_px(defect["to_m"]), y_px(defect["from_m"])
        text = f'{defect["from_m"]:.2f}–{defect["to_m"]:.2f} m {defect["kind"]}'
        parts.append(
            f'<rect x="{x_px}" y="{top:.1f}" width="{MARK_WIDTH_PX}" height="{max(bottom - top, 3):.1f}" fill="{colour}">'
            f"<title>{esc(text)}</title></rect>"
        )
        parts.append(f'<line x1="{x_px + MARK_WIDTH_PX}" y1="{centre:.1f}" x2="{LABEL_X_PX - 2}" y2="{label - 4:.1f}" stroke="{colour}" stroke-width="0.8"/>')
        parts.append(f'<text x="{LABEL_X_PX}" y="{label:.1f}" font-size="11" fill="{colour}">{esc(text)}</text>')
    parts.append("</svg>")
    return "".join(parts)


def findings_table(rope: dict[str, Any]) -> str:
    """The findings on one rope as a table, lowest first, with evidence thumbnails."""
    if not rope["defects"]:
        return '<p class="muted">No findings.</p>'
    rows = []
    for defect in sorted(rope["defects"], key=lambda d: d["from_m"]):
        evidence = esc(defect["evidence"])
        rows.append(
            "<tr>"
            f'<td>{esc(metres(defect["from_m"]))} – {esc(metres(defect["to_m"]))}</td>'
            f'<td><span class="swatch" style="background:{kind_colour(defect["kind"])}"></span>{esc(defect["kind"])}</td>'
            f'<td>{defect["severity"]:.2f}</td>'
            f'<td>{esc(defect.get("frames", ""))}</td>'
            f'<td><a href="{evidence}"><img class="thumb" src="{evidence}" alt="evidence: {esc(defect["kind"])} at {esc(metres(defect["from_m"]))}"></a></td>'
            "</tr>"
        )
    head = "<tr><th>Height</th><th>Kind</th><th>Severity</th><th>Frames</th><th>Evidence</th></tr>"
    return f'<table class="findings">{head}{"".join(rows)}</table>'


def diameter_text(diameter: dict[str, Any]) -> str:
    """The diameter profile in one line, or why there is none."""
    if diameter["median"] is None:
        return "Diameter: not measured."
    return f'Diameter: median {diameter["median"]:.2f} mm, minimum {diameter["min"]:.2f} mm at {metres(diameter["min_at_m"])}.'


def rope_section(rope: dict[str, Any], rope_length_m: float) -> str:
    """One rope: its strip beside its verdict, coverage, diameter and findings."""
    verdict = rope["verdict"]
    coverage = rope["coverage"]
    return (
        '<section class="rope">'
        f"{rope_strip_svg(rope, rope_length_m)}"
        "<div>"
        f'<h2>Rope {esc(rope["index"])} <span class="verdict verdict-{VERDICT_CLASS.get(verdict, "none")}">{esc(verdict)}</span></h2>'
        f'<p>Seen over {esc(metres(coverage["inspected_m"]))} of {esc(metres(rope_length_m))} ({coverage["fraction"]:.0%}). '
        f'{esc(diameter_text(rope["diameter_mm"]))}</p>'
        f"{findings_table(rope)}"
        "</div></section>"
    )


def facts_table(report: dict[str, Any]) -> str:
    """Flight facts: mission, building, landing, flight time and battery."""
    battery, flight_s = report["battery_at_landing_pct"], report["flight_time_s"]
    facts = [
        ("Mission", report["mission"]),
        ("Building", report.get("building") or "–"),
        ("Landed", "yes" if report["landed"] else "NO"),
        ("Landing reason", report["landing_reason"]),
        ("Flight time", "–" if flight_s is None else f"{flight_s / 60:.1f} min ({flight_s:.0f} s)"),
        ("Battery at landing", "–" if battery is None else f"{battery:.0f} %"),
    ]
    rows = "".join(f"<tr><td>{esc(name)}</td><td><strong>{esc(value)}</strong></td></tr>" for name, value in facts)
    return f'<table class="facts">{rows}</table>'


def events_table(events: list[dict[str, Any]]) -> str:
    """The flight's events in time order."""
    if not events:
        return '<p class="muted">No events.</p>'
    rows = "".join(f'<tr><td>{e["t_s"]:8.1f} s</td><td>{esc(e["what"])}</td></tr>' for e in events)
    return f'<table class="events">{rows}</table>'


def legend() -> str:
    """What the strip colours mean."""
    kinds = "".join(f'<span class="swatch" style="background:{colour}"></span>{esc(kind)} &nbsp; ' for kind, colour in KIND_COLOURS.items())
    return f'<p class="muted">{kinds}<span class="swatch" style="background:#4a5563"></span>inspected &nbsp; <span class="swatch" style="background:#d9d9d9"></span>not inspected</p>'


def render_html(report: dict[str, Any]) -> str:
    """The whole report page from the ``report.json`` content."""
    outcome = report["outcome"]
    coverage = report["coverage"]
    rope_length_m = coverage["rope_length_m"]
    title = f'ropescout report: {report["mission"]}'
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{esc(title)}</title><style>{CSS}</style></head><body>"
        f'<p class="outcome outcome-{esc(outcome)}">{esc(OUTCOME_TEXT.get(outcome, outcome))}</p>'
        f"{facts_table(report)}"
        f'<p class="coverage">Rope inspected: <strong>{esc(metres(coverage["inspected_m"]))}</strong> of '
        f'{esc(metres(rope_length_m))} (<strong>{coverage["fraction"]:.0%}</strong>)</p>'
        f"{legend()}"
        + "".join(rope_section(rope, rope_length_m) for rope in report["ropes"])
        + f"<h2>Events</h2>{events_table(report['events'])}"
        f'<p class="muted">ropescout {esc(report.get("ropescout_version", ""))}</p>'
        "</body></html>\n"
    )
