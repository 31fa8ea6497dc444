"""The default plugin set: perception that measures instead of matching a template.

Recognition finds bright bands that carry the strand texture (so "no rope" is an answer, and rails and
cables are not ropes); distance comes from the strand pitch and the rope spacing, never from the
rope's width; the diameter is then measured from sub-pixel edges; rust and rouge are told apart by
white-balanced hue; broken wires are bright strokes beside the rope. The rope geometry is the host's
``ropes`` (the mission's); ``pipeline.options.default`` holds only tuning (see ``docs/default-plugins.md``).
"""

from __future__ import annotations

from typing import Any

from mission import hookimpl
from mission.api import Defect, Frame, Reading, RopeConstruction, RopeDetection, RopeGeometry, Telemetry, TrustEnvelope
from plugins.default.analysis import frame_analysis, known_analysis
from plugins.default.diameter import MAX_SIGMA, diameter_reading, patch_on_window
from plugins.default.options import DefaultOptions, settings_for
from plugins.default.recognition import detection_of
from plugins.default.tracking import measured_construction
from plugins.default.wires import wire_defects


def _options(options: Any) -> DefaultOptions:
    """The validated options, whether the host passes the model, a plain dict or nothing."""
    return options if isinstance(options, DefaultOptions) else DefaultOptions.model_validate(options or {})


@hookimpl
def ropescout_options_model() -> type[DefaultOptions]:
    """The model of ``pipeline.options.default``."""
    return DefaultOptions


@hookimpl
def ropescout_recognise_ropes(frame: Frame, telemetry: Telemetry | None, ropes: RopeGeometry | None, options: Any) -> list[RopeDetection]:
    """The ropes in view, left to right; [] when there is none."""
    analysis = frame_analysis(frame, settings_for(_options(options), ropes), telemetry)
    return [detection_of(band, frame.intrinsics) for band in analysis.bands]


@hookimpl
def ropescout_estimate_distance(
    frame: Frame, detection: RopeDetection, telemetry: Telemetry | None, ropes: RopeGeometry | None, options: Any
) -> Reading | None:
    """Distance to the rope's axis in cm, with its standard deviation: every cue the frame offers fused."""
    analysis = frame_analysis(frame, settings_for(_options(options), ropes), telemetry)
    index = analysis.band_of(detection)
    reading = None if index is None else analysis.ranges[index]
    return None if reading is None else Reading(100 * reading.distance_m, 100 * reading.sigma_m)


@hookimpl
def ropescout_measure_diameter(
    frame: Frame, detection: RopeDetection, distance_cm: float | None, ropes: RopeGeometry | None, options: Any,
    detections: list[RopeDetection],
) -> Reading | None:
    """Diameter over the crests in mm on the middle rows, scaled by a distance that is not from the width,
    with its standard deviation; none where rust or rouge reaches those rows (its edges assume bare steel).
    The frame's ropes are looked for where ``detections`` (the frame's record) has them."""
    opts = _options(options)
    settings = settings_for(opts, ropes)
    analysis = frame_analysis(frame, settings, recorded=detections)
    index = analysis.band_of(detection)
    reading = None if index is None else analysis.ranges[index]
    if reading is None or reading.scale_m is None:  # a distance from the width would read the nominal back
        return None
    band = analysis.bands[index]
    patches = [d.box_px for d in analysis.colour_defects_of(index, frame, opts) if d.box_px is not None]
    if patch_on_window(patches, band, reading.scale_m, settings, frame.intrinsics):
        return None
    return diameter_reading(band, reading, settings, frame.intrinsics)


@hookimpl
def ropescout_trust_envelope(options: Any) -> TrustEnvelope:
    """Where the readings hold: ``trusted_distance_cm``, ropes wide enough and whole, edges sharp enough, and
    within ``trusted_bearing_deg`` of the camera's axis: farther out the limbs' shading spreads over more pixels
    and the edges read inward (400 rendered frames of 11.67 mm ropes 34 cm away: diameters 0.3 to 2 % thin
    within 25 degrees, 3.9 % at 30 to 35 and 4.9 % at 35 to 40; a flight's outer ropes at 35 degrees read
    5.3 % thin where its ropes at 6 degrees read 0.6 % thick, and gave six false under-size findings)."""
    opts = _options(options)
    return TrustEnvelope(distance_cm=opts.trusted_distance_cm, min_width_px=opts.trusted_width_px, whole_rope=True,
                         max_edge_blur_px=opts.trusted_edge_blur_px, max_bearing_deg=opts.trusted_bearing_deg,
                         max_relative_sigma=MAX_SIGMA)


@hookimpl
def ropescout_rope_construction(ropes: RopeGeometry | None, options: Any) -> RopeConstruction | None:
    """The strand pitch (and lay length, with the strands told) measured over the last flight with these ropes."""
    return measured_construction(settings_for(_options(options), ropes))


@hookimpl
def ropescout_detect_defects(
    frame: Frame, detection: RopeDetection, distance_cm: float | None, ropes: RopeGeometry | None, options: Any,
    detections: list[RopeDetection],
) -> list[Defect]:
    """Rust, rouge and broken wires on one rope in one frame (under-size is the host's, from the diameter).
    The frame's ropes are looked for where ``detections`` (the frame's record) has them."""
    opts = _options(options)
    # the analysis recognition made of the frame, else a new one
    analysis = known_analysis(frame, opts) or frame_analysis(frame, settings_for(opts, ropes), recorded=detections)
    index = analysis.band_of(detection)
    if index is None:
        return []
    band = analysis.bands[index]
    neighbours = tuple(analysis.bands[i].center_px if 0 <= i < len(analysis.bands) else None for i in (index - 1, index + 1))
    defects = analysis.colour_defects_of(index, frame, opts) + wire_defects(analysis.gray, frame.seq, band, neighbours, opts)
    return [Defect(d.kind, d.severity, detection.index, box_px=d.box_px, evidence_seq=d.evidence_seq) for d in defects]
