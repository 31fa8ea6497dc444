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
"""Where the profile crosses from wall to rope, as a fraction of the rope's peak above the wall."""


def left_edge_px(profile: np.ndarray) -> float | None:
    """The rope's left edge in profile columns (pixel centres at integers), the wall being the first two columns."""
    peak_at = int(np.argmax(profile))
    return _rising_edge_px(profile[: peak_at + 1], float(profile[:2].mean()), float(profile[peak_at]))


def right_edge_px(profile: np.ndarray) -> float | None:
    """The rope's right edge in profile columns, the wall being the last two columns."""
    edge = left_edge_px(profile[::-1])
    return None if edge is None else profile.size - 1 - edge


def _rising_edge_px(rising: np.ndarray, wall: float, peak: float) -> float | None:
    """The edge of a profile that rises from the wall (index 0) to the peak (last index), by area."""
    if peak - wall <= 0:
        return None
    crossed = np.flatnonzero(rising >= wall + EDGE_LEVEL * (peak - wall))
    if crossed.size == 0 or crossed[0] == 0:
        return None
    first = int(crossed[0])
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
