"""The paper's rope recognition: a white-pixel gate, then normalised-correlation template matching.

The template is a synthetic rope seen from the front: a bright vertical bar between two dark sides,
shorter than the frame. Every column's score is its best match over the heights the template can take;
the rope's edges come from the bright band of the frame's column profile around each peak.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

from mission.api import Frame, RopeDetection, position_class
from plugins.paper.options import PaperOptions
from plugins.paper.white import gray_u8, white_count_px


@lru_cache(maxsize=8)
def rope_template(bar_px: int, side_px: int, height_px: int) -> np.ndarray:
    """The synthetic rope template, uint8: dark side, bright bar, dark side (made once per size)."""
    template = np.zeros((height_px, bar_px + 2 * side_px), np.uint8)
    template[:, side_px : side_px + bar_px] = 255
    template.setflags(write=False)
    return template


def column_profile(gray: np.ndarray, smooth_px: int) -> np.ndarray:
    """Mean gray level of each column, box-smoothed along x: a 1xW float32 row."""
    profile = gray.mean(axis=0, dtype=np.float32)[None, :]
    return cv2.blur(profile, (smooth_px, 1), borderType=cv2.BORDER_REPLICATE) if smooth_px > 1 else profile


def match_scores(gray: np.ndarray, template: np.ndarray) -> np.ndarray:
    """Best TM_CCOEFF_NORMED score over y of the template centred on each column (NaN where it does not fit)."""
    (height_px, width_px), (t_height_px, t_width_px) = gray.shape, template.shape
    scores = np.full(width_px, np.nan, np.float32)
    if width_px >= t_width_px:
        fitted = template[: min(t_height_px, height_px)]
        half = t_width_px // 2
        scores[half : half + width_px - t_width_px + 1] = cv2.matchTemplate(gray, fitted, cv2.TM_CCOEFF_NORMED).max(axis=0)
    return scores


def peak_columns_px(scores: np.ndarray, score_min: float, radius_px: int) -> np.ndarray:
    """Columns whose score is at least ``score_min`` and the largest within ``radius_px`` (NMS across x), left to right."""
    filled = np.nan_to_num(scores, nan=-1.0).astype(np.float32)[None, :]
    local_max = cv2.dilate(filled, np.ones((1, 2 * radius_px + 1), np.uint8))[0]
    candidates = np.flatnonzero((filled[0] >= score_min) & (filled[0] >= local_max))
    kept: list[int] = []
    for column in candidates[np.argsort(-filled[0, candidates], kind="stable")]:
        if all(abs(column - other) > radius_px for other in kept):
            kept.append(int(column))
    return np.array(sorted(kept), dtype=int)


def band_edges_px(profile: np.ndarray, center_px: int, half_window_px: int, level: float) -> tuple[float, float]:
    """Sub-pixel edges of the bright band around ``center_px``: where the profile crosses ``level`` of the way from the window's floor to the peak."""
    row = profile[0]
    lo, hi = max(0, center_px - half_window_px), min(row.size - 1, center_px + half_window_px)
    peak = row[max(lo, center_px - 1) : center_px + 2].max()
    cut = row[lo : hi + 1].min() + level * (peak - row[lo : hi + 1].min())
    below_left = np.flatnonzero(row[lo : center_px + 1] < cut)
    below_right = np.flatnonzero(row[center_px : hi + 1] < cut)
    left = _crossing(row, lo + below_left[-1], +1, cut) if below_left.size else float(lo)
    right = _crossing(row, center_px + below_right[0], -1, cut) if below_right.size else float(hi)
    return float(left), float(right)


def _crossing(row: np.ndarray, dark_px: int, step: int, cut: float) -> float:
    """Where the profile crosses ``cut`` between the dark column and its bright neighbour ``dark_px + step``."""
    dark, bright = float(row[dark_px]), float(row[dark_px + step])
    return dark_px + step * (cut - dark) / (bright - dark) if bright != dark else float(dark_px)


def recognise_ropes(frame: Frame, options: PaperOptions) -> list[RopeDetection]:
    """Every rope the paper's method sees in ``frame``, left to right; [] outside the white-pixel gate."""
    gray = gray_u8(frame.image)
    gate_min, gate_max = options.white_gate_px
    if not gate_min <= white_count_px(gray, options.white_threshold) <= gate_max:
        return []
    template = rope_template(options.template_bar_px, options.template_side_px, options.template_height_px)
    scores = match_scores(gray, template)
    profile = column_profile(gray, options.profile_smooth_px)
    radius_px = template.shape[1] // 2
    height_px, width_px = gray.shape
    detections = []
    for column in peak_columns_px(scores, options.template_score_min, radius_px):
        left, right = band_edges_px(profile, int(column), template.shape[1], options.edge_level)
        x0 = int(np.floor(left))
        detections.append(
            RopeDetection(
                center_x_px=(left + right) / 2,
                left_px=left,
                right_px=right,
                score=float(scores[column]),
                box_px=(x0, 0, int(np.ceil(right)) - x0 + 1, height_px),
                position_class=position_class(left, right, width_px),
            )
        )
    return detections
