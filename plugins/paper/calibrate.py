"""Calibrating the torch for the paper's distance model y_cm = a ln(x) + b on labelled frames.

x is the rope's white-pixel count (``plugins.paper``'s counting, over the column band of the detection
matched to a labelled rope), y its labelled distance; a and b are the least-squares fit of y on ln x. The
result goes into the mission file as ``pipeline.options.paper``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pluggy

from mission.api import (
    EXIT_COMPLETE,
    CliCommand,
    Frame,
    Pipeline,
    UsageError,
    image_intrinsics,
    match_ropes,
    pipeline_for_set,
    read_camera,
    read_image,
    read_labels,
)
from plugins.paper.distance import rope_white_count_px
from plugins.paper.options import PaperOptions

MIN_SAMPLES = 3


class CalibrationError(Exception):
    """The frames cannot calibrate the model: one line saying why."""


@dataclass(frozen=True)
class DistanceFit:
    """The fitted y_cm = a ln(x) + b, its R^2 on the samples, and how many samples it rests on."""

    a: float
    b: float
    r2: float | None
    samples: int


def white_px_samples(frames_dir: Path, pipeline: Pipeline) -> tuple[np.ndarray, np.ndarray]:
    """(white-pixel count, labelled distance in cm) of every labelled rope the pipeline finds with white pixels.

    Raises ``CalibrationError`` when the folder has no labelled rope or no distance label."""
    labels = read_labels(frames_dir)
    ranged = [label for label in labels if label.positions_known and any(r.distance_cm is not None for r in label.ropes or ())]
    if not any(label.ropes for label in labels):
        raise CalibrationError(f"{frames_dir}: no labelled rope in {len(labels)} frames; calibration needs frames of ropes")
    if not ranged:
        raise CalibrationError(f"{frames_dir}: no rope has both a center_x_px and a distance_cm label; calibration needs both")
    threshold = PaperOptions.model_validate(pipeline.recognition_options or {}).white_threshold
    camera = read_camera(frames_dir)
    white_px, distance_cm = [], []
    for label in ranged:
        image = read_image(frames_dir, label)
        frame = Frame(image, 0.0, 0, image_intrinsics(label.camera or camera, image, label.image))
        detections = pipeline.find_ropes(frame, None)
        for t, d in match_ropes(label.ropes or (), detections):
            truth_cm = label.ropes[t].distance_cm
            count_px = rope_white_count_px(frame, detections[d], threshold)
            if truth_cm is not None and count_px > 0:
                white_px.append(count_px)
                distance_cm.append(truth_cm)
    return np.array(white_px, float), np.array(distance_cm, float)


def fit_log_distance(white_px: np.ndarray, distance_cm: np.ndarray) -> DistanceFit:
    """Least-squares a, b of distance_cm = a ln(white_px) + b; raises ``CalibrationError`` on too few samples."""
    if white_px.size < MIN_SAMPLES or np.ptp(np.log(white_px)) == 0:
        raise CalibrationError(f"{white_px.size} usable samples (ropes found with white pixels and a distance label); "
                               f"the fit needs at least {MIN_SAMPLES} with different counts")
    ln_x = np.log(white_px)
    a, b = np.polyfit(ln_x, distance_cm, 1)
    residual = distance_cm - (a * ln_x + b)
    spread = float(((distance_cm - distance_cm.mean()) ** 2).sum())
    r2 = 1 - float(residual @ residual) / spread if spread > 0 else None
    return DistanceFit(float(a), float(b), r2, int(white_px.size))


def calibrate(frames_dir: Path, pipeline: Pipeline) -> DistanceFit:
    """The paper's distance model fitted to a labelled-frames folder, ropes found by ``pipeline``'s recognition."""
    return fit_log_distance(*white_px_samples(frames_dir, pipeline))


def options_snippet(fit: DistanceFit) -> str:
    """The mission-file lines that range with the paper's model and its fitted coefficients."""
    return f"pipeline:\n  distance: paper\n  options:\n    paper: {{distance_a: {fit.a:.4f}, distance_b: {fit.b:.4f}}}\n"


def format_fit(fit: DistanceFit) -> str:
    """What ``ropescout calibrate`` prints: the coefficients, R^2, the sample count and the mission snippet."""
    r2 = "n/a" if fit.r2 is None else f"{fit.r2:.4f}"
    return (f"y_cm = a ln(x) + b, x = the rope's white pixels, fitted on {fit.samples} ropes\n"
            f"a = {fit.a:.4f}  b = {fit.b:.4f}  R^2 = {r2}\n"
            f"in the mission file:\n{options_snippet(fit)}")


def _calibrate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("frames_dir", type=Path, metavar="FRAMES_DIR")
    parser.add_argument("--pipeline", metavar="NAME", default="paper", help="plugin set whose recognition finds the ropes (default paper)")


def _run_calibrate(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    try:
        fit = calibrate(args.frames_dir, pipeline_for_set(pm, args.pipeline))
    except CalibrationError as exc:
        raise UsageError(str(exc)) from exc
    print(format_fit(fit), end="")
    return EXIT_COMPLETE


CALIBRATE_COMMAND = CliCommand("calibrate", "fit the paper's distance model to labelled frames", _calibrate_arguments, _run_calibrate)
