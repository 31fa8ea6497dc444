"""What every behaviour of a flight shares: the mission, the clock, the flight's state, and the blackboard keys.

The per-tick values live on the py_trees blackboard: the executive writes ``telemetry`` and ``perception``
before each tick, and a behaviour that wants the drone to do something writes this tick's ``command``
(behaviours never call the drone: the executive clips, sends and records the one command of each tick).
The post-flight branch writes the flight's ``summary`` and ``report``. This object carries what does not
change from tick to tick: the mission, the clock, and the state the flight builds up (the pose estimate, the
rope map, the cage, the gust estimate and the clearances they give, the battery's drain and the descent it
budgets, the flight's facts), each with its one owner (see docs/architecture.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Protocol

from mission.clock import Clock
from mission.load.mission_file import Mission
from mission.post_flight.inspection import InspectionPlugins
from mission.post_flight.report import RecordFacts
from mission.record.recorder import FlightRecorder
from mission.state.cage import CageBox
from mission.state.clearance import Clearance
from mission.state.descent_budget import DescentBudget
from mission.state.drain import DrainEstimator
from mission.state.flight_state import FlightState
from mission.state.gusts import GustEstimate
from mission.state.pose import PoseEstimate
from mission.state.rope_map import RopeMap

BLACKBOARD_TELEMETRY = "telemetry"
BLACKBOARD_PERCEPTION = "perception"
BLACKBOARD_COMMAND = "command"
BLACKBOARD_SUMMARY = "summary"
BLACKBOARD_REPORT = "report"


class Tally(Protocol):
    """Something that counts trouble all flight (failing plugins, overrunning ticks) and sums it up at the end."""

    def summary_lines(self) -> list[str]:
        """One event line per kind of trouble seen, or none."""


@dataclass(frozen=True)
class PostFlightServices:
    """What the post-flight branch works with: the recorder it closes, the plugins that inspect the recording,
    the flight-long tallies it sums up into the events first, what the report's record says beyond the mission,
    where earlier inspections of the lift are (None: compare with none), a progress callback
    ``(frames done, frames in all)`` for the inspection, and whether the inspection is still wanted, asked when
    the flight gets there and after every frame (a stopped flight, or a campaign that is stopping, skips or
    stops it)."""

    recorder: FlightRecorder
    plugins: InspectionPlugins
    tallies: tuple[Tally, ...] = ()
    facts: RecordFacts = RecordFacts()
    history_dir: Path | None = None
    progress: Callable[[int, int], None] | None = None
    inspection_wanted: Callable[[], bool] = lambda: True


@dataclass
class FlightContext:
    """What the behaviours of one flight share; the flight's state is built from the mission."""

    mission: Mission
    clock: Clock
    on_event: Callable[[float, str], None] = lambda t_s, what: None
    post_flight: PostFlightServices | None = None
    """None when the tree is only compiled for display (``ropescout tree``)."""
    state: FlightState = field(init=False)
    pose: PoseEstimate = field(init=False)
    rope_map: RopeMap = field(init=False)
    cage: CageBox = field(init=False)
    gusts: GustEstimate = field(init=False)
    clearance: Clearance = field(init=False)
    drain: DrainEstimator = field(init=False)
    descent_budget: DescentBudget = field(init=False)
    numbering_sigma_m: float | None = None
    """While the search numbers the ropes from the row's ends: the position's uncertainty before the first sighting
    (its sigma after that sighting is its own numbering's), which the numbering's prior is then given."""

    def __post_init__(self) -> None:
        self.state = FlightState()
        self.pose = PoseEstimate.from_mission(self.mission)
        settings = self.mission.rope_map
        self.rope_map = RopeMap(self.pose, settings.cells, settings.cell_cm / 100)
        self.cage = CageBox.from_mission(self.mission)
        self.gusts = GustEstimate()
        self.clearance = Clearance(self.mission, self.pose, self.gusts)
        self.drain = DrainEstimator(prior_per_s=1 / (60 * self.mission.drone.battery.hover_minutes))
        self.descent_budget = DescentBudget(self.mission, self.drain)

    def event(self, what: str) -> None:
        """Log a flight event at the current time."""
        self.on_event(self.clock.now(), what)

    def flight_time_s(self) -> float:
        """Seconds since take-off, or 0 before it."""
        return self.state.flight_time_s(self.clock.now())
