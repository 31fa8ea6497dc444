"""Compile a mission's stages into a py_trees tree wrapped in failsafes no mission file can leave out.

    Mission [sequence]
    ├── Flight [selector: the first branch that fires wins, and preempts those below]
    │   ├── Crashed          -> emergency stop
    │   ├── Taken over, down -> land now               (a mode of the vehicle's own that lands or returns it, or
    │   │                                                a takeover that ended on the ground)
    │   ├── Down unasked     -> land now               (on the ground after lift-off, no landing under way: a
    │   │                                                downdraft or the autopilot put it down; the flight ends)
    │   ├── Operator stop    -> descend and land       (Ctrl-C or SIGTERM; before take-off: never take off)
    │   ├── Battery critical -> land now
    │   ├── Link lost        -> land now               (telemetry stale for safety.link.land_after_s)
    │   ├── Turbulence       -> back off and land      (the gusts need a stand-off sightings cannot correct)
    │   ├── Return required  -> descend and land       (battery for the descent, or the flight budget)
    │   ├── Fly [pausing selector: a hold pauses the stages, which resume where they were]
    │   │   ├── Taken over   -> hands off              (a pilot's or a ground station's mode; resumes in GUIDED)
    │   │   ├── Link stale   -> hold                   (telemetry older than safety.link.hold_after_s)
    │   │   ├── Cage         -> back off into the cage (outside the shaft minus safety.cage's margins)
    │   │   └── Stages       -> the airborne stages in file order, then "mission complete"
    │   └── Abort            -> descend and land       (a stage failed: rope lost for good, timeout, a stage plugin raised)
    └── Post-flight [sequence] -> close the flight record, then the post-flight stages (inspection), run
                                  whatever happened in the air

Landing outranks holding (PX4 learned in its PR #12057 that a low battery must beat the geofence): a
battery, budget or link failsafe lands the drone even outside the cage. Link stale outranks the cage
because the cage is checked on the telemetry the stale link no longer brings. A takeover (a real autopilot
in a mode the executive did not ask for) outranks the rest of its kind: whoever took the drone is not fought.
See docs/safety.md.
"""

from __future__ import annotations

import py_trees
from py_trees.common import OneShotPolicy

from mission.tree.behaviours import (
    BackOffAndLand, BackOffIntoCage, DescendAndLand, HandsOff, Hold, LandNow, MarkMissionComplete,
)
from mission.clock import SimClock
from mission.tree.context import FlightContext
from mission.tree.post_flight_nodes import CloseFlightRecord
from mission.tree.failsafes import (
    BatteryCritical,
    Crashed,
    DownUnasked,
    EmergencyStop,
    LinkLost,
    LinkStale,
    OperatorStop,
    OutsideCage,
    ReturnRequired,
    TakenOverHolding,
    TakenOverLanding,
    Turbulence,
)
from mission.tree.composites import IsolatedStage, PausingSelector
from mission.load.mission_file import Mission
from mission.stages import StageSpec


DEFAULT_STANDOFF_CM = 25.0


class CompileError(Exception):
    """A stage the mission names is not installed (the loader reports this with its line first)."""


def failsafe(name: str, condition: py_trees.behaviour.Behaviour, action: py_trees.behaviour.Behaviour) -> py_trees.composites.Sequence:
    """A branch that runs ``action`` once ``condition`` fires."""
    return py_trees.composites.Sequence(name, memory=False, children=[condition, action])


def failed_stage_reason(sequence: py_trees.composites.Sequence) -> str:
    """Why the stages gave up, from the failed stage's name and its last feedback message."""
    for node in reversed(list(sequence.iterate())):
        if node is not sequence and node.status == py_trees.common.Status.FAILURE and node.feedback_message:
            return f"{node.name}: {node.feedback_message}"
    failed = [child.name for child in sequence.children if child.status == py_trees.common.Status.FAILURE]
    return f"{failed[0]} failed" if failed else "a stage failed"


def build_stage(ctx: FlightContext, spec: StageSpec, params: dict[str, object]) -> py_trees.behaviour.Behaviour | str:
    """The stage's behaviour, as its plugin builds it, or what went wrong when the build raised or returned
    something else (the stage then fails when its turn comes, and the drone lands: ``IsolatedStage``)."""
    validated = spec.params_model.model_validate(params)  # the loader checked them: an error here is the host's
    try:
        built = spec.build(ctx, validated)
    except Exception as exc:  # a plugin's bug must not keep the flight from being flown safely and reported
        return f"could not be built: {type(exc).__name__}: {exc}"
    if not isinstance(built, py_trees.behaviour.Behaviour):
        return f"could not be built: its build returned {type(built).__name__}, not a py_trees behaviour"
    return built


def stage_standoffs_cm(mission: Mission) -> list[float]:
    """The stand-offs the mission's stages name, in stage order."""
    return [float(stage.params["standoff_cm"]) for stage in mission.stages if stage.params.get("standoff_cm") is not None]


def filming_standoff_cm(mission: Mission) -> float:
    """The stand-off the mission films at: that of its last stage that names one (the built-in default, 25
    cm, if none does). Every descent flies it, so the way down is filmed like the way up."""
    standoffs = stage_standoffs_cm(mission)
    return standoffs[-1] if standoffs else DEFAULT_STANDOFF_CM


def compile_tree(ctx: FlightContext, stages: dict[str, StageSpec]) -> py_trees.composites.Sequence:
    """The whole tree of a mission: failsafes over the airborne stages, then the post-flight stages."""
    airborne, post_flight = [], []
    for stage in ctx.mission.stages:
        spec = stages.get(stage.name)
        if spec is None:
            raise CompileError(f"unknown stage {stage.name!r}; installed: {', '.join(sorted(stages))}")
        behaviour = IsolatedStage(stage.name, spec.plugin or "ropescout", build_stage(ctx, spec, stage.params), ctx.event)
        (airborne if spec.airborne else post_flight).append(behaviour)
    hold_s = ctx.mission.safety.trigger_hold_s
    descent = ctx.mission.drone.max_descent_m_s
    standoff_cm = filming_standoff_cm(ctx.mission)
    stages_sequence = py_trees.composites.Sequence(
        "Inspection flight", memory=True, children=[*airborne, MarkMissionComplete("Mission complete", ctx)]
    )
    fly = PausingSelector(
        "Fly",
        children=[
            failsafe("Taken over", TakenOverHolding("Taken over?", ctx), HandsOff("Hands off", ctx)),
            failsafe("Link stale", LinkStale("Link stale?", ctx), Hold("Hold for the link", ctx)),
            failsafe("Cage", OutsideCage("Outside the cage?", ctx), BackOffIntoCage("Back off into the cage", ctx)),
            py_trees.decorators.OneShot("Stages", stages_sequence, policy=OneShotPolicy.ON_COMPLETION),
        ],
    )
    flight = py_trees.composites.Selector(
        "Flight",
        memory=False,
        children=[
            failsafe("Crash", Crashed("Crashed?", ctx), EmergencyStop("Emergency stop", ctx)),
            failsafe("Taken over, down", TakenOverLanding("Taken over, coming down?", ctx),
                     LandNow("Land as taken over", ctx, "the vehicle took control")),
            failsafe("Down unasked", DownUnasked("Down unasked?", ctx, hold_s), LandNow("Stay down", ctx, "down unasked")),
            failsafe("Operator stop", OperatorStop("Operator stop?", ctx), DescendAndLand("Stop and land", ctx, "operator stop", descent, standoff_cm)),
            failsafe("Battery critical", BatteryCritical("Battery critical?", ctx, hold_s), LandNow("Land now", ctx, "battery critical")),
            failsafe("Link lost", LinkLost("Link lost?", ctx), LandNow("Land for the link", ctx, "link lost")),
            failsafe(
                "Turbulence",
                Turbulence("Too turbulent?", ctx, hold_s),
                BackOffAndLand("Back off and land", ctx, "turbulence", descent, standoff_cm),
            ),
            failsafe(
                "Return",
                ReturnRequired("Return required?", ctx, hold_s),
                DescendAndLand("Return and land", ctx, "return required", descent, standoff_cm),
            ),
            fly,
            DescendAndLand("Abort and land", ctx, lambda: failed_stage_reason(stages_sequence), descent, standoff_cm),
        ],
    )
    return py_trees.composites.Sequence(
        "Mission",
        memory=True,
        children=[
            py_trees.decorators.FailureIsSuccess("Flight over", flight),
            py_trees.composites.Sequence(
                "Post-flight", memory=True, children=[CloseFlightRecord("Close the flight record", ctx), *post_flight]
            ),
        ],
    )


def preview_tree(mission: Mission, stages: dict[str, StageSpec]) -> py_trees.behaviour.Behaviour:
    """The tree ``mission`` compiles to, built without a drone or a flight record, for ``ropescout tree``."""
    return compile_tree(FlightContext(mission, SimClock()), stages)
