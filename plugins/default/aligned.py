"""A rope straightened: the image resampled along its axis so that the rope runs down fixed columns."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from plugins.default.tracks import RopeLine


@dataclass(frozen=True)
class AlignedRope:
    """Rows ``first_row..`` of an image resampled so that column ``half_px`` is the rope's axis on every row."""

    pixels: np.ndarray  # rows x (2 * half_px + 1) float32 (gray) or x 3 (BGR)
    first_row: int
    half_px: int
    line: RopeLine

    def image_column_px(self, column_px: np.ndarray | float, row_px: np.ndarray | float) -> np.ndarray | float:
        """The image column of a crop column on an image row."""
        return self.line.column_at_px(row_px) + np.asarray(column_px) - self.half_px


def align_rope(image: np.ndarray, line: RopeLine, half_px: int, first_row: int, last_row: int) -> AlignedRope:
    """Resample ``image`` (gray or BGR) along ``line``, ``half_px`` columns either side, rows ``first_row..last_row``.

    Linear interpolation keeps each row's integral, which is what the sub-pixel edges measure.
    """
    rows = np.arange(first_row, last_row + 1, dtype=np.float32)
    offsets = np.arange(-half_px, half_px + 1, dtype=np.float32)
    axis = line.column_at_px(rows).astype(np.float32)
    leftmost, rightmost = sorted((axis[0], axis[-1]))  # a straight axis is farthest out at its ends
    x0 = min(max(int(np.floor(leftmost + offsets[0])), 0), image.shape[1] - 1)
    x1 = min(max(int(np.ceil(rightmost + offsets[-1])) + 2, x0 + 1), image.shape[1])
    map_x = axis[:, None] + offsets[None, :] - np.float32(x0)
    source = image[first_row:last_row + 1, x0:x1].astype(np.float32)
    pixels = cv2.remap(source, map_x, _own_rows(rows.size, offsets.size), cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return AlignedRope(pixels, first_row, half_px, line)


@lru_cache(maxsize=128)
def _own_rows(rows: int, columns: int) -> np.ndarray:
    """The source row of every pixel of a straightened crop, rows x columns: its own (the crop keeps the image's
    rows). Made once per size: recognition and the wire detector straighten every rope of every frame."""
    own = np.repeat(np.arange(rows, dtype=np.float32)[:, None], columns, axis=1)
    own.setflags(write=False)
    return own
