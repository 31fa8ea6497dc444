"""Broken wires: bright wire ends sticking out beside the rope's silhouette.

A broken outer wire springs out of the rope, and the torch lights its fresh steel end. Seen from the
front it is a short bright stroke just outside the rope's edge. Find the rope's body as what stays bright
along a tall vertical window. Whatever else is bright beside it, in blobs of a few pixels, is a wire end.
"""

from __future__ import annotations

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from mission.api import Defect, Frame, RopeDetection

CLOSE_PX = 9
"""Vertical closing that bridges the dark strand valleys along the rope."""
BODY_PX = 15
"""Vertical opening that keeps the rope's body and drops anything shorter (wire ends)."""
MIN_BLOB_PX = 3
"""Smallest wire end, in pixels."""
FULL_SEVERITY_WIRES = 5
"""This many wire ends in one frame is a severity of 1."""
BOX_MARGIN_PX = 2


class WireOptions(BaseModel):
    """``pipeline.options.example``: how the broken-wire detector looks."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    level: float = Field(0.4, gt=0, lt=1, description="Brightness, as a fraction of the rope's crests, that counts as steel")
    reach_px: int = Field(8, ge=1, le=50, description="How far beside the rope to look for wire ends")
    min_wires: int = Field(2, ge=1, le=20, description="Wire ends one frame must show to report a broken wire")


def broken_wire(frame: Frame, detection: RopeDetection, options: WireOptions) -> Defect | None:
    """A broken-wire finding on one rope in one frame, boxed around the wire ends, or None."""
    x0, blobs = wire_ends_px(frame.image, detection, options)
    if len(blobs) < options.min_wires:
        return None
    return Defect(kind="broken_wire", severity=min(1.0, len(blobs) / FULL_SEVERITY_WIRES), box_px=enclosing_box(blobs, x0, frame.image.shape))


def wire_ends_px(image: np.ndarray, detection: RopeDetection, options: WireOptions) -> tuple[int, list[tuple[int, int, int, int]]]:
    """The first column of the strip searched beside the rope, and the (x, y, w, h) boxes of the wire ends in it."""
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    height_px, width_px = gray.shape
    half_px = detection.width_px / 2 + options.reach_px + 2
    x0 = max(0, int(detection.center_x_px - half_px))
    strip = gray[:, x0 : min(width_px, int(detection.center_x_px + half_px) + 1)]
    core = gray[:, max(0, int(detection.left_px)) : int(np.ceil(detection.right_px)) + 1]
    bright = (strip > options.level * np.percentile(core, 90)).astype(np.uint8)
    stray = bright & (1 - rope_body(bright))
    stray[:, max(0, int(detection.left_px) - x0) : int(np.ceil(detection.right_px)) - x0 + 1] = 0  # wire ends stick out
    stray[:BODY_PX] = stray[height_px - BODY_PX :] = 0  # the opening cannot tell near the image's top and bottom
    count, _labels, stats, _centres = cv2.connectedComponentsWithStats(stray, connectivity=8)
    return x0, [tuple(int(v) for v in stats[i, :4]) for i in range(1, count) if stats[i, cv2.CC_STAT_AREA] >= MIN_BLOB_PX]


def rope_body(bright: np.ndarray) -> np.ndarray:
    """The rope's silhouette in a bright mask: long vertical runs, widened by a pixel on each side."""
    closed = cv2.morphologyEx(bright, cv2.MORPH_CLOSE, np.ones((CLOSE_PX, 1), np.uint8))
    body = cv2.morphologyEx(closed, cv2.MORPH_OPEN, np.ones((BODY_PX, 1), np.uint8))
    return cv2.dilate(body, np.ones((1, 3), np.uint8))


def enclosing_box(blobs: list[tuple[int, int, int, int]], x0: int, shape: tuple[int, ...]) -> tuple[int, int, int, int]:
    """One (x, y, w, h) image box around every blob (given in strip columns from ``x0``), with a small margin."""
    left = max(0, x0 + min(x for x, _y, _w, _h in blobs) - BOX_MARGIN_PX)
    top = max(0, min(y for _x, y, _w, _h in blobs) - BOX_MARGIN_PX)
    right = min(shape[1], x0 + max(x + w for x, _y, w, _h in blobs) + BOX_MARGIN_PX)
    bottom = min(shape[0], max(y + h for _x, y, _w, h in blobs) + BOX_MARGIN_PX)
    return left, top, right - left, bottom - top
