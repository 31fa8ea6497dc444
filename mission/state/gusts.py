"""The disturbance estimate: how hard the shaft's air pushes the drone, from commanded against measured motion.

The autopilot follows a velocity setpoint with a lag of about ``RESPONSE_S``; what the measured velocity
does beyond that response is the push of the air. Its RMS over the last ``WINDOW_S`` bounds how far a gust
moves the drone from where it holds: about ``EXCURSION_S`` seconds of that RMS velocity. (The simulator's
quadrotor under its own gusts, 0.2 to 1.0 m/s^2 RMS lasting 0.5 to 3 s, held by the stand-off loop: the
largest excursion over the next 10 s was at most 1.34 s of the RMS estimated before it.)
"""

from __future__ import annotations

import math

import numpy as np

RESPONSE_S = 0.25
"""Time constant of the autopilot's velocity response, as the executive models it."""
WINDOW_S = 10.0
EXCURSION_S = 1.6
SETTLED_WEIGHT = 0.6
"""Share of the window (here about 9 s of flight) that must be measured before the RMS can end a flight."""
VELOCITY_NOISE_M_S = 0.015
"""Telemetry noise on the horizontal velocity, taken out of the RMS."""


class GustEstimate:
    """RMS horizontal velocity the drone was pushed by, beyond its response to the commands (m/s per axis)."""

    def __init__(self) -> None:
        self._expected_m_s = np.zeros(2)
        self._mean_square_m2_s2 = 0.0
        self._weight = 0.0
        """How much of the window has been seen: the average is over what there is until the window is full."""
        self._last_time_s: float | None = None

    def add(self, time_s: float, commanded_m_s: np.ndarray, measured_m_s: np.ndarray) -> None:
        """One tick: the body (forward, right) velocity commanded, and measured (both in the drone's own,
        biased, terms); a snapshot no newer than the last adds nothing."""
        if self._last_time_s is None:
            self._last_time_s = time_s
            self._expected_m_s = np.array(measured_m_s, dtype=float)
            return
        if time_s <= self._last_time_s:
            return
        dt_s = time_s - self._last_time_s
        self._last_time_s = time_s
        self._expected_m_s += (np.asarray(commanded_m_s) - self._expected_m_s) * min(1.0, dt_s / RESPONSE_S)
        deviation_m2_s2 = float(np.sum((np.asarray(measured_m_s) - self._expected_m_s) ** 2)) / 2
        self._weight += (1.0 - self._weight) * min(1.0, dt_s / WINDOW_S)
        self._mean_square_m2_s2 += (deviation_m2_s2 - self._mean_square_m2_s2) * min(1.0, dt_s / WINDOW_S / self._weight)

    def settled(self) -> bool:
        """True once most of a window has been measured: before that the RMS is over a few seconds only."""
        return self._weight >= SETTLED_WEIGHT

    def rms_m_s(self) -> float:
        """The push's RMS velocity per horizontal axis, telemetry noise taken out."""
        return math.sqrt(max(0.0, self._mean_square_m2_s2 - VELOCITY_NOISE_M_S**2))

    def excursion_m(self) -> float:
        """How far a gust may push the drone from where it holds."""
        return EXCURSION_S * self.rms_m_s()
