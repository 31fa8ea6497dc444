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
HARMONIC_BINS = 2 * PAD_FACTOR
"""How near twice a fundamental's bin its second harmonic must lie."""
PROMINENCE = 4.0
"""How much stronger than both shoulders a strand peak must be."""
HELICAL_PROMINENCE = 2.0
"""... or this much, if its crests advance across the columns as strands do (``is_helical``); no peak below it."""
HELIX_MIN = 0.8
"""Coherence of the column-to-column phase advance of a helical texture."""
ADVANCE_RATIO = (0.55, 1.8)
"""The measured phase advance over the helical ``2 n / width`` that counts as strands (ropes: 0.8 to 1.3)."""
STRANDS_ANY = (6, 9)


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
    prominence: float = 0.0
    """The peak's power over the larger of its shoulders ``LOBE_BINS`` away (a slope, the leak of a brightness
    step, has no prominent peak)."""
    helix: float = 0.0
    """How consistently the peak's phase advances from column to column (0..1): the strands run diagonally, so
    neighbouring columns see their crests a fixed number of rows apart; JPEG's blocks and a wall's mortar
    lines are level (no advance), noise has no consistent advance."""
    advance_rad: float = 0.0
    """The peak's mean phase advance per column, in radians."""


def strand_texture(columns: np.ndarray, period_range_px: tuple[float, float], fundamental_reach: float = 1.0) -> StrandTexture:
    """The dominant period of ``columns`` (rows x n float32) within ``period_range_px``; with ``fundamental_reach``
    above 1, a peak in the range that is the second harmonic of a stronger one up to that many times the longest
    period gives way to it (``_fundamental``)."""
    rows, count = columns.shape
    shortest, longest = period_range_px
    none = np.empty(0)
    if rows < max(MIN_ROWS, 2 * shortest) or count == 0:
        return StrandTexture(None, 0.0, 0.0, none, none)
    reach_px = min(fundamental_reach * longest, rows / 2) if fundamental_reach > 1 else longest
    varying = _high_passed(np.ascontiguousarray(columns.T, np.float32), max(longest, reach_px))  # n x rows: one column a row
    magnitude = np.abs(varying).ravel()
    middle = magnitude.size // 2
    modulation = float(np.partition(magnitude, middle)[middle])
    size = PAD_FACTOR * (1 << (rows - 1).bit_length())  # padded from the power of two at or above the rows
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
    if reach_px > longest:
        peak = _fundamental(total, peak, int(math.ceil(size / reach_px)), low_bin)
    if peak in (low_bin, high_bin):
        return StrandTexture(None, 0.0, modulation, none, none)
    floor = np.sort(total[floor_bin:])  # a few hundred bins: sorted faster than the two middle ones selected
    half = floor.size // 2
    floor_median = float(floor[half] if floor.size % 2 else (floor[half - 1] + floor[half]) / 2)
    peak_power = float(total[peak])
    snr = peak_power / max(floor_median, 1e-9)
    lobe = LOBE_BINS * PAD_FACTOR
    shoulders = max(float(total[max(0, peak - lobe)]), float(total[min(total.size - 1, peak + lobe)]))
    helix, advance = _phase_advance(real[:, peak], imaginary[:, peak])
    prominence = peak_power / max(shoulders, 1e-9)
    if prominence < HELICAL_PROMINENCE:  # a slope (a brightness step's leak), not a line: no pitch
        return StrandTexture(None, snr, modulation, none, none, prominence, helix, advance)
    column_frequency = (peak + _parabola_shift(power[:, peak - 1 : peak + 2].T.astype(np.float64))) / size
    summed_frequency = (peak + _parabola_shift_1(*(float(v) for v in total[peak - 1 : peak + 2]))) / size
    return StrandTexture(1.0 / summed_frequency, snr, modulation, column_frequency, power[:, peak].astype(np.float64), prominence,
                         helix, advance)


def is_helical(texture: StrandTexture, width_px: float, strands: int | None) -> bool:
    """Whether a texture's crests advance from column to column as ``strands`` helical strands' do on a rope
    ``width_px`` wide: a strand crest across the face climbs lay / (pi d) rows per column, one strand pitch
    per period, so the phase advances ``2 n / width_px`` per column (the face columns' mean is a little more,
    the limbs being foreshortened), whatever the rope's size, distance or look. With the strands unknown, any
    of 6 to 9. A rope too narrow for the advance to stay below half a turn per column cannot show it."""
    expected = 2 * (strands or STRANDS_ANY[1]) / max(width_px, 1e-6)
    if texture.helix < HELIX_MIN or expected * ADVANCE_RATIO[1] >= math.pi:
        return False
    ratio = abs(texture.advance_rad) * width_px / 2
    low, high = (ADVANCE_RATIO[0] * strands, ADVANCE_RATIO[1] * strands) if strands else (ADVANCE_RATIO[0] * STRANDS_ANY[0], ADVANCE_RATIO[1] * STRANDS_ANY[1])
    return low <= ratio <= high


def _phase_advance(real: np.ndarray, imaginary: np.ndarray) -> tuple[float, float]:
    """(coherence 0..1, mean advance in rad) of the phase from each column's peak to the next one's."""
    if real.size < 2:
        return 0.0, 0.0
    # z[c + 1] * conj(z[c]) for the complex peaks z = real + i imaginary
    cross_re = real[1:] * real[:-1] + imaginary[1:] * imaginary[:-1]
    cross_im = imaginary[1:] * real[:-1] - real[1:] * imaginary[:-1]
    total_re, total_im = float(cross_re.sum()), float(cross_im.sum())
    magnitude = float(np.sqrt(cross_re * cross_re + cross_im * cross_im).sum())
    if magnitude <= 0:
        return 0.0, 0.0
    return math.hypot(total_re, total_im) / magnitude, math.atan2(total_im, total_re)


def _fundamental(total: np.ndarray, peak: int, reach_bin: int, low_bin: int) -> int:
    """The bin of the strand period: ``peak``'s (the strongest in the searched range, from ``low_bin`` up), or that
    of a stronger one at longer periods, down to ``reach_bin``, of which ``peak`` is the second harmonic (within
    ``HARMONIC_BINS``). A rope whose band caught only its crown is narrower than its strands say, and a search
    scaled to the band found the strands' second harmonic: ropes 80 cm away at 1280x720 read twice as far."""
    if low_bin - reach_bin < 2:
        return peak
    below = reach_bin + int(np.argmax(total[reach_bin:low_bin]))
    if below == reach_bin or total[below] <= total[peak] or abs(2 * below - peak) > HARMONIC_BINS:
        return peak
    return below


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
    curved = denominator < 0
    shift = np.where(curved, 0.5 * (left - right) / np.where(curved, denominator, -1.0), 0.0)
    return np.minimum(np.maximum(shift, -0.5), 0.5)


def _parabola_shift_1(left: float, centre: float, right: float) -> float:
    """``_parabola_shift`` of one peak."""
    left, centre, right = (math.log(max(v, 1e-12)) for v in (left, centre, right))
    denominator = left - 2 * centre + right
    return min(0.5, max(-0.5, 0.5 * (left - right) / denominator)) if denominator < 0 else 0.0
