"""The post-flight branch: close the flight record once the drone is down, then inspect the recording.

The branch runs whatever happened in the air. Closing the record waits one tick, so that the airborne
branch's last command (an emergency stop, a landing) is sent and recorded before the record is closed and
the slow post-flight work starts; then it sums up the flight-long tallies into the events and writes
``flight.json``. The inspection reads the closed folder back, as ``ropescout inspect`` does, and writes the
report.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from py_trees.common import Access, Status

from mission.post_flight import inspect_and_report
from mission.record.records import FlightSummary
from mission.tree.behaviours import FlightBehaviour
from mission.tree.context import BLACKBOARD_REPORT, BLACKBOARD_SUMMARY, FlightContext, PostFlightServices
from mission.types import RopeConstruction, Telemetry


def close_flight_record(ctx: FlightContext, services: PostFlightServices, telemetry: Telemetry) -> FlightSummary:
    """Sum up the tallies into the events, then write ``flight.json`` with how the flight ended and what the
    distance plugin measured of the ropes' construction (the inspection is told it from there)."""
    for tally in services.tallies:
        for line in tally.summary_lines():
            ctx.event(line)
    summary = replace(ctx.state.summary(ctx.mission.mission, telemetry, ctx.clock.now()),
                      rope_construction=measured_construction(ctx, services.plugins))
    services.recorder.finish(summary)
    return summary


def measured_construction(ctx: FlightContext, plugins: object) -> RopeConstruction | None:
    """What the distance plugin measured of the ropes' construction over the flight, or None; a plugin that
    raises or answers anything but a ``RopeConstruction`` is an event."""
    if not hasattr(plugins, "rope_construction"):
        return None
    try:
        construction = plugins.rope_construction()
        if construction is not None and not isinstance(construction, RopeConstruction):
            raise TypeError(f"returned {type(construction).__name__}, not a mission.api.RopeConstruction")
    except Exception as exc:  # a plugin's bug must not keep the flight's record open
        ctx.event(f"the distance plugin's rope construction failed: {type(exc).__name__}: {exc}")
        return None
    return construction


class InspectionStopped(Exception):
    """The inspection stopped part way: it was no longer wanted (the flight or its campaign was stopped)."""


def inspect_recording(ctx: FlightContext, services: PostFlightServices) -> dict[str, Any]:
    """Inspect the closed flight folder and write its report there; the report.json content. Raises
    ``InspectionStopped`` at the first frame after ``services.inspection_wanted()`` turns False: a long
    flight's inspection takes minutes, and a stop must not wait for it."""
    def progress(done: int, total: int) -> None:
        if not services.inspection_wanted():
            raise InspectionStopped(f"inspection stopped after {done} of {total} recorded frames: the flight was stopped "
                                    "(run `ropescout inspect` on this folder)")
        if services.progress is not None:
            services.progress(done, total)

    folder = services.recorder.flight_dir
    return inspect_and_report(folder, folder, ctx.mission, services.plugins, services.facts, progress, services.history_dir)


class PostFlightNode(FlightBehaviour):
    """Base of the post-flight nodes: the post-flight services, and write access to the summary and the report."""

    def __init__(self, name: str, ctx: FlightContext) -> None:
        super().__init__(name, ctx)
        self.blackboard.register_key(BLACKBOARD_SUMMARY, access=Access.WRITE)
        self.blackboard.register_key(BLACKBOARD_REPORT, access=Access.WRITE)

    @property
    def services(self) -> PostFlightServices:
        if self.ctx.post_flight is None:
            raise RuntimeError(f"{self.name} ran in a tree built for display only")
        return self.ctx.post_flight


class CloseFlightRecord(PostFlightNode):
    """Write ``flight.json`` (how the flight ended), one tick after the airborne branch finished."""

    def initialise(self) -> None:
        self._waited = False

    def update(self) -> Status:
        if not self._waited:
            self._waited = True
            self.feedback_message = "the last command goes out"
            return Status.RUNNING
        summary = close_flight_record(self.ctx, self.services, self.telemetry)
        self.blackboard.set(BLACKBOARD_SUMMARY, summary)
        self.feedback_message = f"{summary.outcome}: {summary.landing_reason}"
        return Status.SUCCESS


class InspectRecording(PostFlightNode):
    """Run the defect detectors over the recorded flight and write the report; a failure is an event, not a crash."""

    def update(self) -> Status:
        if not self.services.inspection_wanted():
            self.ctx.event("inspection skipped: the flight was stopped (run `ropescout inspect` on this folder)")
            self.feedback_message = "inspection skipped"
            return Status.SUCCESS
        try:
            report = inspect_recording(self.ctx, self.services)
        except InspectionStopped as stopped:
            self.ctx.event(str(stopped))
            self.feedback_message = "inspection stopped"
            return Status.SUCCESS
        except Exception as exc:  # the report of a flight must never crash the executive
            self.ctx.event(f"inspection failed: {type(exc).__name__}: {exc}")
            self.feedback_message = "inspection failed"
            return Status.FAILURE
        self.blackboard.set(BLACKBOARD_REPORT, report)
        self.feedback_message = "report written"
        return Status.SUCCESS
