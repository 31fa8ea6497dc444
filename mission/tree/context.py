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
from mission.state.cage import CageBox
from mission.state.pose import ShaftEstimate
from mission.load.mission_file import Mission
from mission.state.rope_map import RopeMap
from mission.state.flight_state import FlightState

BLACKBOARD_TELEMETRY = "telemetry"
BLACKBOARD_PERCEPTION = "perception"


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
