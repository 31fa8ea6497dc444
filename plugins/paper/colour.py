"""The paper's rust and rouge detection: pixels of the rope's box that fall in an HSV range."""

from __future__ import annotations

import cv2
import numpy as np

from mission.api import Defect, Frame, RopeDetection
from plugins.paper.options import HsvRange, PaperOptions


def clipped_box_px(box_px: tuple[int, int, int, int], shape: tuple[int, ...]) -> tuple[int, int, int, int]:
    """``box_px`` (x, y, w, h) cut to the image, possibly empty."""
    x, y, w, h = box_px
    x0, y0 = max(0, x), max(0, y)
    x1, y1 = min(shape[1], x + w), min(shape[0], y + h)
    return x0, y0, max(0, x1 - x0), max(0, y1 - y0)


def hsv_mask(hsv: np.ndarray, colour: HsvRange) -> np.ndarray:
    """255 where a pixel of the HSV image lies in ``colour`` (hue may wrap through 0), else 0."""
    low_sv, high_sv = (colour.sat_min, colour.val_min), (colour.sat_max, colour.val_max)
    if colour.hue_min <= colour.hue_max:
        return cv2.inRange(hsv, (colour.hue_min, *low_sv), (colour.hue_max, *high_sv))
    return cv2.inRange(hsv, (colour.hue_min, *low_sv), (179, *high_sv)) | cv2.inRange(hsv, (0, *low_sv), (colour.hue_max, *high_sv))


def colour_defect(frame: Frame, detection: RopeDetection, kind: str, colour: HsvRange, fraction_min: float) -> Defect | None:
    """A ``kind`` defect when at least ``fraction_min`` of the rope's box is in ``colour``; severity is that fraction."""
    x, y, w, h = clipped_box_px(detection.box_px, frame.image.shape)
    if w == 0 or h == 0:
        return None
    hsv = cv2.cvtColor(frame.image[y : y + h, x : x + w], cv2.COLOR_BGR2HSV)
    mask = hsv_mask(hsv, colour)
    fraction = cv2.countNonZero(mask) / (w * h)
    if fraction < fraction_min or fraction == 0:
        return None
    bx, by, bw, bh = cv2.boundingRect(mask)
    return Defect(kind=kind, severity=float(fraction), rope=detection.index, box_px=(x + bx, y + by, bw, bh), evidence_seq=frame.seq)


def rust_defect(frame: Frame, detection: RopeDetection, options: PaperOptions) -> Defect | None:
    """Rust (orange-brown oxide) on the rope, by the paper's HSV range."""
    return colour_defect(frame, detection, "rust", options.rust_hsv, options.colour_fraction_min)


def rouge_defect(frame: Frame, detection: RopeDetection, options: PaperOptions) -> Defect | None:
    """Rouge (dark red fretting powder) on the rope, by the paper's HSV range."""
    return colour_defect(frame, detection, "rouge", options.rouge_hsv, options.colour_fraction_min)
