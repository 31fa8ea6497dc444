"""The paper's distance model: the torch makes a nearer rope whiter, y_cm = a ln(x) + b."""

from __future__ import annotations

import math

import numpy as np

from mission.api import Frame, RopeDetection
from plugins.paper.options import PaperOptions
from plugins.paper.white import gray_u8, white_mask


def rope_white_count_px(frame: Frame, detection: RopeDetection, white_threshold: int) -> int:
    """White pixels in the detection's column band: the paper's x, counted for the rope only."""
    width_px = frame.image.shape[1]
    x0 = max(0, int(np.floor(detection.left_px)))
    x1 = min(width_px, int(np.ceil(detection.right_px)) + 1)
    if x1 <= x0:
        return 0
    band = gray_u8(frame.image[:, x0:x1])
    return int(np.count_nonzero(white_mask(band, white_threshold)))


def distance_from_white_cm(white_px: int, a: float, b: float) -> float | None:
    """The logarithmic model y = a ln(x) + b in cm; None for no white pixel (the model has no value there)."""
    return a * math.log(white_px) + b if white_px > 0 else None


def estimate_distance_cm(frame: Frame, detection: RopeDetection, options: PaperOptions) -> float | None:
    """Camera-to-rope distance in cm from the rope's white-pixel count."""
    white_px = rope_white_count_px(frame, detection, options.white_threshold)
    return distance_from_white_cm(white_px, options.distance_a, options.distance_b)
