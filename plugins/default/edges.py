"""Sub-pixel rope edges from the row-mean profile of a straightened rope.

Averaged over whole strand periods every limb pixel has seen crests and valleys alike, so the mean
profile is the crest envelope's silhouette, blurred only by the resampling. Each edge is then placed by
area: the coverage of the pixels that straddle it is their brightness above the wall as a fraction of
the rope's just inside, which is exact for a blurred step whatever the blur.
"""

from __future__ import annotations

import numpy as np

EXTRAPOLATION_STEPS = 3
"""Rounds of placing the edge and extrapolating the rope's shading inward of it to the edge (limb darkening)."""
EDGE_LEVEL = 0.5
BLUR_LEVELS = (0.2, 0.8)
BLURRED_RAMP_PX, SMEARED_DIAMETER_RAMP_PX = 3, 4
"""An edge that takes this many pixels to rise from 20% to 80% of the rope's level is smeared by horizontal
motion blur (a sharp one, limb and JPEG included, takes one or two): the area rule's limb extrapolation
fails on it (a 9 px blur reads 15% wide). The half-level crossing places it to a pixel, good enough to
find and range the rope, not to measure a 6% loss: the diameter gives no answer from an edge smeared
over the second number of pixels."""
"""Where the profile crosses from wall to rope, as a fraction of the rope's peak above the wall."""


def left_edge_px(profile: np.ndarray, smeared: bool = True) -> float | None:
    """The rope's left edge in profile columns (pixel centres at integers), the wall being the first two columns.

    ``smeared``: where the edge is smeared by motion blur, place it at the half-level crossing; else (the
    diameter's choice) return None there."""
    peak_at = int(np.argmax(profile))
    return _rising_edge_px(profile[: peak_at + 1], float(profile[:2].mean()), float(profile[peak_at]), smeared)


def right_edge_px(profile: np.ndarray, smeared: bool = True) -> float | None:
    """The rope's right edge in profile columns, the wall being the last two columns (``smeared``: as for the left)."""
    edge = left_edge_px(profile[::-1], smeared)
    return None if edge is None else profile.size - 1 - edge


def _rising_edge_px(rising: np.ndarray, wall: float, peak: float, smeared: bool) -> float | None:
    """The edge of a profile that rises from the wall (index 0) to the peak (last index), by area."""
    if peak - wall <= 0:
        return None
    crossed = np.flatnonzero(rising >= wall + EDGE_LEVEL * (peak - wall))
    if crossed.size == 0 or crossed[0] == 0:
        return None
    first = int(crossed[0])
    span = peak - wall
    low, high = np.flatnonzero(rising >= wall + BLUR_LEVELS[0] * span), np.flatnonzero(rising >= wall + BLUR_LEVELS[1] * span)
    ramp_px = int(high[0] - low[0]) if high.size and low.size else 0
    if not smeared and ramp_px >= SMEARED_DIAMETER_RAMP_PX:
        return None
    if smeared and ramp_px >= BLURRED_RAMP_PX:
        # smeared across by motion blur: a box blur keeps a step's half-level crossing where the step was
        before, after = float(rising[first - 1]), float(rising[first])
        return first - 1 + (wall + EDGE_LEVEL * span - before) / max(after - before, 1e-6)
    inside = min(first + 1, rising.size - 2)
    start = max(0, first - 2)
    straddling = rising[start : inside + 2].tolist()  # a few pixels: plain Python beats numpy's overhead here
    at_inside, beyond = straddling[inside - start], straddling[inside - start + 1]
    edge = float(first)
    for _ in range(EXTRAPOLATION_STEPS):
        limb = at_inside - (beyond - at_inside) * (inside - edge)
        if limb - wall <= 0:
            return None
        scale = 1.0 / (limb - wall)
        coverage = sum(min(1.0, max(0.0, (value - wall) * scale)) for value in straddling[: inside - start + 1])
        edge = inside + 0.5 - coverage
    return edge
