"""A band along a proposed line that looks like a rope, before it is placed in image columns: its straightened
crop, its edges in crop columns (None where the border cuts it off), its strand texture and its polarity, and
the columns it spans on the middle row. Recognition verifies candidates; the rows of plain bands weigh them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plugins.default.aligned import AlignedRope
from plugins.default.strands import StrandTexture

BRIGHT, DARK, TEXTURE_EDGED = 1, -1, 0
"""How a band's edges are found: where it rises out of the wall, sinks below it, or where its texture starts."""


@dataclass(frozen=True, eq=False)
class Candidate:
    """A band that looks like a rope, with its edges in crop columns (None where the border cuts it off)."""

    aligned: AlignedRope
    left: float | None
    right: float | None
    texture: StrandTexture
    clipped: bool
    face_columns: np.ndarray
    edge_ramp_px: int
    polarity: int
    """``BRIGHT``, ``DARK`` or ``TEXTURE_EDGED``: how its edges were found."""

    @property
    def whole(self) -> bool:
        return self.left is not None and self.right is not None


def extent_px(c: Candidate) -> tuple[float, float]:
    """A candidate's left and right edge in image columns on the middle row (its line's reach where cut off)."""
    origin_px = c.aligned.image_column_px(0.0, c.aligned.line.middle_row_px)
    half = c.aligned.line.width_px / 2
    centre = c.aligned.line.centre_px
    left = centre - half if c.left is None else origin_px + c.left
    right = centre + half if c.right is None else origin_px + c.right
    return left, right


def overlapping(c: Candidate, left_px: float, right_px: float) -> bool:
    """Whether a candidate covers some of the columns ``left_px..right_px`` on the middle row."""
    c_left, c_right = extent_px(c)
    return min(c_right, right_px) > max(c_left, left_px)


def extent_width_px(c: Candidate) -> float:
    left, right = extent_px(c)
    return right - left
