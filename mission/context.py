"""What every behaviour of a flight shares: the mission, the drone, the clock, the rope map, the events.

The per-tick values (telemetry, perception) live on the py_trees blackboard under ``BLACKBOARD``;
this object carries the services that do not change during a flight, and the drone's position in the
shaft that the cage is checked against (``mission.geofence``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from mission.clock import Clock
from mission.drone import Drone
from mission.geofence import CageBox, ShaftEstimate
from mission.mission_file import Mission
from mission.rope_map import RopeMap

BLACKBOARD_TELEMETRY = "telemetry"
BLACKBOARD_PERCEPTION = "perception"


@dataclass
class FlightState:
    """Facts about the flight so far that the failsafes, the stages and the report all need."""

    takeoff_time_s: float | None = None
    rope_last_seen_s: float | None = None
    landing_reason: str | None = None
    mission_complete: bool = False
    max_height_m: float = 0.0
    stop_requested: str | None = None
    """Set by the executive when the operator asks the flight to end (Ctrl-C, SIGTERM): what they sent."""


@dataclass
class FlightContext:
    """Services shared by the behaviours of one flight."""

    mission: Mission
    drone: Drone
    clock: Clock
    rope_map: RopeMap
    state: FlightState = field(default_factory=FlightState)
    on_event: Callable[[float, str], None] = lambda t_s, what: None
    post_flight: Callable[[], None] = lambda: None
    shaft: ShaftEstimate = field(init=False)
    cage: CageBox = field(init=False)

    def __post_init__(self) -> None:
        self.shaft = ShaftEstimate.from_mission(self.mission)
        self.cage = CageBox.from_mission(self.mission)

    def event(self, what: str) -> None:
        """Log a flight event at the current time."""
        self.on_event(self.clock.now(), what)

    def flight_time_s(self) -> float:
        """Seconds since take-off, or 0 before it."""
        start = self.state.takeoff_time_s
        return 0.0 if start is None else self.clock.now() - start
