"""The built-in stages a mission file can list, registered through ``ropescout_tree_stages`` like a plugin's."""

from __future__ import annotations

import py_trees
from pydantic import Field

from mission import hookimpl
from mission.tree.behaviours import AcquireRope, DescendAndLand, SearchRope, TakeOff, TrackUp
from mission.tree.context import FlightContext
from mission.tree.compiler import filming_standoff_cm
from mission.tree.composites import Recovery
from mission.tree.post_flight_nodes import InspectRecording
from mission.load.mission_file import Mission
from mission.stages import StageParams, StageSpec
from mission.state.clearance import row_end_aim_m

CLIMB_ROW_END = -1
"""A row wider than the view is filmed one end at a time: the climb aims at rope 1's end, the planned descent at
the last rope's (``HoldStandoff.row_end``), so both ends are seen on one flight. The descent then films at the
climb's speed while the battery and the flight budget allow, so that its end is filmed as closely as the climb's."""


class TakeOffParams(StageParams):
    height_m: float = Field(1.0, gt=0.2, le=5, description="Hover height after take-off")
    timeout_s: float = Field(20.0, gt=1, le=300)


class AcquireParams(StageParams):
    standoff_cm: float = Field(25.0, ge=10, le=60, description="Camera-to-rope distance to hold")
    tolerance_cm: float = Field(3.0, gt=0, le=20, description="How close to the stand-off counts as acquired")
    settle_s: float = Field(1.0, ge=0, le=30, description="How long it must stay there")
    approach_m: float = Field(0.3, ge=0, le=3, description="How far to creep forward looking for the ropes")
    timeout_s: float = Field(30.0, gt=1, le=600)


class TrackUpParams(StageParams):
    standoff_cm: float = Field(25.0, ge=10, le=60, description="Camera-to-rope distance to hold while climbing")
    climb_m_s: float = Field(0.3, gt=0, le=2, description="Climb speed with the rope centred")
    top_m: float | None = Field(None, gt=0, description="Height to stop at (default: building.rope_length_m)")


class LandParams(StageParams):
    descent_m_s: float | None = Field(
        None, gt=0, le=3, description="Descent speed (default: drone.max_descent_m_s; a row filmed from its ends "
        "descends at the climb's speed while the battery and the flight budget allow)")
    standoff_cm: float | None = Field(
        None, ge=10, le=60, description="Camera-to-rope distance to hold on the way down (default: the climb's)"
    )


class InspectParams(StageParams):
    """Post-flight inspection has no parameters of its own: thresholds are in ``inspection``."""


def search_recovery(ctx: FlightContext, main: py_trees.behaviour.Behaviour, standoff_cm: float) -> Recovery:
    """Wrap a rope-following stage so that a lost rope is searched for, a limited number of times in quick succession."""
    lost = ctx.mission.safety.rope_lost
    search = SearchRope(f"Search by rope map ({main.name})", ctx, standoff_cm, lost.search_timeout_s)
    return Recovery(f"{main.name} (search on loss)", main, search, lost.retries, lost.regain_after_s, ctx.clock)


def build_takeoff(ctx: FlightContext, p: TakeOffParams) -> py_trees.behaviour.Behaviour:
    return TakeOff("Take off", ctx, p.height_m, p.timeout_s)


def build_acquire(ctx: FlightContext, p: AcquireParams) -> py_trees.behaviour.Behaviour:
    acquire = AcquireRope("Acquire rope", ctx, p.standoff_cm, p.timeout_s, p.tolerance_cm, p.settle_s, p.approach_m)
    return search_recovery(ctx, acquire, p.standoff_cm)


def build_track_up(ctx: FlightContext, p: TrackUpParams) -> py_trees.behaviour.Behaviour:
    top_m = p.top_m if p.top_m is not None else ctx.mission.building.rope_length_m
    lost_after_s = ctx.mission.safety.rope_lost.lost_after_s
    track = TrackUp("Track up", ctx, p.standoff_cm, p.climb_m_s, top_m, lost_after_s, row_end=CLIMB_ROW_END)
    return search_recovery(ctx, track, p.standoff_cm)


def climb_m_s(mission: Mission) -> float:
    """The speed the mission's track_up stage climbs at (its default if it names none)."""
    track_up = next((stage for stage in mission.stages if stage.name == "track_up"), None)
    params = track_up.params if track_up is not None else {}
    return TrackUpParams.model_validate(params).climb_m_s


def build_land(ctx: FlightContext, p: LandParams) -> py_trees.behaviour.Behaviour:
    descent = p.descent_m_s or ctx.mission.drone.max_descent_m_s
    standoff_cm = p.standoff_cm if p.standoff_cm is not None else filming_standoff_cm(ctx.mission)
    filming_m_s = min(descent, climb_m_s(ctx.mission)) if row_end_aim_m(ctx.mission, standoff_cm / 100) > 0 else None
    return DescendAndLand("Descend and land", ctx, "mission complete", descent, standoff_cm, planned=True,
                          row_end=-CLIMB_ROW_END, filming_m_s=filming_m_s)


def build_inspect(ctx: FlightContext, p: InspectParams) -> py_trees.behaviour.Behaviour:
    return InspectRecording("Inspect recording", ctx)


BUILTIN_STAGES = [
    StageSpec("takeoff", TakeOffParams, build_takeoff, "Arm and climb to the hover height"),
    StageSpec("acquire_rope", AcquireParams, build_acquire, "Approach until the ropes are centred at the stand-off"),
    StageSpec("track_up", TrackUpParams, build_track_up, "Climb along the ropes to the top of the rope length"),
    StageSpec("land", LandParams, build_land, "Descend along the ropes and land"),
    StageSpec("inspect", InspectParams, build_inspect, "Run the defect detectors over the recorded video", airborne=False),
]


@hookimpl
def ropescout_tree_stages() -> list[StageSpec]:
    return BUILTIN_STAGES
