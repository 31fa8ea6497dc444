"""Ropes found by their texture, whatever their brightness against the wall.

A torch-lit rope is brighter than the wall behind it, but a rope in daylight, a greased rope, or one
in front of a lit grey wall need not be: what every rope shows is texture (wires and strands) between
two straight edges, where a wall is smooth. The texture of a column is its gray levels' standard
deviation over cells of ``CELL_ROWS`` rows (short enough that the torch's falloff along a wall adds
little, long enough to span a wide rope's dark strand valleys), averaged over a few tall strips; a rope
is a run of textured columns that is wider than a strand highlight and straight through the strips.
"""

from __future__ import annotations


import cv2
import numpy as np

from plugins.default.profiles import StripRuns
from plugins.default.tracks import RopeLine

CELL_ROWS = 40
"""Rows over which each column's standard deviation is taken."""
TEXTURE_STRIPS = 3
"""Tall strips the textured runs are found in (a wide rope's strands are long)."""
WALL_PERCENTILE = 10
"""The wall's texture level: this percentile of a strip's profile (ropes rarely fill nine tenths of a view)."""
WALL_FLOOR = 1.0
"""Texture of a wall that shows none at all (a black frame's noise floor after JPEG)."""
LOW_ABOVE_WALL, HIGH_ABOVE_WALL = (2.0, 1.0), (6.0, 3.0)
"""(levels, wall multiples): a textured column is at least max of them above the wall; a run's peak at least
the second pair's max above it."""
GAP_FRACTION = 0.12
"""Runs whose gap is at most this fraction of their joint extent (or ``MIN_GAP_PX``) are one rope whose dark
strand valley dipped (ropes side by side, with the smooth wall between them, are told apart when verified)."""
MIN_GAP_PX = 4
MIN_WALL_PX = 3
"""Columns of wall that must be in view beside an edge found by texture (else the rope may run on past the border)."""


def texture_profiles(gray: np.ndarray, strips: int = TEXTURE_STRIPS) -> np.ndarray:
    """Each column's texture (standard deviation over ``CELL_ROWS``-row cells) averaged over ``strips`` strips:
    strips x W float32."""
    height_px, width_px = gray.shape
    cells = max(strips, int(round(height_px / CELL_ROWS)))
    level = gray.astype(np.float32)
    mean = cv2.resize(level, (width_px, cells), interpolation=cv2.INTER_AREA)
    square = cv2.resize(level * level, (width_px, cells), interpolation=cv2.INTER_AREA)
    spread = np.sqrt(np.maximum(square - mean * mean, 0.0))
    return cv2.blur(cv2.resize(spread, (width_px, strips), interpolation=cv2.INTER_AREA), (3, 1))


def wall_texture(profile: np.ndarray) -> float:
    """The texture level of the wall in one strip's profile."""
    return max(WALL_FLOOR, float(np.percentile(profile, WALL_PERCENTILE)))


def textured_runs(profiles: np.ndarray, min_width_px: float) -> StripRuns:
    """Runs of textured columns in each strip, at least ``min_width_px`` wide: centre, width and peak level."""
    strips, centres, widths, peaks = [], [], [], []
    for strip, profile in enumerate(profiles):
        wall = wall_texture(profile)
        low = wall + max(LOW_ABOVE_WALL[0], LOW_ABOVE_WALL[1] * wall)
        high = wall + max(HIGH_ABOVE_WALL[0], HIGH_ABOVE_WALL[1] * wall)
        for start, stop in _joined_runs(profile, low):
            if stop - start >= min_width_px and float(profile[start:stop].max()) >= high:
                strips.append(strip)
                centres.append((start + stop - 1) / 2)
                widths.append(float(stop - start))
                peaks.append(float(profile[start:stop].max()))
    return StripRuns(np.array(strips, int), np.array(centres, float), np.array(widths, float), np.array(peaks, float))


def _joined_runs(profile: np.ndarray, low: float) -> list[tuple[int, int]]:
    """(start, stop) of the runs at or above ``low``, runs joined across a short gap (a dark strand valley)."""
    above = np.zeros(profile.size + 2, np.int8)
    above[1:-1] = profile >= low
    steps = np.diff(above)
    joined: list[tuple[int, int]] = []
    for start, stop in zip(np.flatnonzero(steps == 1).tolist(), np.flatnonzero(steps == -1).tolist()):
        if joined:
            first, last = joined[-1]
            gap_px = start - last
            if gap_px <= max(MIN_GAP_PX, GAP_FRACTION * (stop - first)):
                joined[-1] = (first, stop)
                continue
        joined.append((start, stop))
    return joined


def texture_along_px(profiles: np.ndarray, height_px: int, line: RopeLine, offset_px: float) -> float:
    """The texture ``offset_px`` right of a rope's axis, followed down the strips of an image ``height_px``
    tall and averaged (0 where the column is outside the image)."""
    strips, width_px = profiles.shape
    rows_px = (np.arange(strips) + 0.5) * height_px / strips - 0.5
    columns = np.floor(np.asarray(line.column_at_px(rows_px)) + offset_px + 0.5).astype(int)
    inside = (columns >= 0) & (columns < width_px)
    if not inside.any():
        return 0.0
    return float(profiles[np.flatnonzero(inside), columns[inside]].mean())


def crop_texture(pixels: np.ndarray) -> np.ndarray:
    """Each column's texture in a straightened rope (rows x columns float32): its standard deviation over
    ``CELL_ROWS``-row cells, averaged down the rope."""
    rows, columns = pixels.shape
    cells = max(1, int(round(rows / CELL_ROWS)))
    mean = cv2.resize(pixels, (columns, cells), interpolation=cv2.INTER_AREA)
    square = cv2.resize(pixels * pixels, (columns, cells), interpolation=cv2.INTER_AREA)
    return np.sqrt(np.maximum(square - mean * mean, 0.0)).mean(axis=0)


def texture_edges_px(texture: np.ndarray, first: int, last: int) -> tuple[float | None, float | None]:
    """Where the texture rises out of the wall's half-way to the face's (the median of the middle half), on
    each side, in profile columns by linear interpolation; only columns ``first..last`` (those in view) are
    looked at, and a side whose end in view is already textured is cut off (None)."""
    quarter = texture.size // 4
    face = float(np.median(texture[quarter : texture.size - quarter]))
    seen = texture[first : last + 1]
    if seen.size < 3:
        return None, None
    half_way = (float(texture.min()) + face) / 2
    left = None if first > 0 and seen[0] >= half_way else _rise_px(seen, face)
    right = None if last < texture.size - 1 and seen[-1] >= half_way else _rise_px(seen[::-1], face)
    left = None if left is None or left < MIN_WALL_PX else first + left
    right = None if right is None or right < MIN_WALL_PX else first + seen.size - 1 - right
    return left, right


def _rise_px(texture: np.ndarray, face: float) -> float | None:
    """Where ``texture`` first rises from its wall (the first two columns) half-way to ``face``."""
    wall = float(texture[:2].mean())
    if face <= wall:
        return None
    level = (wall + face) / 2
    crossed = np.flatnonzero(texture >= level)
    if crossed.size == 0 or crossed[0] == 0:
        return None
    first = int(crossed[0])
    below, above = float(texture[first - 1]), float(texture[first])
    return first - 1 + (level - below) / max(above - below, 1e-6)
