"""The paper's fixed gray threshold: which pixels the torch has made 'white'."""

from __future__ import annotations

import cv2
import numpy as np


def gray_u8(image_bgr: np.ndarray) -> np.ndarray:
    """The frame in gray levels, the only channel recognition and distance look at."""
    return cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY)


def white_mask(gray: np.ndarray, threshold: int) -> np.ndarray:
    """Pixels at or above ``threshold`` as 255, others 0 (the paper's fixed threshold)."""
    return cv2.threshold(gray, threshold - 1, 255, cv2.THRESH_BINARY)[1]


def white_count_px(gray: np.ndarray, threshold: int) -> int:
    """How many pixels of ``gray`` are white: the paper's gate and distance input."""
    return int(cv2.countNonZero(white_mask(gray, threshold)))
