"""A wide rope looked at as a smaller camera would film it: its crop reduced by a whole step each way.

The colour and broken-wire detectors count pixels and take medians over them, with thresholds in pixels tuned
on 320x240 frames, where ropes are 5 to 44 px wide. A rope filmed wider (a 1280x720 camera, a rope up close)
gives them more pixels to sort, not more evidence: a colour patch spans diameters of rope. So a rope wider than
``2 * DETECTOR_WIDTH_PX`` is looked at in its crop reduced by the whole step that brings it back to between
``DETECTOR_WIDTH_PX`` and twice that, and what is found there is mapped back to the image. Colour is averaged
over each block; a wire end (a fifteenth of a diameter across) keeps the brightest of each block, so that a
stroke thinner than a block still stands out as bright as it is.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

DETECTOR_WIDTH_PX = 10.0
"""The narrowest a rope is reduced to (one wider than twice this is reduced). On 500 standard-sweep frames at
1280x720 (seed 4242) 10 px kept every colour figure and raised broken wires from P 0.90 / R 0.86 to 0.99 / 0.88
(16 px: 0.97 / 0.86), and took the defect detectors from 12.1 to 3.2 ms a frame."""


def detector_step(width_px: float) -> int:
    """How many image pixels each way one detector pixel stands for, for a rope ``width_px`` wide (1: not reduced)."""
    return max(1, int(width_px // DETECTOR_WIDTH_PX))


def reduced(pixels: np.ndarray, step: int, brightest: bool = False) -> np.ndarray:
    """``pixels`` (rows x columns, gray or BGR) area-averaged over ``step`` x ``step`` blocks (``brightest``: the
    brightest of each block), the last partial row and column of blocks left out; ``pixels`` itself for a step of 1."""
    if step == 1:
        return pixels
    rows, columns = pixels.shape[0] // step, pixels.shape[1] // step
    if rows == 0 or columns == 0:
        return pixels[:0, :0]
    whole = pixels[: rows * step, : columns * step]
    if brightest:
        out = whole[::step, ::step].copy()
        for row in range(step):
            for column in range(step):
                np.maximum(out, whole[row::step, column::step], out=out)
        return out
    return cv2.resize(whole, (columns, rows), interpolation=cv2.INTER_AREA)


@lru_cache(maxsize=256)
def block_centres_px(count: int, step: int) -> np.ndarray:
    """Where the centres of ``count`` reduced pixels lie in the pixels they were reduced from (read-only, made once
    per size: both detectors ask on every rope of every frame)."""
    centres = np.arange(count) * step + (step - 1) / 2
    centres.setflags(write=False)
    return centres
