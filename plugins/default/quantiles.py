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
    """``np.median(values, axis=axis)`` of a 2-D array, from each lane sorted in contiguous memory: on a few
    hundred values numpy's vectorised sort beats its selection of the two middle ones, the more so across rows."""
    lanes = np.sort(np.ascontiguousarray(values.T if axis == 0 else values), axis=1)
    middle = lanes.shape[1] // 2
    if lanes.shape[1] % 2:
        return lanes[:, middle]
    return (lanes[:, middle - 1] + lanes[:, middle]) / 2
