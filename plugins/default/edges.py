"""Sub-pixel rope edges from the row-mean profile of a straightened rope.

Averaged over whole strand periods every limb pixel has seen crests and valleys alike, so the mean
profile is the crest envelope's silhouette, blurred by the resampling and by any motion blur across the
rope. Each edge is then placed by area: the coverage of the pixels over the wall-to-rope ramp is their
brightness above the wall as a fraction of the rope's just inside it, which is exact for a step under a
symmetric blur (motion blur is a box) however long, once the ramp is taken whole.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

EXTRAPOLATION_STEPS = 3
"""Rounds of placing the edge and extrapolating the rope's shading inward of it to the edge (limb darkening)."""
EDGE_LEVEL = 0.5
"""Where the profile crosses from wall to rope, as a fraction of the rope's peak above the wall."""
SHARP_RAMP_PX = 3
"""The widest ramp of an edge without motion blur across it (pixel footprint, resampling, JPEG)."""


@dataclass(frozen=True)
class Edge:
    """A rope's edge in profile columns (pixel centres at integers) and the columns its ramp spreads over."""

    px: float
    ramp_px: int
    """Columns whose rise from wall to rope is at least half the steepest: up to ``SHARP_RAMP_PX`` for a sharp
    edge, about the blur's length under motion blur across the rope."""


def left_edge(profile: np.ndarray) -> Edge | None:
    """The rope's left edge, the wall being the first two columns."""
    peak_at = int(np.argmax(profile))
    return _rising_edge(profile[: peak_at + 1], float(profile[:2].mean()), float(profile[peak_at]))


def right_edge(profile: np.ndarray) -> Edge | None:
    """The rope's right edge, the wall being the last two columns."""
    edge = left_edge(profile[::-1])
    return None if edge is None else Edge(profile.size - 1 - edge.px, edge.ramp_px)


def _rising_edge(rising: np.ndarray, wall: float, peak: float) -> Edge | None:
    """The edge of a profile that rises from the wall (index 0) to the peak (last index), by area over its ramp."""
    if peak - wall <= 0:
        return None
    crossed = np.flatnonzero(rising >= wall + EDGE_LEVEL * (peak - wall))
    if crossed.size == 0 or crossed[0] == 0:
        return None
    first = int(crossed[0])
    ramp_px = _ramp_px(rising, first)
    reach = 1 if ramp_px <= SHARP_RAMP_PX else (ramp_px + 1) // 2
    inside = min(first + reach, rising.size - 2)
    start = max(0, first - reach - 1)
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
    return Edge(edge, ramp_px)


def _ramp_px(rising: np.ndarray, first: int) -> int:
    """Columns of the ramp around the half-level crossing at ``first``: the run of rises of at least half the
    steepest one there."""
    rise = np.diff(rising)
    steepest_at = max(0, first - 1) + int(np.argmax(rise[max(0, first - 1) : first + 1]))
    steep = rise >= 0.5 * rise[steepest_at]
    low = high = steepest_at
    while low > 0 and steep[low - 1]:
        low -= 1
    while high < rise.size - 1 and steep[high + 1]:
        high += 1
    return high - low + 1
