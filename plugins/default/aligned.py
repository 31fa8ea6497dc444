"""A rope straightened: the image resampled along its axis so that the rope runs down fixed columns."""

from __future__ import annotations

from dataclasses import dataclass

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
    x0 = min(max(int(np.floor(axis.min() + offsets[0])), 0), image.shape[1] - 1)
    x1 = min(max(int(np.ceil(axis.max() + offsets[-1])) + 2, x0 + 1), image.shape[1])
    map_x = axis[:, None] + offsets[None, :] - np.float32(x0)
    map_y = np.repeat((rows - first_row)[:, None], offsets.size, axis=1)
    source = image[first_row:last_row + 1, x0:x1].astype(np.float32)
    pixels = cv2.remap(source, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return AlignedRope(pixels, first_row, half_px, line)
