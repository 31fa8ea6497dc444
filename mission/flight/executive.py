"""The flight loop: poll the drone, run perception, update the rope map, tick the tree, record, repeat.

One tick, in the order data flows::

    drone.telemetry()/frame() -> perception hooks -> blackboard -> rope map -> tree tick -> drone setpoints
                                                                             \\-> flight folder, status view

Around the loop: Ctrl-C or SIGTERM asks the tree to land (its "Operator stop" failsafe) and the flight
ends as usual, report and all; a second one stops the loop at once, sends one last landing command and
closes the flight folder without the inspection. A tick that takes longer than the control period (wall
time: always on a real drone, with ``--realtime`` in the simulator) is counted and reported in the events.
In the simulator, the mission's faults are written into the events as they start and end.
"""

from __future__ import annotations

import re
import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from datetime import datetime
from pathlib import Path
from typing import Any, Callable, Iterator

import pluggy
import py_trees
from py_trees.common import Access, Status

from mission.clock import Clock, SimClock, WallClock
from mission.tree.compiler import compile_tree
from mission.tree.context import BLACKBOARD_PERCEPTION, BLACKBOARD_TELEMETRY, FlightContext
from mission.drone import Drone
from mission.state.drain import DrainEstimator
from mission.record.recorder import FlightRecorder
from mission.record.recording import FlightRecording
from mission.record.records import FlightSummary
from mission.post_flight.inspection import inspect_flight
from mission.load.mission_file import Mission
from mission.flight.perception import GuardedPerception, PerceptionStep
from mission.host.pipeline import Pipeline
from mission.host.manager import drone_backends, plugin_listing, stage_specs
from mission.post_flight.report import RecordFacts, started_at_of, write_report
from mission.state.rope_map import RopeMap
from mission.sim.faults import FaultLog, FaultSchedule, PluginFaults
from mission.flight.status import StatusView, telemetry_line, tree_statuses
from mission.types import PerceptionResult, Telemetry

EXIT_COMPLETE, EXIT_INCOMPLETE, EXIT_UNSAFE = 0, 3, 4
OUTCOME_EXIT_CODES = {"complete": EXIT_COMPLETE, "incomplete": EXIT_INCOMPLETE, "unsafe": EXIT_UNSAFE}
OVERRUN_ALLOWANCE_S = 300.0
"""The executive stops a flight that is still airborne this long after its budget ran out."""


@dataclass(frozen=True)
class FlightResult:
    """What a flight left behind: its folder, its summary and its report."""

    flight_dir: Path
    summary: FlightSummary
    report: dict[str, Any]

    @property
    def exit_code(self) -> int:
        return OUTCOME_EXIT_CODES[self.summary.outcome]


def new_flight_dir(out_dir: Path, mission_name: str, seed: int) -> Path:
    """A folder for this flight that did not exist before: ``<mission>-<date-time>-seed<N>[-k]``."""
    slug = re.sub(r"[^A-Za-z0-9_.-]+", "-", mission_name).strip("-") or "mission"
    stem = f"{slug}-{datetime.now().strftime('%Y%m%d-%H%M%S')}-seed{seed}"
    candidate, k = out_dir / stem, 1
    while candidate.exists():
        k += 1
        candidate = out_dir / f"{stem}-{k}"
    return candidate


def outcome_of(ctx: FlightContext, telemetry: Telemetry) -> str:
    """complete: the stages finished and the drone is down; incomplete: down early; unsafe: not down."""
    landed = not telemetry.flying and not telemetry.crashed
    if not landed:
        return "unsafe"
    return "complete" if ctx.state.mission_complete else "incomplete"


class TickOverruns:
    """Counts the ticks whose compute took longer than the control period; the first is an event."""

    def __init__(self, period_s: float, on_event: Callable[[str], None]) -> None:
        self.period_s = period_s
        self.on_event = on_event
        self.ticks = 0
        self.overruns = 0
        self.longest_s = 0.0

    def add(self, compute_s: float) -> None:
        """Count one tick that took ``compute_s`` of wall time."""
        self.ticks += 1
        if compute_s <= self.period_s:
            return
        self.overruns += 1
        self.longest_s = max(self.longest_s, compute_s)
        if self.overruns == 1:
            self.on_event(f"tick overran its period: {1000 * compute_s:.0f} ms > {1000 * self.period_s:.0f} ms (later ones are counted)")

    def summary(self) -> str | None:
        """One line for the events, or None if no tick overran."""
        if not self.overruns:
            return None
        return (f"ticks that overran the {1000 * self.period_s:.0f} ms period: {self.overruns} of {self.ticks} "
                f"(longest {1000 * self.longest_s:.0f} ms)")


@contextmanager
def operator_signals(on_signal: Callable[[str], None]) -> Iterator[None]:
    """Route Ctrl-C (SIGINT) and SIGTERM to ``on_signal(name)`` while flying (main thread only), then restore them."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    wanted = (signal.SIGINT, signal.SIGTERM)
    previous = {number: signal.getsignal(number) for number in wanted}
    for number in wanted:
        signal.signal(number, lambda received, _frame: on_signal(signal.Signals(received).name))
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


class Flight:
    """One flight of a mission: the drone, the tree, the recorder and the loop that ties them."""

    def __init__(
        self, mission: Mission, mission_text: str, pm: pluggy.PluginManager, flight_dir: Path, seed: int,
        realtime: bool = False, status: StatusView | None = None,
    ) -> None:
        self.mission = mission
        self.pipeline = Pipeline.from_mission(pm, mission)
        backend = drone_backends(pm)[mission.drone.backend]
        self.simulated = backend.simulated
        self.plugin_versions = plugin_versions(pm)
        self.clock: Clock = SimClock() if self.simulated else WallClock()
        self.wall = WallClock()
        self.drone: Drone = backend.make(mission, self.clock, seed)
        self.drone.connect()  # before anything is written: a drone that does not answer leaves no folder
        self.realtime = realtime
        self.status = status or StatusView(quiet=True)
        self.flight_dir = flight_dir
        self.recorder = FlightRecorder(flight_dir, mission_text)
        self.events: list[tuple[float, str]] = []
        self.drain = DrainEstimator(prior_per_s=1 / (60 * mission.drone.battery.hover_minutes))
        cell_m = mission.rope_map.cell_cm / 100
        self.ctx = FlightContext(
            mission, self.drone, self.clock, RopeMap(mission.rope_map.cells, cell_m),
            on_event=self._record_event, post_flight=self._post_flight,
        )
        faults = FaultSchedule.from_mission(mission, seed) if self.simulated else FaultSchedule(())
        self.fault_log = FaultLog(faults)
        self.plugin_faults = PluginFaults(self.pipeline, faults, lambda: self.ctx.state.takeoff_time_s)
        step = PerceptionStep(mission, self.plugin_faults)
        self.perceive = GuardedPerception(step, mission.safety.perception_timeout_s, self.ctx.event)
        self.overruns = TickOverruns(1.0 / mission.drone.control_hz, self.ctx.event)
        py_trees.blackboard.Blackboard.clear()
        self.blackboard = py_trees.blackboard.Client(name="executive")
        self.blackboard.register_key(BLACKBOARD_TELEMETRY, access=Access.WRITE)
        self.blackboard.register_key(BLACKBOARD_PERCEPTION, access=Access.WRITE)
        self.root = compile_tree(self.ctx, stage_specs(pm), self.drain)
        self.tree = py_trees.trees.BehaviourTree(self.root)
        self.perception: PerceptionResult | None = None
        self.telemetry: Telemetry | None = None
        self.summary: FlightSummary | None = None
        self.report: dict[str, Any] | None = None
        self.signals: list[str] = []
        self._last_frame_seq: int | None = None
        self._last_statuses: dict[str, str] = {}

    def _record_event(self, t_s: float, what: str) -> None:
        self.events.append((t_s, what))
        self.recorder.record_event(t_s, what)

    def request_stop(self, signal_name: str) -> None:
        """The operator asked the flight to end: land on the first request, stop the loop on the second.

        Called from a signal handler: it only records the request; the loop acts on it between ticks.
        """
        self.signals.append(signal_name)

    def run(self) -> FlightResult:
        """Fly until the tree finishes (landed and inspected) or the drone is lost; always leave a report."""
        period_s = 1.0 / self.mission.drone.control_hz
        deadline_s = 60 * self.mission.drone.flight_budget_min + OVERRUN_ALLOWANCE_S
        try:
            with operator_signals(self.request_stop):
                while self.root.status in (Status.INVALID, Status.RUNNING) and not self._stop_at_once():
                    tick_start_wall_s = self.wall.now()
                    self.tick()
                    self._count_overrun(self.wall.now() - tick_start_wall_s)
                    if self.clock.now() > deadline_s and self.root.status == Status.RUNNING:
                        self.ctx.event("executive time limit reached; stopping the flight")
                        break
                    self._wait_for_next_tick(period_s, tick_start_wall_s)
        finally:
            self._end_flight()
        if self.summary is None:  # the tree never reached its post-flight stage
            self._post_flight(inspect=not self._stop_at_once())
        self.recorder.close()
        assert self.summary is not None and self.report is not None
        return FlightResult(self.flight_dir, self.summary, self.report)

    def _stop_at_once(self) -> bool:
        """True after the operator's second stop request."""
        return len(self.signals) >= 2

    def _end_flight(self) -> None:
        """Release abandoned plugin calls and close the drone, after a last landing command if stopped at once."""
        self.plugin_faults.release()
        if self._stop_at_once():
            self.ctx.event("operator stop, again: stopped at once with a last landing command; "
                           "the inspection is skipped (run `ropescout inspect` on this folder)")
            self.drone.land()
        self.drone.close()

    def _sum_up_trouble(self) -> None:
        """The events that count what went wrong all flight: failing plugins, overrunning ticks."""
        self.perceive.close()
        overruns = self.overruns.summary()
        if overruns:
            self.ctx.event(overruns)

    def _count_overrun(self, compute_s: float) -> None:
        """Count an airborne tick that overran its period: on a real drone always, in the simulator with --realtime."""
        airborne = self.telemetry is not None and self.telemetry.flying
        if airborne and (not self.simulated or self.realtime):
            self.overruns.add(compute_s)

    def _wait_for_next_tick(self, period_s: float, tick_start_wall_s: float) -> None:
        """Advance simulated time by one period, or sleep to the next tick.

        Simulated time is paced to the wall clock with --realtime, and also while a hung plugin call is
        outstanding: a plugin that hangs for one wall second blinds the drone for one second, as it would
        in the air, however fast the simulator runs.
        """
        if self.simulated:
            assert isinstance(self.clock, SimClock)
            self.clock.advance(period_s)
            if not self.realtime and not self.perceive.busy:
                return
        time.sleep(max(0.0, period_s - (self.wall.now() - tick_start_wall_s)))

    def tick(self) -> None:
        """One control period: sense, perceive, map, decide, record."""
        self._take_stop_request()
        telemetry = self.drone.telemetry()
        self.telemetry = telemetry
        self._log_faults()
        self.drain.add(telemetry.time_s, telemetry.battery_fraction)
        self.ctx.rope_map.integrate_telemetry(telemetry)
        self.ctx.shaft.integrate_telemetry(telemetry)
        self.ctx.state.max_height_m = max(self.ctx.state.max_height_m, telemetry.height_m)
        self._perceive_new_frame(telemetry)
        self.blackboard.set(BLACKBOARD_TELEMETRY, telemetry)
        self.blackboard.set(BLACKBOARD_PERCEPTION, self.perception)
        self.tree.tick()
        self._record_tick(telemetry)

    def _take_stop_request(self) -> None:
        """Hand the operator's first stop request to the tree (its Operator stop failsafe lands the drone)."""
        if self.signals and self.ctx.state.stop_requested is None:
            self.ctx.state.stop_requested = self.signals[0]
            self.ctx.event(f"operator stop: {self.signals[0]} received; landing (send it again to stop at once)")

    def _log_faults(self) -> None:
        """Write the injected faults that started or ended since the last tick into the events."""
        if self.ctx.state.takeoff_time_s is not None:
            for what in self.fault_log.events_until(self.ctx.flight_time_s()):
                self.ctx.event(what)

    def _perceive_new_frame(self, telemetry: Telemetry) -> None:
        """Run perception on a frame not seen before; a failing plugin costs the frame, not the flight."""
        frame = self.drone.frame()
        if frame is None or frame.seq == self._last_frame_seq:
            return
        self._last_frame_seq = frame.seq
        perception = self.perceive(frame, telemetry)
        self.perception = perception
        if perception.rope_in_sight:
            assert perception.distance_cm is not None and perception.group_lateral_m is not None
            self.ctx.state.rope_last_seen_s = self.clock.now()
            self.ctx.rope_map.observe_rope(perception.distance_cm / 100, perception.group_lateral_m)
            self.ctx.shaft.observe_rope(perception.distance_cm / 100, perception.group_lateral_m, frame.time_s)
        self.recorder.record_frame(frame, telemetry, perception)

    def _record_tick(self, telemetry: Telemetry) -> None:
        statuses = tree_statuses(self.root)
        if statuses != self._last_statuses:
            self._last_statuses = statuses
            self.recorder.record_tree(self.clock.now(), statuses, py_trees.display.unicode_tree(self.root, show_status=True))
        shaft_xy_m = [round(float(v), 4) for v in self.ctx.shaft.xy_m]
        self.recorder.record_tick(telemetry, {"tree": self.root.status.value, "shaft_xy_m": shaft_xy_m})
        budget_left_s = 60 * self.mission.drone.flight_budget_min - self.ctx.flight_time_s()
        self.status.update(self.root, telemetry_line(telemetry, self.perception, budget_left_s, self.clock.now()))

    def _post_flight(self, inspect: bool = True) -> None:
        """Close the flight record, inspect the recorded video and write the report (once); without
        ``inspect`` only the summary is written and the report holds the header and the events."""
        if self.summary is not None:
            return
        self._sum_up_trouble()
        telemetry = self.telemetry or self.drone.telemetry()
        self.summary = FlightSummary(
            mission=self.mission.mission,
            outcome=outcome_of(self.ctx, telemetry),
            landed=not telemetry.flying and not telemetry.crashed,
            flight_time_s=round(self.ctx.flight_time_s(), 2),
            battery_at_landing_pct=round(100 * telemetry.battery_fraction, 2),
            landing_reason=self.ctx.state.landing_reason or ("crashed" if telemetry.crashed else "did not land"),
            max_height_m=round(self.ctx.state.max_height_m, 3),
        )
        self.recorder.finish(self.summary)
        if inspect:
            facts = RecordFacts(started_at_of(self.flight_dir), self.simulated, self.plugin_versions)
            self.status.forget()
            progress = self.status.progress("inspecting", 0, "frames")
            self.report = inspect_and_report(self.flight_dir, self.flight_dir, self.mission, self.pipeline, facts, progress.update)
            progress.close()
        else:
            self.report = {**asdict(self.summary), "events": [{"t_s": t_s, "what": what} for t_s, what in self.events]}


def plugin_versions(pm: pluggy.PluginManager) -> dict[str, str]:
    """Each loaded plugin's version, for the report's record."""
    return {entry["name"]: str(entry["version"]) for entry in plugin_listing(pm)}


def inspect_and_report(
    flight_dir: Path, out_dir: Path, mission: Mission, pipeline: Pipeline, facts: RecordFacts | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Post-flight inspection of a recorded flight, written as report.json and report.html in ``out_dir``, compared
    with the earlier inspections of the same lift beside the flight folder; ``progress(frames done, frames in all)``
    is called as the recording is read."""
    recording = FlightRecording.open(flight_dir)
    inspection = inspect_flight(recording, mission, pipeline, progress)
    facts = facts or RecordFacts(started_at_of(flight_dir))
    history_dir = None if mission.sim.randomise else Path(flight_dir).parent  # a randomised shaft is no lift's history
    return write_report(out_dir, mission, recording.summary, inspection, recording.events(), recording, facts, history_dir)
