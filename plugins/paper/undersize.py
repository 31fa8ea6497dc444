"""The paper's under-size check: the rope's two edges by adaptive threshold, morphology, thinning and
Hough lines; their distance apart in px, scaled to mm by the rope's distance and the camera's focal length."""

from __future__ import annotations

import math

import cv2
import numpy as np

from mission.api import Frame, RopeDetection
from plugins.paper.options import PaperOptions
from plugins.paper.thinning import zhang_suen_thin
from plugins.paper.white import gray_u8


def measuring_window_px(frame: Frame, detection: RopeDetection, band_frac: float) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1) of the rope's column strip, half a rope width wider each side, over the middle band of rows."""
    height_px, width_px = frame.image.shape[:2]
    margin_px = max(3.0, detection.width_px / 2)
    x0 = max(0, int(np.floor(detection.left_px - margin_px)))
    x1 = min(width_px, int(np.ceil(detection.right_px + margin_px)) + 1)
    half_band_px = max(2, int(round(height_px * band_frac / 2)))
    return x0, max(0, height_px // 2 - half_band_px), x1, min(height_px, height_px // 2 + half_band_px)


def rope_region(gray_band: np.ndarray, options: PaperOptions) -> np.ndarray:
    """Pixels brighter than their neighbourhood (adaptive threshold), closed then opened: the rope as 255."""
    binary = cv2.adaptiveThreshold(
        gray_band, 255, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY, options.adaptive_block_px, options.adaptive_c
    )
    kernel = np.ones((options.morph_kernel_px, options.morph_kernel_px), np.uint8)
    return cv2.morphologyEx(cv2.morphologyEx(binary, cv2.MORPH_CLOSE, kernel), cv2.MORPH_OPEN, kernel)


def region_outline(region: np.ndarray) -> np.ndarray:
    """The region's left and right boundary pixels, thinned to one pixel (Zhang–Suen)."""
    boundary = cv2.subtract(region, cv2.erode(region, np.ones((1, 3), np.uint8), borderType=cv2.BORDER_REPLICATE))
    return zhang_suen_thin(boundary)


def vertical_lines_x_px(outline: np.ndarray, options: PaperOptions) -> np.ndarray:
    """x at the outline's middle row of every near-vertical Hough line segment (HoughLinesP)."""
    height_px = outline.shape[0]
    lines = cv2.HoughLinesP(
        outline,
        1,
        math.pi / 180,
        options.hough_threshold,
        minLineLength=max(2.0, options.hough_min_length_frac * height_px),
        maxLineGap=options.hough_max_gap_px,
    )
    if lines is None:
        return np.empty(0)
    x1, y1, x2, y2 = lines.reshape(-1, 4).astype(float).T
    upright = np.degrees(np.arctan2(np.abs(x2 - x1), np.abs(y2 - y1))) <= options.edge_max_tilt_deg
    x1, y1, x2, y2 = x1[upright], y1[upright], x2[upright], y2[upright]
    dy = np.where(y2 != y1, y2 - y1, 1.0)
    return x1 + (x2 - x1) * ((height_px - 1) / 2 - y1) / dy


def rope_width_px(frame: Frame, detection: RopeDetection, options: PaperOptions) -> float | None:
    """The rope's width in px between its left and right Hough edge lines, or None without both."""
    x0, y0, x1, y1 = measuring_window_px(frame, detection, options.undersize_band_frac)
    region = rope_region(gray_u8(frame.image[y0:y1]), options)
    outline = region_outline(np.ascontiguousarray(region[:, x0:x1]))
    xs = vertical_lines_x_px(outline, options) + x0
    centre = detection.center_x_px
    lefts, rights = xs[xs < centre], xs[xs > centre]
    if lefts.size == 0 or rights.size == 0:
        return None
    left = lefts[np.argmin(np.abs(lefts - detection.left_px))]
    right = rights[np.argmin(np.abs(rights - detection.right_px))]
    return float(right - left + 1)


def diameter_from_width_mm(width_px: float, distance_cm: float, fx_px: float) -> float:
    """Pinhole scaling of a width in px at ``distance_cm`` to mm."""
    return width_px * distance_cm * 10.0 / fx_px


def measure_diameter_mm(frame: Frame, detection: RopeDetection, distance_cm: float | None, options: PaperOptions) -> float | None:
    """The rope's diameter in mm on this frame (for the host's per-rope profile), or None if it cannot be measured."""
    if distance_cm is None or distance_cm <= 0:
        return None
    width_px = rope_width_px(frame, detection, options)
    return None if width_px is None else diameter_from_width_mm(width_px, distance_cm, frame.intrinsics.fx_px)
