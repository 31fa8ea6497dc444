"""Sub-pixel rope edges from the row-mean profile of a straightened rope.

Averaged over whole strand periods every limb pixel has seen crests and valleys alike, so the mean
profile is the crest envelope's silhouette, blurred by the resampling and by any motion blur across the
rope. Each edge is then placed by area: the coverage of the pixels over the wall-to-rope ramp is their
brightness above the wall as a fraction of the rope's just inside it, which is exact for a step under a
symmetric blur (motion blur is a box) however long, once the ramp is taken whole.
"""

from __future__ import annotations

from dataclasses import dataclass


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


# A profile is a few dozen columns: plain Python on a list beats numpy's per-call overhead on every step here.


def left_edge_of(values: list[float]) -> Edge | None:
    """The rope's left edge in a profile, the wall being its first two columns."""
    if len(values) < 2:
        return None
    peak = max(values)
    peak_at = values.index(peak)
    return _rising_edge(values[: peak_at + 1], (values[0] + values[1]) / 2, peak)


def right_edge_of(values: list[float]) -> Edge | None:
    """The rope's right edge in a profile, the wall being its last two columns."""
    edge = left_edge_of(values[::-1])
    return None if edge is None else Edge(len(values) - 1 - edge.px, edge.ramp_px)


def _rising_edge(rising: list[float], wall: float, peak: float) -> Edge | None:
    """The edge of a profile that rises from the wall (index 0) to the peak (last index), by area over its ramp."""
    if peak - wall <= 0:
        return None
    level = wall + EDGE_LEVEL * (peak - wall)
    first = next((i for i, value in enumerate(rising) if value >= level), None)
    if not first:  # None, or already at the level in the first column
        return None
    ramp_px = _ramp_px(rising, first)
    reach = 1 if ramp_px <= SHARP_RAMP_PX else (ramp_px + 1) // 2
    inside = min(first + reach, len(rising) - 2)
    start = max(0, first - reach - 1)
    straddling = rising[start : inside + 2]
    at_inside, beyond = straddling[inside - start], straddling[inside - start + 1]
    covering = straddling[: inside - start + 1]
    edge = float(first)
    for _ in range(EXTRAPOLATION_STEPS):
        limb = at_inside - (beyond - at_inside) * (inside - edge)
        if limb - wall <= 0:
            return None
        scale = 1.0 / (limb - wall)
        coverage = 0.0
        for value in covering:
            share = (value - wall) * scale
            coverage += 1.0 if share >= 1.0 else (share if share > 0.0 else 0.0)
        edge = inside + 0.5 - coverage
    return Edge(edge, ramp_px)


def _ramp_px(rising: list[float], first: int) -> int:
    """Columns of the ramp around the half-level crossing at ``first``: the run of rises of at least half the
    steepest one there."""
    rise = [b - a for a, b in zip(rising, rising[1:])]
    steepest_at = max(0, first - 1)
    if first < len(rise) and rise[first] > rise[steepest_at]:
        steepest_at = first
    threshold = 0.5 * rise[steepest_at]
    low = high = steepest_at
    while low > 0 and rise[low - 1] >= threshold:
        low -= 1
    while high < len(rise) - 1 and rise[high + 1] >= threshold:
        high += 1
    return high - low + 1
