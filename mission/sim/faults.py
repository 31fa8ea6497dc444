"""The faults a mission's ``sim.faults`` injects: when each one is active, what the flight's events say about
it, and the two that strike the executive's plugin calls rather than the simulated drone.

A fault is simulator truth. The simulated drone (``mission.sim.drone``) shows only its honest effects in its
telemetry and frames, and says each fault's start and end as its messages, which the executive writes into
the flight's events (the record of what was done to the flight). ``plugin_error`` and ``plugin_hang``
strike the recognition hook through ``PluginFaults``, a hook wrapper the simulator registers for the
flight; a hang takes simulated time, not wall time. Times are flight times: seconds since take-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Generator, Iterable

import numpy as np

from mission import hookimpl
from mission.api import Frame, Mission, RopeDetection, SimulatedHang
from mission.sim.settings import INSTANT_FAULTS, Fault

FAULT_STREAM = 0xFA17
"""Seed-sequence key of the random onsets, apart from the flight's, the sensors' and the camera's streams."""
HORIZON_EXTRA_S = 300.0
"""Random onsets are drawn up to the flight budget plus this (the executive's own overrun allowance)."""
TIME_TOLERANCE_S = 1e-6
"""A tick's flight time, summed from periods, may fall this short of an onset it has reached."""


@dataclass(frozen=True)
class FaultWindow:
    """One onset of a fault: its kind, when it starts and ends (flight time), its magnitude and direction."""

    kind: str
    start_s: float
    end_s: float
    magnitude: float | None = None
    direction_rad: float = 0.0
    """Clockwise from the camera's view at take-off (gust and velocity_bias)."""

    def covers(self, flight_s: float) -> bool:
        """True while the onset is active (from its start, up to but not including its end)."""
        return self.start_s <= flight_s < self.end_s

    def forward_right(self) -> tuple[float, float]:
        """The magnitude as (forward, right) components along the direction (gust, velocity_bias)."""
        magnitude = self.magnitude or 0.0
        return magnitude * math.cos(self.direction_rad), magnitude * math.sin(self.direction_rad)

    def describe(self) -> str:
        """How the flight's events name this onset, e.g. ``camera blackout for 5.0 s``."""
        name = self.kind.replace("_", " ")
        template = {
            "telemetry_delay": " by {magnitude:g} s",
            "gust": " of {magnitude:g} m/s^2 towards {direction_deg:.0f} deg",
            "velocity_bias": " of {magnitude:g} m/s towards {direction_deg:.0f} deg",
            "battery_sag": " of {percent:g}% of a full charge",
            "plugin_hang": " of {magnitude:g} s per call",
        }.get(self.kind, "")
        magnitude = self.magnitude or 0.0
        strength = template.format(magnitude=magnitude, percent=100 * magnitude, direction_deg=math.degrees(self.direction_rad))
        lasting = "" if self.kind in INSTANT_FAULTS else f" for {self.end_s - self.start_s:.1f} s"
        return f"{name}{strength}{lasting}"


def fault_windows(fault: Fault, index: int, seed: int, horizon_s: float) -> list[FaultWindow]:
    """The onsets of one mission-file fault: the one at ``at_s``, or Poisson onsets at ``rate_per_min``."""
    rng = np.random.default_rng([seed, FAULT_STREAM, index])
    duration_s = fault.duration_s or 0.0

    def window(start_s: float) -> FaultWindow:
        direction_deg = fault.direction_deg if fault.direction_deg is not None else float(rng.uniform(0, 360))
        return FaultWindow(fault.kind, start_s, start_s + duration_s, fault.magnitude, math.radians(direction_deg))

    if fault.at_s is not None:
        return [window(fault.at_s)]
    assert fault.rate_per_min is not None
    windows, start_s = [], 0.0
    while True:
        start_s += float(rng.exponential(60.0 / fault.rate_per_min))
        if start_s > horizon_s:
            return windows
        windows.append(window(start_s))


class FaultSchedule:
    """Every onset of a mission's faults, for one seed, indexed by kind (the simulator asks 120 times a second)."""

    def __init__(self, windows: Iterable[FaultWindow]) -> None:
        self.windows = tuple(sorted(windows, key=lambda w: (w.start_s, w.kind)))
        self._by_kind: dict[str, tuple[FaultWindow, ...]] = {}
        for kind in {w.kind for w in self.windows}:
            self._by_kind[kind] = tuple(w for w in self.windows if w.kind == kind)

    @classmethod
    def from_mission(cls, mission: Mission, faults: Iterable[Fault], seed: int) -> "FaultSchedule":
        """The schedule of the mission's ``sim.faults``; random onsets follow ``seed``, so a seed replays its faults."""
        horizon_s = 60 * mission.drone.flight_budget_min + HORIZON_EXTRA_S
        return cls(w for i, fault in enumerate(faults) for w in fault_windows(fault, i, seed, horizon_s))

    def covering(self, kind: str, flight_s: float | None) -> list[FaultWindow]:
        """The onsets of ``kind`` active at ``flight_s``, earliest first (none before take-off)."""
        if flight_s is None:
            return []
        return [w for w in self._by_kind.get(kind, ()) if w.covers(flight_s)]

    def active(self, kind: str, flight_s: float | None) -> FaultWindow | None:
        """The earliest-started onset of ``kind`` active at ``flight_s``, or None."""
        covering = self.covering(kind, flight_s)
        return covering[0] if covering else None

    def onsets_between(self, kind: str, after_s: float, until_s: float) -> list[FaultWindow]:
        """Onsets of ``kind`` that start in (after_s, until_s]."""
        return [w for w in self._by_kind.get(kind, ()) if after_s < w.start_s <= until_s]

    def largest_magnitude(self, kind: str) -> float:
        """The largest magnitude of any onset of ``kind`` (0 with none)."""
        return max((w.magnitude or 0.0 for w in self._by_kind.get(kind, ())), default=0.0)


class FaultLog:
    """Turns a schedule into the flight's events: ``fault: <what>`` at each onset, ``fault over: <kind>`` at its end."""

    def __init__(self, schedule: FaultSchedule) -> None:
        self.schedule = schedule
        self._flight_s = -math.inf

    def events_until(self, flight_s: float) -> list[str]:
        """The events of every onset or end since the last call, in time order."""
        happened: list[tuple[float, str]] = []
        until_s = flight_s + TIME_TOLERANCE_S
        for w in self.schedule.windows:
            if self._flight_s < w.start_s <= until_s:
                happened.append((w.start_s, f"fault: {w.describe()}"))
            if w.kind not in INSTANT_FAULTS and self._flight_s < w.end_s <= until_s:
                happened.append((w.end_s, f"fault over: {w.kind.replace('_', ' ')}"))
        self._flight_s = until_s
        return [what for _t, what in sorted(happened, key=lambda item: item[0])]


class InjectedPluginError(RuntimeError):
    """What the recognition plugin raises while a ``plugin_error`` fault is active."""


class PluginFaults:
    """A flight plugin (``ropescout_flight_plugins``) that wraps the recognition hook, whichever plugin the mission
    names: it raises while a ``plugin_error`` fault is active at the frame's flight time, and while a ``plugin_hang``
    is, it answers with ``SimulatedHang``: the call took the hang's magnitude in simulated time. The executive's
    guard then gives up that frame and the frames until the hang is over on the flight's clock, as it would a
    plugin that hung on the wall clock, but the same frames on a quiet machine and on a busy one."""

    def __init__(self, schedule: FaultSchedule, takeoff_time_s: Callable[[], float | None]) -> None:
        self.schedule = schedule
        self.takeoff_time_s = takeoff_time_s

    @hookimpl(wrapper=True)
    def ropescout_recognise_ropes(self, frame: Frame) -> Generator[None, list[RopeDetection] | None, list[RopeDetection] | None]:
        """The recognition plugin's answer, unless a plugin fault is active at the frame's flight time."""
        takeoff_s = self.takeoff_time_s()
        flight_s = None if takeoff_s is None else frame.time_s - takeoff_s
        if self.schedule.active("plugin_error", flight_s) is not None:
            raise InjectedPluginError("injected plugin_error fault")
        hang = self.schedule.active("plugin_hang", flight_s)
        answer = yield
        if hang is not None:
            raise SimulatedHang(hang.magnitude or 0.0, answer)
        return answer
