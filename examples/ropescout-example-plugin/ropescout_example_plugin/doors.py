"""The ``landing_doors`` stage: stop at each landing door, hold the rope in view, and log it for the report.

Technicians read a shaft by its landings ("rust just above the 4th floor door"). This stage flies to each
door height in turn, highest first, holds the ropes centred at the stand-off for ``hold_s`` so the
recording has steady frames there, and logs an event naming the door, the range and the frames.
Place it after ``track_up`` (at the top, with the rope in sight) and before ``land``.
"""

from __future__ import annotations

from typing import Annotated

import py_trees
from py_trees.common import Status
from pydantic import Field

from mission.api import (
    FlightContext,
    HoldStandoff,
    PerceptionResult,
    StageParams,
    StageSpec,
    clip,
    search_recovery,
)

AT_DOOR_M = 0.05
"""Within this of a door's height the drone is at the door."""
VERTICAL_GAIN_PER_S = 1.0


class LandingDoorsParams(StageParams):
    """Parameters of ``landing_doors`` in a mission file."""

    heights_m: list[Annotated[float, Field(gt=0)]] = Field(..., min_length=1, description="Heights of the landing doors above take-off")
    hold_s: float = Field(2.0, gt=0, le=60, description="How long to hold at each door")
    standoff_cm: float = Field(25.0, ge=10, le=60, description="Camera-to-rope distance to hold")
    speed_m_s: float = Field(0.3, gt=0, le=1, description="Vertical speed between doors")


class VisitLandingDoors(HoldStandoff):
    """Fly to each door height (highest first), hold there for ``hold_s``, log an event; fails if the rope is lost."""

    def __init__(self, name: str, ctx: FlightContext, params: LandingDoorsParams) -> None:
        super().__init__(name, ctx, params.standoff_cm)
        self.params = params
        self.doors_m = sorted(params.heights_m, reverse=True)
        self._door = 0
        self._held_since_s: float | None = None
        self._first_frame = 0

    def initialise(self) -> None:
        self._door = 0
        self._held_since_s = None

    def update(self) -> Status:
        if self._door == len(self.doors_m):
            self.feedback_message = f"{len(self.doors_m)} doors visited"
            return Status.SUCCESS
        fix = self.rope_fix()
        if fix is None:
            return self._without_rope()
        error_m = self.telemetry.height_m - self.doors_m[self._door]
        if abs(error_m) > AT_DOOR_M:
            self._held_since_s = None
            self.hold_command(down_m_s=clip(VERTICAL_GAIN_PER_S * error_m, self.params.speed_m_s))
            self.feedback_message = f"to the door at {self.doors_m[self._door]:g} m"
            return Status.RUNNING
        self.hold_command()
        self._hold_at_door(fix)
        return Status.RUNNING

    def _without_rope(self) -> Status:
        """Hold the stand-off (by the pose estimate) while the rope is briefly out of sight; fail once it counts as lost."""
        self.hold_command()
        if not self.rope_seen_within_s(self.ctx.mission.safety.rope_lost.lost_after_s):
            self.ctx.event(f"rope lost at {self.telemetry.height_m:.2f} m on the way to a landing door")
            self.feedback_message = "rope lost"
            return Status.FAILURE
        self.feedback_message = "rope out of sight, holding"
        return Status.RUNNING

    def _hold_at_door(self, fix: PerceptionResult) -> None:
        """Count the hold at the current door; once long enough, log it and go on to the next."""
        now_s = self.ctx.clock.now()
        if self._held_since_s is None:
            self._held_since_s, self._first_frame = now_s, fix.frame_seq
        self.feedback_message = f"holding at the door at {self.doors_m[self._door]:g} m"
        if now_s - self._held_since_s >= self.params.hold_s:
            self.ctx.event(
                f"landing door at {self.doors_m[self._door]:g} m: rope held at {fix.distance_cm:.0f} cm "
                f"for {self.params.hold_s:g} s (frames {self._first_frame}-{fix.frame_seq})"
            )
            self._door += 1
            self._held_since_s = None


def build_landing_doors(ctx: FlightContext, params: LandingDoorsParams) -> py_trees.behaviour.Behaviour:
    """The stage's subtree: visit the doors, searching for the rope with the rope map if it is lost."""
    return search_recovery(ctx, VisitLandingDoors("Landing doors", ctx, params), params.standoff_cm)


LANDING_DOORS = StageSpec(
    name="landing_doors",
    params_model=LandingDoorsParams,
    build=build_landing_doors,
    description="Stop at each landing door on the way down, hold the rope in view, and log it",
)
