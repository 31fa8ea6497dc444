"""The facts of one flight that the failsafes, the stages and the report share, changed only by named transitions.

Each fact has one writer: the executive says when the rope was sighted, when the drone was first seen flying
and when the operator asked to stop;
the take-off stage says when it took off; a failsafe or landing behaviour says why the drone is coming
down (the first reason given is the one the report keeps); the stages say when they all succeeded. Everyone
else only reads.
"""

from __future__ import annotations

from dataclasses import dataclass

from mission.record.records import FlightSummary
from mission.types import Telemetry


@dataclass
class FlightState:
    """What has happened so far in the flight. Read the fields; change them through the methods."""

    takeoff_time_s: float | None = None
    left_ground: bool = False
    """The drone has been seen flying: a flight that never left the ground ends ``grounded``."""
    rope_last_seen_s: float | None = None
    landing_reason: str | None = None
    """Why the drone came down: the first reason any failsafe or landing stage gave."""
    landing_planned: bool = False
    """The landing reason is the mission's own descent's, which a failsafe that takes the descent over replaces."""
    mission_complete: bool = False
    max_height_m: float = 0.0
    stop_requested: str | None = None
    """What the operator sent to end the flight (SIGINT, SIGTERM), or None."""

    def took_off(self, time_s: float) -> None:
        """The take-off was commanded at ``time_s``; flight time counts from the first one."""
        if self.takeoff_time_s is None:
            self.takeoff_time_s = time_s

    def lifted_off(self) -> None:
        """The drone reported itself flying."""
        self.left_ground = True

    def rope_sighted(self, time_s: float) -> None:
        """Perception had the rope in sight on a frame at ``time_s``."""
        self.rope_last_seen_s = time_s

    def reached(self, height_m: float) -> None:
        """The drone reported ``height_m``; the report keeps the highest."""
        self.max_height_m = max(self.max_height_m, height_m)

    def landing(self, reason: str, planned: bool = False) -> None:
        """The drone is coming down for ``reason``; a reason given before stands (it is the cause), but for the
        mission's own descent (``planned``): a failsafe that takes it over gives the reason the drone came down
        as it did (a report read "incomplete: mission complete" when gusts took over the last descent)."""
        if self.landing_reason is None or (self.landing_planned and not planned):
            self.landing_reason, self.landing_planned = reason, planned

    def stages_completed(self) -> None:
        """Every stage of the mission succeeded."""
        self.mission_complete = True

    def operator_stop(self, signal_name: str) -> None:
        """The operator asked the flight to end; the first request stands."""
        if self.stop_requested is None:
            self.stop_requested = signal_name

    def flight_time_s(self, now_s: float) -> float:
        """Seconds since take-off at ``now_s``, or 0 before it."""
        return 0.0 if self.takeoff_time_s is None else now_s - self.takeoff_time_s

    def summary(self, mission_name: str, telemetry: Telemetry, now_s: float) -> FlightSummary:
        """How the flight ended: complete when the stages finished and the drone is down, incomplete when it came
        down early, unsafe when it is not down (still flying, or crashed), grounded when it never left the ground
        (the drone refused the take-off, or was not airborne in the take-off stage's time)."""
        landed = not telemetry.flying and not telemetry.crashed
        if not landed:
            outcome = "unsafe"
        elif not self.left_ground:
            outcome = "grounded"
        else:
            outcome = "complete" if self.mission_complete else "incomplete"
        return FlightSummary(
            mission=mission_name,
            outcome=outcome,
            landed=landed,
            flight_time_s=round(self.flight_time_s(now_s), 2),
            battery_at_landing_pct=round(100 * telemetry.battery_fraction, 2),
            landing_reason=self.landing_reason or ("crashed" if telemetry.crashed else "did not land"),
            max_height_m=round(self.max_height_m, 3),
        )
