"""Zhang–Suen thinning in numpy (cv2.ximgproc is not in opencv-python-headless)."""

from __future__ import annotations

import numpy as np

NEIGHBOUR_OFFSETS = ((-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1))
"""(dy, dx) of Zhang–Suen's P2..P9: north, then clockwise."""


def _neighbours(img: np.ndarray) -> list[np.ndarray]:
    """P2..P9 of every pixel, from a zero-padded copy."""
    padded = np.pad(img, 1)
    h, w = img.shape
    return [padded[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w] for dy, dx in NEIGHBOUR_OFFSETS]


def _deletable(img: np.ndarray, second: bool) -> np.ndarray:
    """Pixels the first (or second) sub-iteration of Zhang–Suen removes."""
    n = _neighbours(img)
    p2, p3, p4, p5, p6, p7, p8, p9 = n
    count = sum(n)
    transitions = sum(((a == 0) & (b == 1)).astype(np.uint8) for a, b in zip(n, n[1:] + n[:1]))
    if second:
        side = (p2 * p4 * p8 == 0) & (p2 * p6 * p8 == 0)
    else:
        side = (p2 * p4 * p6 == 0) & (p4 * p6 * p8 == 0)
    return (img == 1) & (count >= 2) & (count <= 6) & (transitions == 1) & side


def zhang_suen_thin(mask: np.ndarray) -> np.ndarray:
    """One-pixel-wide skeleton of a binary mask (nonzero = foreground), as a 0/255 uint8 image."""
    img = (mask > 0).astype(np.uint8)
    while True:
        first = _deletable(img, second=False)
        img[first] = 0
        second = _deletable(img, second=True)
        img[second] = 0
        if not first.any() and not second.any():
            return img * np.uint8(255)
