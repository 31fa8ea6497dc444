"""The post-flight stage: hand the recorded flight to the inspection once the drone is down."""

from __future__ import annotations

import py_trees
from py_trees.common import Status

from mission.tree.context import FlightContext


class InspectFlight(py_trees.behaviour.Behaviour):
    """Runs the flight's post-flight step (inspection and report) once; a failure there is logged, not raised."""

    def __init__(self, name: str, ctx: FlightContext) -> None:
        super().__init__(name)
        self.ctx = ctx

    def update(self) -> Status:
        try:
            self.ctx.post_flight()
        except Exception as exc:  # the report of a flight must never crash the executive
            self.ctx.event(f"inspection failed: {type(exc).__name__}: {exc}")
            self.feedback_message = "inspection failed"
            return Status.FAILURE
        self.feedback_message = "report written"
        return Status.SUCCESS
