"""The strand texture: the helical strands brighten and darken a rope's face with the strand pitch along
it, so the rows of every column across the rope carry one strong frequency. Rails and cables have none.

Each column is high-passed, windowed and transformed on its own and the power spectra are summed to find
the peak: the strands run diagonally, so neighbouring columns see the same period at different phases,
and a sum of the columns themselves would cancel it. The peak is then interpolated column by column,
because the columns look at different depths of the rope's face (the limbs are further away).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

PAD_FACTOR = 2
"""Zero padding of the row signal: finer spectral sampling for the peak interpolation."""
MIN_ROWS = 16
LOBE_BINS = 4
"""Unpadded bins either side of a peak where a windowed sinusoid's power has fallen far off."""
PROMINENCE = 4.0
"""How much stronger than both shoulders a strand peak must be."""


@dataclass(frozen=True)
class StrandTexture:
    """What the rows of a straightened rope's columns show.

    ``period_px`` is the strand period along the rope (None without a sharp peak); ``snr`` the summed spectrum's
    peak over its median; ``modulation`` the median high-passed deviation over the mean level (how much
    texture there is at all); ``column_frequency`` and ``column_weight`` the peak frequency in cycles per px
    of each column and its power there.
    """

    period_px: float | None
    snr: float
    modulation: float
    column_frequency: np.ndarray
    column_weight: np.ndarray


def strand_texture(columns: np.ndarray, period_range_px: tuple[float, float]) -> StrandTexture:
    """The dominant period of ``columns`` (rows x n float32) within ``period_range_px``."""
    rows, count = columns.shape
    shortest, longest = period_range_px
    none = np.empty(0)
    if rows < max(MIN_ROWS, 2 * shortest) or count == 0:
        return StrandTexture(None, 0.0, 0.0, none, none)
    varying = _high_passed(np.ascontiguousarray(columns.T, np.float32), longest)  # n x rows: one column a row
    magnitude = np.abs(varying).ravel()
    middle = magnitude.size // 2
    modulation = float(np.partition(magnitude, middle)[middle])
    size = PAD_FACTOR * int(2 ** np.ceil(np.log2(rows)))
    padded = np.zeros((count, size), np.float32)
    padded[:, :rows] = varying * _window(rows)
    spectrum = cv2.dft(padded, flags=cv2.DFT_ROWS | cv2.DFT_COMPLEX_OUTPUT)[:, : size // 2 + 1]
    real, imaginary = spectrum[..., 0], spectrum[..., 1]
    power = real * real + imaginary * imaginary  # n x bins
    total = power.sum(axis=0)
    low_bin = int(math.ceil(size / longest))
    high_bin = int(math.floor(size * min(1 / shortest, 0.5)))
    floor_bin = int(math.ceil(1.5 * size / min(longest, rows)))
    if high_bin - low_bin < 2 or total.size - floor_bin < 3:
        return StrandTexture(None, 0.0, modulation, none, none)
    peak = low_bin + int(np.argmax(total[low_bin : high_bin + 1]))
    if peak in (low_bin, high_bin):
        return StrandTexture(None, 0.0, modulation, none, none)
    floor = total[floor_bin:]
    half = floor.size // 2
    floor_median = float(np.partition(floor, half)[half]) if floor.size % 2 else float(np.partition(floor, (half - 1, half))[half - 1 : half + 1].mean())
    peak_power = float(total[peak])
    snr = peak_power / max(floor_median, 1e-9)
    lobe = LOBE_BINS * PAD_FACTOR
    shoulders = max(float(total[max(0, peak - lobe)]), float(total[min(total.size - 1, peak + lobe)]))
    if peak_power < PROMINENCE * shoulders:  # a slope (a brightness step's leak), not a line: no pitch
        return StrandTexture(None, snr, modulation, none, none)
    column_frequency = (peak + _parabola_shift(power[:, peak - 1 : peak + 2].T.astype(np.float64))) / size
    summed_frequency = (peak + _parabola_shift_1(*(float(v) for v in total[peak - 1 : peak + 2]))) / size
    return StrandTexture(1.0 / summed_frequency, snr, modulation, column_frequency, power[:, peak].astype(np.float64))


def _high_passed(rows_of_columns: np.ndarray, longest_px: float) -> np.ndarray:
    """Each column (a row of ``rows_of_columns``) relative to its running mean over one longest period: steps
    in brightness along the rope (a thinner section, a rust patch, the torch's falloff) would otherwise leak
    into the searched band."""
    size = 2 * int(longest_px / 2) + 1
    smooth = cv2.blur(rows_of_columns, (size, 1), borderType=cv2.BORDER_REFLECT)
    return rows_of_columns / np.maximum(smooth, 1.0) - 1.0


@lru_cache(maxsize=64)
def _window(rows: int) -> np.ndarray:
    """The Hann window over ``rows`` rows."""
    return np.hanning(rows).astype(np.float32)


def _parabola_shift(three: np.ndarray) -> np.ndarray:
    """Sub-bin offset of each column's peak from a parabola through the log power at bins -1, 0, +1 (3 x n)."""
    left, centre, right = np.log(np.maximum(three, 1e-12))
    denominator = left - 2 * centre + right
    shift = np.where(denominator < 0, 0.5 * (left - right) / np.where(denominator < 0, denominator, -1.0), 0.0)
    return np.minimum(np.maximum(shift, -0.5), 0.5)


def _parabola_shift_1(left: float, centre: float, right: float) -> float:
    """``_parabola_shift`` of one peak."""
    left, centre, right = (math.log(max(v, 1e-12)) for v in (left, centre, right))
    denominator = left - 2 * centre + right
    return min(0.5, max(-0.5, 0.5 * (left - right) / denominator)) if denominator < 0 else 0.0
