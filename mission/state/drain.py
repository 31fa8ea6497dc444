"""The battery's drain rate, measured in flight, that the return failsafe budgets the descent with."""

from __future__ import annotations

from collections import deque




SAG_FRACTION = 0.02
"""A charge that drops by more than this between two readings (beyond the fastest drain) has sagged."""
SAG_RATE_FACTOR = 10.0


class DrainEstimator:
    """Battery drain rate (fraction per second) measured over a sliding window of telemetry.

    A sag (a sudden drop of the charge) is a step, not a rate: the window starts again after it, so the
    failsafes see the lower charge without the descent looking many times dearer for the next 20 s.
    """

    def __init__(self, window_s: float = 20.0, prior_per_s: float = 1 / (25 * 60)) -> None:
        self.window_s = window_s
        self.prior_per_s = prior_per_s
        self._samples: deque[tuple[float, float]] = deque()

    def add(self, time_s: float, battery_fraction: float) -> None:
        """Add a reading; readings older than the last (a delayed link) are ignored."""
        if self._samples:
            last_s, last_fraction = self._samples[-1]
            if time_s <= last_s:
                return
            if last_fraction - battery_fraction > SAG_FRACTION + SAG_RATE_FACTOR * self.prior_per_s * (time_s - last_s):
                self._samples.clear()
        self._samples.append((time_s, battery_fraction))
        while self._samples and time_s - self._samples[0][0] > self.window_s:
            self._samples.popleft()

    def per_s(self) -> float:
        """The measured drain, or the prior until the window holds at least 5 s of flight."""
        if len(self._samples) < 2 or self._samples[-1][0] - self._samples[0][0] < 5.0:
            return self.prior_per_s
        (t0, b0), (t1, b1) = self._samples[0], self._samples[-1]
        return max((b0 - b1) / (t1 - t0), 0.0)
