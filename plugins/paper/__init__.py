"""The paper's method as a plugin set (baseline): "Autonomous Elevator Inspection with Unmanned Aerial Vehicle".

White-pixel gate and template matching for the rope, a logarithmic white-pixel distance model,
HSV rust and rouge, and an under-size check from Hough edge lines. Options: ``pipeline.options.paper``.
"""

from __future__ import annotations

from typing import Any

from mission import hookimpl
from mission.api import (
    CliCommand,
    Defect,
    Frame,
    RopeDetection,
    RopeGeometry,
    Telemetry,
)
from plugins.paper.calibrate import CALIBRATE_COMMAND
from plugins.paper.colour import rouge_defect, rust_defect
from plugins.paper.distance import estimate_distance_cm
from plugins.paper.options import PaperOptions
from plugins.paper.recognition import recognise_ropes
from plugins.paper.undersize import measure_diameter_mm


def _options(options: Any) -> PaperOptions:
    """The validated options, whether the host passes the model, a plain dict or nothing."""
    return options if isinstance(options, PaperOptions) else PaperOptions.model_validate(options or {})


@hookimpl
def ropescout_options_model() -> type[PaperOptions]:
    """The model of ``pipeline.options.paper``."""
    return PaperOptions


@hookimpl
def ropescout_recognise_ropes(frame: Frame, telemetry: Telemetry | None, options: Any) -> list[RopeDetection]:
    """The ropes in view, left to right (gate, then template matching)."""
    return recognise_ropes(frame, _options(options))


@hookimpl
def ropescout_estimate_distance(frame: Frame, detection: RopeDetection, telemetry: Telemetry | None, options: Any) -> float | None:
    """Distance to the rope in cm from its white-pixel count."""
    return estimate_distance_cm(frame, detection, _options(options))


@hookimpl
def ropescout_detect_defects(
    frame: Frame, detection: RopeDetection, distance_cm: float | None, ropes: RopeGeometry, options: Any
) -> list[Defect]:
    """Rust and rouge on one rope in one frame (under-size is judged by the host from the diameter hook)."""
    opts = _options(options)
    found = (rust_defect(frame, detection, opts), rouge_defect(frame, detection, opts))
    return [defect for defect in found if defect is not None]


@hookimpl
def ropescout_measure_diameter(frame: Frame, detection: RopeDetection, distance_cm: float | None, options: Any) -> float | None:
    """The paper's width between the two Hough edge lines, scaled by the distance."""
    return measure_diameter_mm(frame, detection, distance_cm, _options(options))


@hookimpl
def ropescout_cli_commands() -> list[CliCommand]:
    """``ropescout calibrate``: fit the torch distance model to labelled frames."""
    return [CALIBRATE_COMMAND]
