"""The strand pitch (lay length over strands) that ranging by the strands hangs on, as a prior with a
tolerance and as a flight measures it.

A mission's lay length is a nominal figure: a new rope's lay varies by several percent, and lengthens with
wear. So the pitch is a prior with a tolerance (``TOLD_PITCH_SIGMA`` when the construction is told, none
when it is not), and every frame whose ropes are ranged some other way (the spacing of neighbours, a range
sensor, or the width of a rope of the nominal diameter) measures it: period x distance / fy. A flight keeps
those measurements (``FlightPitch``) and after its first metres ranges by a pitch known to a fraction of a
percent, the flight's own lay length, which the report gives (lay lengthening is a discard sign, ISO 4309).
"""

from __future__ import annotations

import math
import statistics
from collections import deque
from dataclasses import dataclass

TOLD_PITCH_SIGMA = 0.03
"""Relative tolerance of a told lay length (a new rope's lay varies by several percent)."""
ASSUMED_STRANDS_SIGMA = 0.10
"""... of a told lay length over strands that were not told (eight assumed: lift ropes have 6 to 9)."""
ANY_ROPE_PITCH, ANY_ROPE_SIGMA = 0.9, 0.25
"""The strand pitch of any rope, in nominal diameters (lay 5.5 to 8 diameters over 6 to 9 strands), and its
relative spread: a prior a flight soon betters, too loose to scale a diameter by."""
KEPT_SAMPLES = 400
"""Most recent pitch measurements a flight keeps (about 20 s of four ropes at 18 fps)."""
MIN_SAMPLES = 12
"""Measurements before a flight's own pitch is trusted over the prior."""


@dataclass(frozen=True)
class Pitch:
    """A strand pitch in metres with its relative standard deviation, and how many measurements it rests on."""

    pitch_m: float
    sigma: float
    samples: int = 0

    @property
    def sigma_m(self) -> float:
        return self.pitch_m * self.sigma


def prior_pitch(lay_length_mm: float | None, strands: int | None, nominal_diameter_mm: float | None,
                assumed_strands: int = 8) -> Pitch | None:
    """The pitch to expect before a flight measures it: a told lay over the told strands (or ``assumed_strands``,
    less surely), else any rope's for the nominal diameter, else None."""
    if lay_length_mm is not None:
        sigma = TOLD_PITCH_SIGMA if strands is not None else ASSUMED_STRANDS_SIGMA
        return Pitch(lay_length_mm / 1000 / (strands or assumed_strands), sigma)
    if nominal_diameter_mm is not None:
        return Pitch(ANY_ROPE_PITCH * nominal_diameter_mm / 1000, ANY_ROPE_SIGMA)
    return None


def combined(prior: Pitch | None, measured: Pitch | None) -> Pitch | None:
    """The inverse-variance combination of a prior and a measurement (either may be missing)."""
    if prior is None or measured is None:
        return prior or measured
    w_prior, w_measured = 1 / prior.sigma_m**2, 1 / measured.sigma_m**2
    pitch_m = (w_prior * prior.pitch_m + w_measured * measured.pitch_m) / (w_prior + w_measured)
    return Pitch(pitch_m, 1 / math.sqrt(w_prior + w_measured) / pitch_m, measured.samples)


def measured_pitch(samples: list[float], sigma_each: float) -> Pitch | None:
    """The robust pitch of some measurements: their median, with the standard error of a median of
    measurements ``sigma_each`` (relative) apart, and at least the spread they show (MAD) allows."""
    if not samples:
        return None
    middle = statistics.median(samples)
    spread = statistics.median(abs(s - middle) for s in samples) * 1.4826 / middle if len(samples) >= 3 else sigma_each
    sigma = max(sigma_each, spread) * 1.2533 / math.sqrt(len(samples))
    return Pitch(middle, sigma, len(samples))


class FlightPitch:
    """The pitch measurements of one flight, and the pitch they and the prior give."""

    def __init__(self, prior: Pitch | None) -> None:
        self.prior = prior
        self._samples: deque[tuple[float, float]] = deque(maxlen=KEPT_SAMPLES)
        self._best: Pitch | None = prior
        self._best_at = 0

    def add(self, pitch_m: float, sigma: float) -> None:
        """One measurement: a rope's period times a distance that did not come from the pitch."""
        if pitch_m > 0 and math.isfinite(pitch_m):
            self._samples.append((pitch_m, sigma))

    @property
    def samples(self) -> int:
        return len(self._samples)

    def measured(self) -> Pitch | None:
        """What the flight measured, once it has ``MIN_SAMPLES``."""
        if len(self._samples) < MIN_SAMPLES:
            return None
        return measured_pitch([p for p, _ in self._samples], statistics.median(s for _, s in self._samples))

    def best(self) -> Pitch | None:
        """The pitch to range by: the prior and the measurements combined (worked out again every
        ``MIN_SAMPLES`` new measurements: a median of hundreds each frame costs more than it changes)."""
        added = len(self._samples) if len(self._samples) < KEPT_SAMPLES else self._best_at + MIN_SAMPLES
        if self._best_at == 0 or added - self._best_at >= MIN_SAMPLES or len(self._samples) < self._best_at:
            self._best, self._best_at = combined(self.prior, self.measured()), max(1, len(self._samples))
        return self._best
