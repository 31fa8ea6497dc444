"""The flight loop: poll the drone, run perception, update the flight's state, tick the tree, send its command.

One tick, in the order data flows::

    drone.telemetry()/messages()/frame() -> perception hooks -> pose estimate, rope map -> blackboard
        -> tree tick -> the tick's command: clipped, sent to the drone, recorded -> flight folder, status view

The tree does the rest: its failsafes decide, its stages fly, and its post-flight branch closes the flight
record and inspects it. Around the loop: Ctrl-C or SIGTERM asks the tree to land (its "Operator stop"
failsafe) and the flight ends as usual, report and all; a second one stops the loop at once, sends one last
landing command and closes the flight folder without the inspection. A tick that takes longer than the
control period (wall time: always on a real drone, with ``--realtime`` in the simulator) is counted and
reported in the events. What the drone says (an autopilot's status texts, the simulator's injected faults)
goes into the events as it arrives.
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
from mission.drone import Drone
from mission.flight.commands import send_command
from mission.flight.perception import WALL_BACKSTOP_S, GroupPrior, GuardedPerception, PerceptionStep
from mission.flight.status import ProgressBar, StatusView, telemetry_line, tree_statuses
from mission.host.manager import drone_backends, flight_plugins, plugin_listing, stage_specs
from mission.host.pipeline import Pipeline
from mission.load.mission_file import Mission
from mission.post_flight.report import RecordFacts, started_at_of
from mission.record.recorder import FlightRecorder
from mission.record.records import FlightSummary
from mission.tree.compiler import compile_tree
from mission.tree.context import (
    BLACKBOARD_COMMAND,
    BLACKBOARD_PERCEPTION,
    BLACKBOARD_REPORT,
    BLACKBOARD_SUMMARY,
    BLACKBOARD_TELEMETRY,
    FlightContext,
    PostFlightServices,
)
from mission.tree.post_flight_nodes import InspectionStopped, close_flight_record, inspect_recording
from mission.types import Command, PerceptionResult, Telemetry

EXIT_COMPLETE, EXIT_INCOMPLETE, EXIT_UNSAFE, EXIT_GROUNDED = 0, 3, 4, 5
OUTCOME_EXIT_CODES = {"complete": EXIT_COMPLETE, "incomplete": EXIT_INCOMPLETE, "unsafe": EXIT_UNSAFE,
                      "grounded": EXIT_GROUNDED}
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


def new_flight_dir(out_dir: Path, mission_name: str, label: str = "") -> Path:
    """A folder for this flight that did not exist before: ``<mission>-<date-time>[-<label>][-k]``."""
    slug = re.sub(r"[^A-Za-z0-9_.-]+", "-", mission_name).strip("-") or "mission"
    stem = f"{slug}-{datetime.now().strftime('%Y%m%d-%H%M%S')}" + (f"-{label}" if label else "")
    candidate, k = out_dir / stem, 1
    while candidate.exists():
        k += 1
        candidate = out_dir / f"{stem}-{k}"
    return candidate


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

    def summary_lines(self) -> list[str]:
        """One line for the events if any tick overran (a ``Tally``)."""
        if not self.overruns:
            return []
        return [f"ticks that overran the {1000 * self.period_s:.0f} ms period: {self.overruns} of {self.ticks} "
                f"(longest {1000 * self.longest_s:.0f} ms)"]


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
        self, mission: Mission, mission_text: str, pm: pluggy.PluginManager, flight_dir: Path,
        realtime: bool = False, status: StatusView | None = None, history: bool = True,
    ) -> None:
        """A connected drone and a compiled tree, ready to ``run()``; with ``history`` the report compares the flight
        with the earlier inspections of the same lift in the folder beside ``flight_dir``."""
        self.mission = mission
        self.pm = pm
        self.pipeline = Pipeline.from_mission(pm, mission)
        backend = drone_backends(pm)[mission.drone.backend]
        self.simulated = backend.simulated
        self.clock: Clock = SimClock() if self.simulated else WallClock()
        self.wall = WallClock()
        self.drone: Drone = backend.make(mission, self.clock)
        self.drone.connect()  # before anything is written: a drone that does not answer leaves no folder
        self.realtime = realtime
        self.status = status or StatusView(quiet=True)
        self.flight_dir = flight_dir
        self.recorder = FlightRecorder(flight_dir, mission_text)
        self.events: list[tuple[float, str]] = []
        self.perceive = GuardedPerception(  # judged on simulated time unless paced to the wall clock
            PerceptionStep(mission, self.pipeline), mission.safety.perception_timeout_s, self._event_now, self.clock,
            wall_backstop_s=WALL_BACKSTOP_S if self.simulated and not realtime else None,
        )
        self.overruns = TickOverruns(1.0 / mission.drone.control_hz, self._event_now)
        self.ctx = FlightContext(
            mission, self.clock, on_event=self._record_event,
            post_flight=PostFlightServices(
                self.recorder, self.pipeline, (self.perceive, self.overruns),
                RecordFacts(started_at_of(flight_dir), self.simulated, plugin_versions(pm)),
                Path(flight_dir).parent if history else None, self._inspection_progress,
                inspection_wanted=lambda: not self._stop_at_once(),
            ),
        )
        self._inspection_bar: ProgressBar | None = None
        self.flight_plugins = flight_plugins(pm, self.drone)
        py_trees.blackboard.Blackboard.clear()
        self.blackboard = py_trees.blackboard.Client(name="executive")
        for key in (BLACKBOARD_TELEMETRY, BLACKBOARD_PERCEPTION, BLACKBOARD_COMMAND, BLACKBOARD_SUMMARY, BLACKBOARD_REPORT):
            self.blackboard.register_key(key, access=Access.WRITE)
        self.root = compile_tree(self.ctx, stage_specs(pm))
        self.nodes = tuple(self.root.iterate())
        """The tree's nodes, root first (the compiled tree does not change shape in flight)."""
        self.perception: PerceptionResult | None = None
        self.telemetry: Telemetry | None = None
        self.signals: list[str] = []
        self._last_frame_seq: int | None = None
        self._last_statuses: dict[str, str] = {}

    def _record_event(self, t_s: float, what: str) -> None:
        self.events.append((t_s, what))
        self.recorder.record_event(t_s, what)

    def _event_now(self, what: str) -> None:
        self.ctx.event(what)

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
        summary, report = self._left_behind()
        self.recorder.close()
        return FlightResult(self.flight_dir, summary, report)

    def _stop_at_once(self) -> bool:
        """True after the operator's second stop request."""
        return len(self.signals) >= 2

    def _end_flight(self) -> None:
        """End the flight plugins, and close the drone, after a last landing command if stopped at once."""
        self.pm.hook.ropescout_flight_finished()
        self.perceive.close()
        for plugin in self.flight_plugins:
            self.pm.unregister(plugin)
        if self._stop_at_once():
            self.ctx.event("operator stop, again: stopped at once with a last landing command; "
                           "the inspection is skipped (run `ropescout inspect` on this folder)")
            send_command(self.drone, self.mission.drone, Command.land())
        self.drone.close()

    def _left_behind(self) -> tuple[FlightSummary, dict[str, Any]]:
        """The summary and report the tree's post-flight branch wrote; when the loop stopped before the tree got
        there (a second operator stop, the executive's time limit), the record is closed here, and inspected
        unless the operator stopped at once."""
        summary = self._board(BLACKBOARD_SUMMARY)
        if summary is None:
            assert self.ctx.post_flight is not None
            summary = close_flight_record(self.ctx, self.ctx.post_flight, self.telemetry or self.drone.telemetry())
            if self.ctx.post_flight.inspection_wanted():
                try:
                    return summary, inspect_recording(self.ctx, self.ctx.post_flight)
                except InspectionStopped as stopped:
                    self.ctx.event(str(stopped))
        report = self._board(BLACKBOARD_REPORT)
        if report is None:  # no inspection stage ran, or it failed: the report holds the header and the events
            report = {**asdict(summary), "events": [{"t_s": t_s, "what": what} for t_s, what in self.events]}
        return summary, report

    def _inspection_progress(self, done: int, total: int) -> None:
        """The inspection's progress bar, below the last status drawing; closed when the last frame is done."""
        if self._inspection_bar is None:
            self.status.forget()
            self._inspection_bar = self.status.progress("inspecting", total, "frames")
        self._inspection_bar.update(done, total)
        if done >= total:
            self._inspection_bar.close()

    def _board(self, key: str) -> Any:
        return self.blackboard.get(key) if self.blackboard.exists(key) else None

    def _count_overrun(self, compute_s: float) -> None:
        """Count an airborne tick that overran its period: on a real drone always, in the simulator with --realtime."""
        airborne = self.telemetry is not None and self.telemetry.flying
        if airborne and (not self.simulated or self.realtime):
            self.overruns.add(compute_s)

    def _wait_for_next_tick(self, period_s: float, tick_start_wall_s: float) -> None:
        """Advance simulated time by one period, or sleep to the next tick.

        Simulated time is paced to the wall clock with --realtime, and also while a plugin call stuck past the
        perception guard's wall backstop is outstanding: until it returns, the drone is blind for as long as it
        would be in the air, however fast the simulator runs.
        """
        if self.simulated:
            assert isinstance(self.clock, SimClock)
            self.clock.advance(period_s)
            if not self.realtime and not self.perceive.abandoned_call_running:
                return
        time.sleep(max(0.0, period_s - (self.wall.now() - tick_start_wall_s)))

    def tick(self) -> None:
        """One control period: sense, perceive, update the state, decide, command, record."""
        self._take_stop_request()
        telemetry = self.drone.telemetry()
        self.telemetry = telemetry
        for what in self.drone.messages():
            self.ctx.event(what)
        self.ctx.drain.add(telemetry.time_s, telemetry.battery_fraction)
        self.ctx.pose.integrate_telemetry(telemetry)
        self._watch_gusts(telemetry)
        self.ctx.state.reached(telemetry.height_m)
        if telemetry.flying:
            self.ctx.state.lifted_off()
        self._perceive_new_frame(telemetry)
        self.blackboard.set(BLACKBOARD_TELEMETRY, telemetry)
        self.blackboard.set(BLACKBOARD_PERCEPTION, self.perception)
        self.blackboard.set(BLACKBOARD_COMMAND, None)
        self._tick_tree()
        sent = send_command(self.drone, self.mission.drone, self.blackboard.get(BLACKBOARD_COMMAND))
        if sent is not None:
            self.ctx.gusts.sent(self.ctx.clock.now(), (sent.forward_m_s, sent.right_m_s) if sent.kind == "velocity" else (0.0, 0.0))
        self._record_tick(telemetry, sent)

    def _tick_tree(self) -> None:
        """Tick the tree once. ``py_trees.trees.BehaviourTree.tick`` would also walk the whole tree twice for
        visitors and handlers, which this flight has none of."""
        for _node in self.root.tick():
            pass

    def _watch_gusts(self, telemetry: Telemetry) -> None:
        """Give the gust estimate the measured velocity (it pairs the reading with the setpoint then in force)."""
        if telemetry.flying:
            self.ctx.gusts.add(telemetry.time_s, (telemetry.velocity_forward_m_s, telemetry.velocity_right_m_s))

    def _take_stop_request(self) -> None:
        """Hand the operator's first stop request to the tree (its Operator stop failsafe lands the drone)."""
        if self.signals and self.ctx.state.stop_requested is None:
            self.ctx.state.operator_stop(self.signals[0])
            self.ctx.event(f"operator stop: {self.signals[0]} received; landing (send it again to stop at once)")

    def _perceive_new_frame(self, telemetry: Telemetry) -> None:
        """Run perception on a frame not seen before; a failing plugin costs the frame, not the flight."""
        frame = self.drone.frame()
        if frame is None or frame.seq == self._last_frame_seq:
            return
        self._last_frame_seq = frame.seq
        perception = self.perceive(frame, telemetry, self._group_prior())
        self.perception = perception
        if perception.rope_in_sight:
            assert perception.distance_cm is not None and perception.group_lateral_m is not None
            self.ctx.state.rope_sighted(self.clock.now())
            sigma_m = None if perception.distance_sigma_cm is None else perception.distance_sigma_cm / 100
            taken = self.ctx.pose.observe_rope(perception.distance_cm / 100, perception.group_lateral_m, frame.time_s, sigma_m)
            self.ctx.rope_map.observe_rope(perception.distance_cm / 100, perception.group_lateral_m, taken)
        self.recorder.record_frame(frame, telemetry, perception)

    def _group_prior(self) -> GroupPrior:
        """Where the pose estimate puts the rope group, for numbering the ropes in the next frame (as uncertain as
        the search says while it numbers them from the row's ends: ``FlightContext.numbering_sigma_m``)."""
        pose = self.ctx.pose
        forward_m, right_m = pose.rope_group_body_m()
        return GroupPrior(right_m, forward_m, max(pose.position_sigma_m(), self.ctx.numbering_sigma_m or 0.0))

    def _record_tick(self, telemetry: Telemetry, sent: Command | None) -> None:
        statuses = tree_statuses(self.nodes)
        if statuses != self._last_statuses:
            self._last_statuses = statuses
            self.recorder.record_tree(self.clock.now(), statuses, py_trees.display.unicode_tree(self.root, show_status=True))
        pose_xy_m = [round(float(v), 4) for v in self.ctx.pose.xy_m]
        command = None if sent is None else asdict(sent)
        self.recorder.record_tick(telemetry, {"tree": self.root.status.value, "shaft_xy_m": pose_xy_m, "command": command})
        budget_left_s = 60 * self.mission.drone.flight_budget_min - self.ctx.flight_time_s()
        self.status.update(self.root, telemetry_line(telemetry, self.perception, budget_left_s, self.clock.now()))


def plugin_versions(pm: pluggy.PluginManager) -> dict[str, str]:
    """Each loaded plugin's version, for the report's record."""
    return {entry["name"]: str(entry["version"]) for entry in plugin_listing(pm)}
