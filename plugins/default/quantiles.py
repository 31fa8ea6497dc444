"""Medians and percentiles as numpy defines them, without its per-call overhead.

The defect detectors take a few of these on every rope of every inspected frame, on a few thousand
pixels each: ``np.percentile`` and ``np.median`` spend more time preparing than selecting there.
"""

from __future__ import annotations

import math

import numpy as np


def percentile(values: np.ndarray, q: float) -> float:
    """``np.percentile(values, q)`` (linear interpolation between the closest ranks) of all of ``values``."""
    flat = values.ravel()
    position = q / 100 * (flat.size - 1)
    low = int(math.floor(position))
    if low + 1 >= flat.size:
        return float(np.partition(flat, low)[low])
    ranked = np.partition(flat, (low, low + 1))
    return float(ranked[low] + (position - low) * (ranked[low + 1] - ranked[low]))


def medians_along(values: np.ndarray, axis: int) -> np.ndarray:
    """``np.median(values, axis=axis)`` of a 2-D array."""
    size = values.shape[axis]
    middle = size // 2
    if size % 2:
        return np.take(np.partition(values, middle, axis=axis), middle, axis=axis)
    ranked = np.partition(values, (middle - 1, middle), axis=axis)
    return (np.take(ranked, middle - 1, axis=axis) + np.take(ranked, middle, axis=axis)) / 2
