"""``report.html``: a self-contained page (inline CSS and SVG, evidence images by relative path) rendered from the
``report.json`` content alone, so it can be rebuilt from a report, printed, or turned into a PDF. Every string is
escaped. Fields a report of an older version lacks are shown as unknown, never guessed.
"""

from __future__ import annotations

import html
from typing import Any, Sequence

from mission.post_flight.verdicts import spans_text

KIND_COLOURS = {"rust": "#c0571b", "rouge": "#c2185b", "undersize": "#1f6fd1", "broken_wire": "#7b1fa2"}
OTHER_KIND_COLOUR = "#555555"
OUTCOME_TEXT = {"complete": "flight complete", "incomplete": "flight incomplete", "unsafe": "flight unsafe",
                "grounded": "did not take off"}
VERDICT_CLASS = {"ok": "ok", "monitor": "monitor", "replace": "replace", "not inspected": "none"}
ACTION_CLASS = {"ok": "ok", "monitor": "monitor", "not inspected": "monitor", "replace": "replace"}

STRIP_HEIGHT_PX = 460
STRIP_WIDTH_PX = 250
STRIP_MARGIN_PX = 14
ROPE_X_PX = 58
ROPE_WIDTH_PX = 14
MARK_X_PX = 76  # one narrow column per kind, so overlapping findings of different kinds stay visible
MARK_WIDTH_PX = 6
MARK_COLUMN_PX = 8
LABEL_SPACING_PX = 13
TICK_STEPS_M = (0.5, 1, 2, 5, 10, 20, 25, 50, 100)
MAX_TICKS = 10
PROFILE_WIDTH_PX = 230
PROFILE_LEFT_PX = 8
PROFILE_RIGHT_PX = 8

CSS = """
@page { size: A4; margin: 14mm; }
* { box-sizing: border-box; }
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif; margin: 2rem auto; color: #222;
       max-width: 60rem; padding: 0 1rem; overflow-wrap: anywhere; }
.simulated { background: repeating-linear-gradient(45deg, #fff3c4, #fff3c4 12px, #ffe89a 12px, #ffe89a 24px);
             border: 2px solid #b58900; padding: .5rem 1rem; font-weight: 800; letter-spacing: .05em; margin-bottom: 1rem; }
.headline { font-size: 2rem; font-weight: 800; margin: 0 0 .3rem; padding: .5rem 1rem; border-radius: .4rem; }
.action-ok { background: #dff3e3; color: #1b6b2f; }
.action-monitor { background: #fff1d6; color: #7a4f00; }
.action-replace { background: #fbe0e0; color: #a11; }
.sub { margin: 0 0 1rem; font-size: 1.1rem; }
h2 { margin: 1.6rem 0 .5rem; }
table { border-collapse: collapse; }
.record td { padding: .15rem 1.2rem .15rem 0; vertical-align: top; }
.record td:first-child { color: #555; white-space: nowrap; }
.summary th, .summary td, table.findings th, table.findings td { border-bottom: 1px solid #ddd; padding: .3rem .6rem; text-align: left; vertical-align: middle; }
th, .summary td:first-child, .record td:first-child { white-space: nowrap; }
.verdict { font-weight: 700; padding: .1rem .5rem; border-radius: .3rem; white-space: nowrap; }
.verdict-ok { background: #dff3e3; color: #1b6b2f; }
.verdict-monitor { background: #fff1d6; color: #7a4f00; }
.verdict-replace { background: #fbe0e0; color: #a11; }
.verdict-none { background: #e6e6e6; color: #444; }
.rope { border-top: 1px solid #ccc; padding: 1rem 0; break-inside: avoid; page-break-inside: avoid; }
.rope h2 { margin-top: 0; }
.plots { display: flex; flex-wrap: wrap; gap: 1rem; align-items: flex-start; }
.plots svg { flex: none; max-width: 100%; height: auto; }
ul.reasons { margin: .3rem 0 .8rem; padding-left: 1.2rem; }
.swatch { display: inline-block; width: .8rem; height: .8rem; border-radius: .15rem; margin-right: .3rem; vertical-align: -.05rem; }
img.thumb { height: 120px; max-width: 9rem; object-fit: contain; border: 1px solid #999; background: #000; }
.events td { padding: .1rem 1rem .1rem 0; font-family: ui-monospace, "DejaVu Sans Mono", monospace; font-size: .9rem; }
.muted { color: #666; }
.wide { overflow-x: auto; max-width: 100%; }
.sign { margin-top: 2rem; break-inside: avoid; }
.sign td { padding: 1.4rem 1rem .2rem 0; min-width: 12rem; border-bottom: 1px solid #333; }
.sign td.label { border: none; color: #555; min-width: 0; }
@media (max-width: 700px) {
  body { margin: 1rem auto; }
  .headline { font-size: 1.4rem; }
  th, .verdict { white-space: normal; }
}
@media print {
  body { margin: 0; max-width: none; padding: 0; font-size: 10pt; }
  a { color: inherit; text-decoration: none; }
  .wide { overflow: visible; }
  th, .verdict { white-space: normal; }
  .headline { font-size: 1.6rem; }
}
"""


def esc(value: Any) -> str:
    """``value`` as text safe inside HTML and attribute values."""
    return html.escape(str(value), quote=True)


def metres(value: float | None) -> str:
    """A height or length for people: ``4.25 m``, or a dash when unknown."""
    return "–" if value is None else f"{value:.2f} m"


def kind_info(report: dict[str, Any], kind: str) -> dict[str, Any]:
    """The label, colour and rule of a defect kind, from the report's record of registered kinds."""
    kinds = report.get("record", {}).get("kinds", {})
    info = kinds.get(kind) if isinstance(kinds, dict) else None
    if isinstance(info, dict):
        return {"label": info.get("label", kind), "colour": info.get("colour", OTHER_KIND_COLOUR), "rule": info.get("rule", "")}
    return {"label": kind, "colour": KIND_COLOURS.get(kind, OTHER_KIND_COLOUR), "rule": ""}


def known_kinds(report: dict[str, Any]) -> list[str]:
    """Every kind with a colour: the registered ones, then any other a finding names."""
    registered = report.get("record", {}).get("kinds")
    kinds = list(registered) if isinstance(registered, dict) else list(KIND_COLOURS)
    for rope in report.get("ropes", []):
        for defect in rope.get("defects", []):
            if defect["kind"] not in kinds:
                kinds.append(defect["kind"])
    return kinds


def tick_step_m(rope_length_m: float) -> float:
    """The smallest round step that puts at most MAX_TICKS ticks on the rope."""
    return next((step for step in TICK_STEPS_M if rope_length_m / step <= MAX_TICKS), rope_length_m)


def ticks_m(rope_length_m: float) -> list[float]:
    """Round heights to label along a rope, and its top."""
    step_m = tick_step_m(rope_length_m)
    ticks = [i * step_m for i in range(int(rope_length_m / step_m + 1e-9) + 1)]
    if rope_length_m - ticks[-1] > step_m / 4:
        ticks.append(rope_length_m)
    return ticks


def spread_labels_px(wanted_px: list[float], spacing_px: float, low_px: float, high_px: float) -> list[float]:
    """Label positions near ``wanted_px`` (sorted ascending) at least ``spacing_px`` apart within [low, high]."""
    placed: list[float] = []
    for want in wanted_px:
        placed.append(max(want, placed[-1] + spacing_px) if placed else max(want, low_px))
    overflow = (placed[-1] - high_px) if placed else 0.0
    return [p - overflow for p in placed] if overflow > 0 else placed


def height_scale(rope_length_m: float):
    """Height in metres to the y pixel of a strip or a profile: 0 m at the bottom."""
    plot_px = STRIP_HEIGHT_PX - 2 * STRIP_MARGIN_PX

    def y_px(height_m: float) -> float:
        clamped = min(max(height_m, 0.0), rope_length_m)
        return STRIP_MARGIN_PX + (rope_length_m - clamped) / rope_length_m * plot_px

    return y_px


def rope_name(rope: dict[str, Any]) -> str:
    """``Rope 2``: the number the mission counts by, else the 0-based index plus one."""
    number = rope.get("number")
    if number is None:
        number = rope["index"] + 1 if isinstance(rope["index"], int) else rope["index"]
    return f"Rope {number}"


def rope_strip_svg(report: dict[str, Any], rope: dict[str, Any], rope_length_m: float) -> str:
    """An SVG of one rope along its length: 0 m at the bottom, inspected spans dark, findings marked and labelled."""
    y_px = height_scale(rope_length_m)
    kinds = known_kinds(report)
    label_x_px = MARK_X_PX + MARK_COLUMN_PX * len(kinds) + 4
    plot_px = STRIP_HEIGHT_PX - 2 * STRIP_MARGIN_PX
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{STRIP_WIDTH_PX}" height="{STRIP_HEIGHT_PX}" '
        f'viewBox="0 0 {STRIP_WIDTH_PX} {STRIP_HEIGHT_PX}" role="img" aria-label="{esc(rope_name(rope))} along its length">',
        f'<rect x="{ROPE_X_PX}" y="{STRIP_MARGIN_PX}" width="{ROPE_WIDTH_PX}" height="{plot_px}" fill="#d9d9d9">'
        "<title>not inspected</title></rect>",
    ]
    for tick in ticks_m(rope_length_m):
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
        info = kind_info(report, defect["kind"])
        colour, x_px = esc(info["colour"]), MARK_X_PX + MARK_COLUMN_PX * kinds.index(defect["kind"])
        top, bottom = y_px(defect["to_m"]), y_px(defect["from_m"])
        text = f'{defect["from_m"]:.2f}–{defect["to_m"]:.2f} m {info["label"]}'
        parts.append(
            f'<rect x="{x_px}" y="{top:.1f}" width="{MARK_WIDTH_PX}" height="{max(bottom - top, 3):.1f}" fill="{colour}">'
            f"<title>{esc(text)}</title></rect>"
        )
        parts.append(f'<line x1="{x_px + MARK_WIDTH_PX}" y1="{centre:.1f}" x2="{label_x_px - 2}" y2="{label - 4:.1f}" stroke="{colour}" stroke-width="0.8"/>')
        parts.append(f'<text x="{label_x_px}" y="{label:.1f}" font-size="11" fill="{colour}">{esc(text)}</text>')
    parts.append("</svg>")
    return "".join(parts)


def diameter_profile_svg(report: dict[str, Any], rope: dict[str, Any], rope_length_m: float) -> str:
    """The diameter along the rope (height up, as in the strip beside it) against the nominal, monitor and discard
    lines; unseen stretches shaded; the smallest value marked. Empty when the diameter was not measured."""
    diameter = rope.get("diameter_mm", {})
    profile = diameter.get("profile") or []
    limits = report.get("record", {}).get("thresholds", {}).get("diameter", {})
    if not profile:
        return ""
    nominal = limits.get("nominal_mm")
    lines = [(limits.get(key), colour, name) for key, colour, name in (
        ("nominal_mm", "#888", "nominal"), ("monitor_below_mm", "#d08a00", "monitor"), ("replace_below_mm", "#c62828", "discard"),
    ) if limits.get(key) is not None]
    values = [mm for _h, mm in profile] + [value for value, _c, _n in lines]
    low_mm, high_mm = min(values), max(values)
    pad_mm = max((high_mm - low_mm) * 0.08, 0.05 * (nominal or high_mm) * 0.1)
    low_mm, high_mm = low_mm - pad_mm, high_mm + pad_mm
    plot_w = PROFILE_WIDTH_PX - PROFILE_LEFT_PX - PROFILE_RIGHT_PX

    def x_px(mm: float) -> float:
        return PROFILE_LEFT_PX + (mm - low_mm) / (high_mm - low_mm) * plot_w

    y_px = height_scale(rope_length_m)
    top, bottom = y_px(rope_length_m), y_px(0.0)
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{PROFILE_WIDTH_PX}" height="{STRIP_HEIGHT_PX}" '
        f'viewBox="0 0 {PROFILE_WIDTH_PX} {STRIP_HEIGHT_PX}" role="img" aria-label="diameter of {esc(rope_name(rope))} along its height">',
        f'<rect x="{PROFILE_LEFT_PX}" y="{top:.1f}" width="{plot_w}" height="{bottom - top:.1f}" fill="#fafafa" stroke="#ccc"/>',
    ]
    for lo, hi in rope.get("unseen_m", []):
        parts.append(f'<rect x="{PROFILE_LEFT_PX}" y="{y_px(hi):.1f}" width="{plot_w}" height="{max(y_px(lo) - y_px(hi), 1):.1f}" '
                     f'fill="#e3e3e3"><title>not inspected {esc(metres(lo))} to {esc(metres(hi))}</title></rect>')
    for value, colour, name in lines:
        x = x_px(value)
        parts.append(f'<line x1="{x:.1f}" y1="{top:.1f}" x2="{x:.1f}" y2="{bottom:.1f}" stroke="{colour}" stroke-dasharray="4 3">'
                     f"<title>{esc(name)} {value:.2f} mm</title></line>")
        parts.append(f'<text x="{x:.1f}" y="{bottom + 11:.1f}" font-size="9" text-anchor="middle" fill="{colour}">{value:.2f}</text>')
    segments: list[list[str]] = [[]]
    previous_m = None
    for height_m, mm in profile:
        if previous_m is not None and height_m - previous_m > 0.25:  # no line across a stretch nobody measured
            segments.append([])
        segments[-1].append(f"{x_px(mm):.1f},{y_px(height_m):.1f}")
        previous_m = height_m
    for points in segments:
        if points:
            parts.append(f'<polyline points="{" ".join(points)}" fill="none" stroke="#1f6fd1" stroke-width="1.5"/>')
    if diameter.get("min") is not None and diameter.get("min_at_m") is not None:
        cx, cy = x_px(diameter["min"]), y_px(diameter["min_at_m"])
        parts.append(f'<circle cx="{cx:.1f}" cy="{cy:.1f}" r="4" fill="none" stroke="#c62828" stroke-width="1.5">'
                     f'<title>smallest {diameter["min"]:.2f} mm at {esc(metres(diameter["min_at_m"]))}</title></circle>')
    parts.append(f'<text x="{PROFILE_LEFT_PX + plot_w / 2:.1f}" y="{STRIP_MARGIN_PX - 3}" font-size="11" text-anchor="middle" fill="#333">'
                 "diameter, mm</text>")
    parts.append("</svg>")
    return "".join(parts)


def findings_table(report: dict[str, Any], rope: dict[str, Any]) -> str:
    """The findings on one rope as a table, lowest first, with its evidence crop linking to the whole frame."""
    if not rope["defects"]:
        return '<p class="muted">No findings.</p>'
    rows = []
    for defect in sorted(rope["defects"], key=lambda d: d["from_m"]):
        info = kind_info(report, defect["kind"])
        evidence = esc(defect["evidence"])
        frame = esc(defect.get("evidence_frame") or defect["evidence"])
        verdict = defect.get("verdict")
        verdict_html = f' <span class="verdict verdict-{VERDICT_CLASS.get(verdict, "none")}">{esc(verdict)}</span>' if verdict else ""
        severity = defect.get("severity_text") or f'{defect["severity"]:.2f}'
        rows.append(
            "<tr>"
            f'<td>{esc(metres(defect["from_m"]))} – {esc(metres(defect["to_m"]))}</td>'
            f'<td><span class="swatch" style="background:{esc(info["colour"])}"></span>{esc(info["label"])}{verdict_html}</td>'
            f"<td>{esc(severity)}</td>"
            f'<td>{esc(defect.get("frames", ""))}</td>'
            f'<td><a href="{frame}"><img class="thumb" src="{evidence}" '
            f'alt="evidence: {esc(info["label"])} at {esc(metres(defect["from_m"]))}"></a></td>'
            "</tr>"
        )
    head = "<tr><th>Height</th><th>Kind</th><th>Severity</th><th>Frames</th><th>Evidence (click: whole frame)</th></tr>"
    return f'<div class="wide"><table class="findings">{head}{"".join(rows)}</table></div>'


def diameter_text(rope: dict[str, Any], rope_length_m: float | None = None) -> str:
    """The diameter in one line, with its loss, or why there is none, and where it was not gauged."""
    diameter = rope["diameter_mm"]
    if diameter.get("median") is None:
        return "Diameter: not measured."
    ungauged = [tuple(span) for span in diameter.get("ungauged_m") or []]
    ungauged_text = f" Not gauged {spans_text(ungauged, rope_length_m)}." if ungauged else ""
    if diameter.get("min") is None:
        return f'Diameter: median {diameter["median"]:.2f} mm; too few readings at any one height to judge its smallest.{ungauged_text}'
    loss = diameter.get("loss_pct")
    loss_text = f" ({loss:.1f} % below the reference)" if isinstance(loss, (int, float)) else ""
    return (f'Diameter: median {diameter["median"]:.2f} mm; smallest {diameter["min"]:.2f} mm{loss_text} '
            f'at {metres(diameter["min_at_m"])}.{ungauged_text}')


def broken_wires_text(rope: dict[str, Any]) -> str:
    """Broken wires counted on the rope, or nothing when none were counted."""
    wires = rope.get("broken_wires")
    if not isinstance(wires, dict) or not wires.get("per_30d"):
        return ""
    return f' Broken wires: {wires["per_6d"]} in 6 d, {wires["per_30d"]} in 30 d (on the face the camera saw).'


def verdict_badge(rope: dict[str, Any]) -> str:
    verdict = rope["verdict"]
    return f'<span class="verdict verdict-{VERDICT_CLASS.get(verdict, "none")}">{esc(rope.get("verdict_text") or verdict)}</span>'


def rope_section(report: dict[str, Any], rope: dict[str, Any], rope_length_m: float) -> str:
    """One rope: its verdict and reasons, its strip and diameter profile, and its findings."""
    coverage = rope["coverage"]
    reasons = rope.get("reasons") or []
    reasons_html = "".join(
        f'<li><span class="verdict verdict-{VERDICT_CLASS.get(r.get("verdict"), "none")}">{esc(r.get("verdict"))}</span> {esc(r.get("text", ""))}</li>'
        for r in reasons
    )
    return (
        '<section class="rope">'
        f"<h2>{esc(rope_name(rope))} {verdict_badge(rope)}</h2>"
        f'<p>Seen over {esc(metres(coverage["inspected_m"]))} of {esc(metres(rope_length_m))} ({coverage["fraction"]:.0%}). '
        f"{esc(diameter_text(rope, rope_length_m))}{esc(broken_wires_text(rope))}</p>"
        + (f'<ul class="reasons">{reasons_html}</ul>' if reasons_html else "")
        + f'<div class="plots">{rope_strip_svg(report, rope, rope_length_m)}{diameter_profile_svg(report, rope, rope_length_m)}</div>'
        f"{findings_table(report, rope)}"
        "</section>"
    )


def summary_table(report: dict[str, Any]) -> str:
    """One row per rope: verdict, smallest diameter, broken wires, findings."""
    rows = []
    for rope in report["ropes"]:
        diameter = rope["diameter_mm"]
        smallest = "–" if diameter.get("min") is None else f'{diameter["min"]:.2f} mm at {metres(diameter.get("min_at_m"))}'
        wires = rope.get("broken_wires") or {}
        wires_text = f'{wires.get("per_6d", 0)} / {wires.get("per_30d", 0)}' if wires else "–"
        rows.append(f"<tr><td>{esc(rope_name(rope))}</td><td>{verdict_badge(rope)}</td><td>{esc(smallest)}</td>"
                    f'<td>{esc(wires_text)}</td><td>{len(rope["defects"])}</td></tr>')
    head = "<tr><th>Rope</th><th>Verdict</th><th>Smallest diameter</th><th>Broken wires in 6 d / 30 d</th><th>Findings</th></tr>"
    return f'<div class="wide"><table class="summary">{head}{"".join(rows)}</table></div>'


def record_rows(report: dict[str, Any]) -> list[tuple[str, str]]:
    """The facts a signed record needs, as (name, value) rows; unknown ones as a dash."""
    record = report.get("record", {})
    drone = record.get("drone", {})
    camera = drone.get("camera", {})
    pipeline = record.get("pipeline", {})
    ropes = record.get("ropes", {})
    battery, flight_s = report.get("battery_at_landing_pct"), report.get("flight_time_s")

    def text(value: Any) -> str:
        return "–" if value in (None, "") else str(value)

    camera_text = (f'{camera["width_px"]}x{camera["height_px"]} px, {camera["hfov_deg"]:g}x{camera["vfov_deg"]:g} degrees, '
                   f'{camera["fps"]:g} fps' if camera else "–")
    plugins = pipeline.get("plugins", {})
    pipeline_text = "–" if not pipeline else (
        f'recognition {pipeline.get("recognition")}, distance {pipeline.get("distance")}, diameter {pipeline.get("diameter")}, '
        f'defects {", ".join(pipeline.get("defects", []))}'
        + (f' ({", ".join(f"{name} {version}" for name, version in plugins.items())})' if plugins else "")
    )
    reference = ropes.get("reference_diameter_mm")
    ropes_text = "–" if not ropes else (
        f'{ropes.get("count")} x {ropes.get("nominal_diameter_mm"):g} mm nominal'
        + (f", {reference:g} mm measured at installation" if reference else "")
        + f', {text(ropes.get("construction"))}, {text(ropes.get("lay"))} lay, lay length {ropes.get("lay_length_mm"):g} mm; '
        f'numbered 1 to {ropes.get("count")} from the {text(ropes.get("numbered_from"))} as the drone faces them'
    )
    return [
        ("Date and time", text(record.get("started_at"))),
        ("Building", text(record.get("building", report.get("building")))),
        ("Lift", text(record.get("lift"))),
        ("Inspector", text(record.get("inspector"))),
        ("Mission", text(report.get("mission"))),
        ("Drone", text(drone.get("backend")) + (f' ({drone["uri"]})' if drone.get("uri") else "")
         + (" — simulated" if record.get("simulated") else "")),
        ("Camera", camera_text),
        ("Pipeline", pipeline_text),
        ("ropescout", text(record.get("ropescout_version", report.get("ropescout_version")))),
        ("Ropes", ropes_text),
        ("Flight", f'{OUTCOME_TEXT.get(report.get("outcome"), text(report.get("outcome")))}; landed: {"yes" if report.get("landed") else "NO"}; '
                   f'{text(report.get("landing_reason"))}'),
        ("Flight time", "–" if flight_s is None else f"{flight_s / 60:.1f} min ({flight_s:.0f} s)"),
        ("Battery at landing", "–" if battery is None else f"{battery:.0f} %"),
    ]


def thresholds_rows(report: dict[str, Any]) -> list[tuple[str, str]]:
    """The discard criteria applied, each with the standard it comes from."""
    thresholds = report.get("record", {}).get("thresholds", {})
    rows = []
    diameter = thresholds.get("diameter")
    if diameter:
        rows.append(("Diameter", f'monitor below {diameter["monitor_below_mm"]:.2f} mm ({diameter["monitor_pct"]:g} %), '
                                 f'discard below {diameter["replace_below_mm"]:.2f} mm ({diameter["replace_pct"]:g} %) of the '
                                 f'reference {diameter["reference_mm"]:g} mm; {diameter["source"]}'))
    wires = thresholds.get("broken_wires")
    if wires:
        rows.append(("Broken wires", f'discard at {wires["per_6d"]} in 6 d ({wires["per_6d_m"] * 1000:.0f} mm) or {wires["per_30d"]} '
                                     f'in 30 d ({wires["per_30d_m"] * 1000:.0f} mm), monitor from 1; {wires["source"]}'))
    for kind in known_kinds(report):
        info = kind_info(report, kind)
        if info["rule"]:
            rows.append((info["label"].capitalize(), info["rule"]))
    return rows


def table(rows: Sequence[tuple[str, str]], css_class: str) -> str:
    body = "".join(f"<tr><td>{esc(name)}</td><td>{esc(value)}</td></tr>" for name, value in rows)
    return f'<div class="wide"><table class="{css_class}">{body}</table></div>'


def events_table(events: list[dict[str, Any]]) -> str:
    """The flight's events in time order."""
    if not events:
        return '<p class="muted">No events.</p>'
    rows = "".join(f'<tr><td>{e["t_s"]:8.1f} s</td><td>{esc(e["what"])}</td></tr>' for e in events)
    return f'<div class="wide"><table class="events">{rows}</table></div>'


def history_section(report: dict[str, Any]) -> str:
    """Earlier inspections of the same lift, rope by rope, when there are any."""
    history = report.get("history")
    if not isinstance(history, dict) or not history.get("inspections"):
        return ""
    head = "<tr><th>Rope</th><th>Smallest diameter then → now</th><th>Loss per year</th><th>Limit reached</th><th>New findings</th></tr>"
    rows = "".join(
        f'<tr><td>Rope {esc(r["number"])}</td><td>{esc(r["change_text"])}</td><td>{esc(r["rate_text"])}</td>'
        f'<td>{esc(r["limit_text"])}</td><td>{esc(r["new_findings_text"])}</td></tr>'
        for r in history.get("ropes", [])
    )
    earlier = ", ".join(f'{i["started_at"]} ({i["flight"]})' for i in history["inspections"])
    return (f"<h2>History of this lift</h2><p>Compared with {len(history['inspections'])} earlier inspection(s): {esc(earlier)}.</p>"
            f'<div class="wide"><table class="summary">{head}{rows}</table></div>')


def legend(report: dict[str, Any]) -> str:
    """What the strip colours mean."""
    kinds = "".join(
        f'<span class="swatch" style="background:{esc(kind_info(report, kind)["colour"])}"></span>{esc(kind_info(report, kind)["label"])} &nbsp; '
        for kind in known_kinds(report)
    )
    return (f'<p class="muted">{kinds}<span class="swatch" style="background:#4a5563"></span>inspected &nbsp; '
            '<span class="swatch" style="background:#d9d9d9"></span>not inspected</p>')


def signature_block() -> str:
    """Blank lines for the engineer who signs the printed record."""
    return ('<table class="sign"><tr><td class="label">Examined by</td><td></td><td class="label">Date</td><td></td></tr>'
            '<tr><td class="label">Signature</td><td></td><td class="label">Next examination</td><td></td></tr></table>')


def render_html(report: dict[str, Any]) -> str:
    """The whole report page from the ``report.json`` content."""
    coverage = report["coverage"]
    rope_length_m = coverage["rope_length_m"]
    outcome = report.get("outcome")
    action = report.get("action", "not inspected" if outcome == "unsafe" else "ok")
    headline = report.get("headline") or OUTCOME_TEXT.get(outcome, str(outcome)).capitalize()
    simulated = report.get("record", {}).get("simulated")
    title = f'ropescout report: {report["mission"]}'
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{esc(title)}</title><style>{CSS}</style></head><body>"
        + ('<p class="simulated">SIMULATED FLIGHT: the ropes in this report are the simulator\'s, not a real lift\'s.</p>' if simulated else "")
        + f'<p class="headline action-{ACTION_CLASS.get(action, "monitor")}">{esc(headline)}</p>'
        f'<p class="sub">{esc(OUTCOME_TEXT.get(outcome, outcome)).capitalize()}: {esc(report["landing_reason"])}. '
        f'Rope inspected: <strong>{esc(metres(coverage["inspected_m"]))}</strong> of {esc(metres(rope_length_m))} '
        f'(<strong>{coverage["fraction"]:.0%}</strong>).</p>'
        f"{summary_table(report)}"
        f"<h2>Record</h2>{table(record_rows(report), 'record')}"
        + (f"<h2>Discard criteria</h2>{table(thresholds_rows(report), 'record')}" if thresholds_rows(report) else "")
        + history_section(report)
        + f"<h2>Ropes</h2>{legend(report)}"
        + "".join(rope_section(report, rope, rope_length_m) for rope in report["ropes"])
        + f"<h2>Events</h2>{events_table(report['events'])}"
        f"{signature_block()}"
        f'<p class="muted">ropescout {esc(report.get("record", {}).get("ropescout_version", report.get("ropescout_version", "")))}</p>'
        "</body></html>\n"
    )
