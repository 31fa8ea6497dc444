"""The disturbance estimate: how hard the shaft's air pushes the drone, from commanded against measured motion.

The autopilot follows a velocity setpoint with a lag of about ``RESPONSE_S``; what the measured velocity
does beyond that response is the push of the air. Its RMS over the last ``WINDOW_S`` bounds how far a gust
moves the drone from where it holds: about ``EXCURSION_S`` seconds of that RMS velocity. (The simulator's
quadrotor under its own gusts, 0.2 to 1.0 m/s^2 RMS lasting 0.5 to 3 s, held by the stand-off loop: the
largest excursion over the next 10 s was at most 1.34 s of the RMS estimated before it.)

A reading is compared with the setpoint in force when it was taken, not the newest one: over a delayed link
(0.27 s for 10 s, seed 18 of the demo campaign) the newest setpoint answers readings the drone has not sent yet,
and the stand-off loop's corrections read as a push of 19 cm/s RMS that landed the flight for turbulence.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

RESPONSE_S = 0.25
"""Time constant of the autopilot's velocity response, as the executive models it."""
WINDOW_S = 10.0
EXCURSION_S = 1.6
SETTLED_WEIGHT = 0.6
"""Share of the window (here about 9 s of flight) that must be measured before the RMS can end a flight."""
VELOCITY_NOISE_M_S = 0.015
"""Telemetry noise on the horizontal velocity, taken out of the RMS."""
SETPOINTS_KEPT_S = 2.0
"""How long a setpoint sent is kept, to pair a delayed reading with the setpoint it answered."""


class GustEstimate:
    """RMS horizontal velocity the drone was pushed by, beyond its response to the commands (m/s per axis)."""

    def __init__(self) -> None:
        self._expected_m_s = np.zeros(2)
        self._mean_square_m2_s2 = 0.0
        self._weight = 0.0
        """How much of the window has been seen: the average is over what there is until the window is full."""
        self._last_time_s: float | None = None
        self._sent: deque[tuple[float, np.ndarray]] = deque()

    def sent(self, time_s: float, setpoint_m_s: tuple[float, float]) -> None:
        """A body (forward, right) velocity setpoint sent at ``time_s`` (a hold asks for none: zero)."""
        self._sent.append((time_s, np.array(setpoint_m_s, dtype=float)))
        while len(self._sent) > 1 and time_s - self._sent[1][0] > SETPOINTS_KEPT_S:
            self._sent.popleft()

    def add(self, time_s: float, measured_m_s: tuple[float, float]) -> None:
        """One reading of the body (forward, right) velocity taken at ``time_s``, in the drone's own (biased)
        terms; a snapshot no newer than the last adds nothing."""
        commanded_m_s = self._setpoint_at(time_s)
        if self._last_time_s is None:
            self._last_time_s = time_s
            self._expected_m_s = np.array(measured_m_s, dtype=float)
            return
        if time_s <= self._last_time_s:
            return
        dt_s = time_s - self._last_time_s
        self._last_time_s = time_s
        self._expected_m_s += (commanded_m_s - self._expected_m_s) * min(1.0, dt_s / RESPONSE_S)
        deviation_m2_s2 = float(np.sum((np.asarray(measured_m_s) - self._expected_m_s) ** 2)) / 2
        self._weight += (1.0 - self._weight) * min(1.0, dt_s / WINDOW_S)
        self._mean_square_m2_s2 += (deviation_m2_s2 - self._mean_square_m2_s2) * min(1.0, dt_s / WINDOW_S / self._weight)

    def _setpoint_at(self, time_s: float) -> np.ndarray:
        """The setpoint in force at ``time_s``: the last one sent at or before it (none before the first)."""
        for sent_s, setpoint_m_s in reversed(self._sent):  # a reading is seldom more than a few ticks old
            if sent_s <= time_s:
                return setpoint_m_s
        return np.zeros(2)

    def settled(self) -> bool:
        """True once most of a window has been measured: before that the RMS is over a few seconds only."""
        return self._weight >= SETTLED_WEIGHT

    def rms_m_s(self) -> float:
        """The push's RMS velocity per horizontal axis, telemetry noise taken out."""
        return math.sqrt(max(0.0, self._mean_square_m2_s2 - VELOCITY_NOISE_M_S**2))

    def excursion_m(self) -> float:
        """How far a gust may push the drone from where it holds."""
        return EXCURSION_S * self.rms_m_s()
