"""Evidence images for the report: a crop of the rope itself around a finding, enlarged, with the defect boxed
and a millimetre scale, and the whole frame with the rope outlined and the defect boxed, to link to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

BOX_BGR = (0, 0, 255)
ROPE_BGR = (0, 220, 255)
SCALE_BGR = (255, 255, 255)
CROP_HEIGHT_PX = 240
"""Evidence crops are enlarged (or reduced) to this height, so every thumbnail reads alike."""
ROPE_MARGIN_DIAMETERS = 1.5
"""Room on each side of the rope in a crop, in rope widths: enough for a wire sticking out."""
MIN_CROP_ROWS = 48
MAX_ROWS_PER_COLUMN = 2.0
"""A crop is at most this many times taller than wide: a long finding shows its middle, boxed past the edges."""
MIN_CROP_WIDTH_PX = 110
"""Crops narrower than this after enlarging are padded with black, so the scale and its label fit."""


@dataclass(frozen=True)
class EvidenceSite:
    """Where a finding is in its frame: the defect's box, the rope's edges, and the scale."""

    box_px: tuple[int, int, int, int]
    rope_left_px: float
    rope_right_px: float
    px_per_mm: float
    """Image pixels per millimetre at the rope (from the camera and the distance, or the rope's width)."""


def px_per_mm(fx_px: float, distance_cm: float | None, rope_width_px: float, nominal_mm: float) -> float:
    """Pixels per mm at the rope: the focal length over the distance when known, else the width over the nominal."""
    if distance_cm is not None and distance_cm > 0:
        return fx_px / (10.0 * distance_cm)
    return max(rope_width_px, 1.0) / nominal_mm


def crop_window_px(site: EvidenceSite, rows: int, cols: int) -> tuple[int, int, int, int]:
    """The (x0, y0, x1, y1) window of a rope crop: the rope and its margins across, the defect and as much
    again above and below along, within the image."""
    x, y, w, h = site.box_px
    rope_width_px = max(site.rope_right_px - site.rope_left_px, 2.0)
    margin_px = ROPE_MARGIN_DIAMETERS * rope_width_px
    left = min(site.rope_left_px - margin_px, x - 4)
    right = max(site.rope_right_px + margin_px, x + w + 4)
    half_rows = min(max(h / 2 + 4, MIN_CROP_ROWS / 2, right - left), MAX_ROWS_PER_COLUMN * (right - left) / 2)
    centre_row = y + h / 2
    half_rows = max(half_rows, MIN_CROP_ROWS / 2)
    x0, x1 = max(0, math.floor(left)), min(cols, math.ceil(right))
    y0, y1 = max(0, math.floor(centre_row - half_rows)), min(rows, math.ceil(centre_row + half_rows))
    return x0, y0, max(x1, x0 + 1), max(y1, y0 + 1)


def rope_crop(image: np.ndarray, site: EvidenceSite) -> np.ndarray:
    """The rope around the finding, enlarged to ``CROP_HEIGHT_PX`` rows, the defect boxed and a mm scale drawn.

    Boxes are drawn after enlarging, so a thin line stays visible at any thumbnail size.
    """
    rows, cols = image.shape[:2]
    x0, y0, x1, y1 = crop_window_px(site, rows, cols)
    zoom = CROP_HEIGHT_PX / (y1 - y0)
    crop = cv2.resize(image[y0:y1, x0:x1], (max(1, round((x1 - x0) * zoom)), CROP_HEIGHT_PX),
                      interpolation=cv2.INTER_CUBIC if zoom > 1 else cv2.INTER_AREA)
    x, y, w, h = site.box_px
    thickness = max(2, round(CROP_HEIGHT_PX / 120))
    cv2.rectangle(crop, (round((x - x0) * zoom) - thickness, round((y - y0) * zoom) - thickness),
                  (round((x + w - x0) * zoom) + thickness, round((y + h - y0) * zoom) + thickness), BOX_BGR, thickness)
    pad = max(0, MIN_CROP_WIDTH_PX - crop.shape[1])
    if pad:
        crop = cv2.copyMakeBorder(crop, 0, 0, pad // 2, pad - pad // 2, cv2.BORDER_CONSTANT, value=(0, 0, 0))
    return with_scale_bar(crop, site.px_per_mm * zoom)


def scale_bar_mm(px_per_mm: float, max_px: float) -> float:
    """The longest round length (1, 2, 5, 10, 20, 50 mm...) that fits in ``max_px``."""
    best = 1.0
    for decade in (1, 10, 100):
        for step in (1, 2, 5):
            if step * decade * px_per_mm <= max_px:
                best = step * decade
    return best


def with_scale_bar(image: np.ndarray, px_per_mm: float) -> np.ndarray:
    """``image`` with a white bar of a round number of mm and its label in the bottom left corner, on a dark band."""
    band_px = 22
    out = np.vstack([image, np.zeros((band_px, image.shape[1], 3), np.uint8)])
    length_mm = scale_bar_mm(px_per_mm, max(image.shape[1] * 0.45, 8))
    bar_px = max(1, round(length_mm * px_per_mm))
    top = image.shape[0] + 6
    cv2.rectangle(out, (4, top), (4 + bar_px, top + 4), SCALE_BGR, -1)
    cv2.putText(out, f"{length_mm:g} mm", (8 + bar_px, top + 10), cv2.FONT_HERSHEY_SIMPLEX, 0.4, SCALE_BGR, 1, cv2.LINE_AA)
    return out


def full_frame(image: np.ndarray, site: EvidenceSite) -> np.ndarray:
    """The whole frame, enlarged twice for a small camera, with the rope's edges marked and the defect boxed."""
    zoom = 2 if image.shape[0] < 480 else 1
    out = cv2.resize(image, None, fx=zoom, fy=zoom, interpolation=cv2.INTER_NEAREST) if zoom > 1 else image.copy()
    rows = out.shape[0]
    for edge_px in (site.rope_left_px, site.rope_right_px):
        column = round(edge_px * zoom)
        for top in range(0, rows, 12):  # dashed, so the rope itself stays visible
            cv2.line(out, (column, top), (column, min(top + 6, rows - 1)), ROPE_BGR, 1)
    x, y, w, h = site.box_px
    cv2.rectangle(out, (x * zoom - 2, y * zoom - 2), ((x + w) * zoom + 1, (y + h) * zoom + 1), BOX_BGR, 2)
    return out
