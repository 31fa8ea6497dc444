"""A compiled mission tree on a scripted drone and a fake clock, ticked by hand (used by the tree tests)."""

from __future__ import annotations

import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Sequence

import py_trees
import pytest
from py_trees.common import Access, Status

from mission.clock import SimClock
from mission.tree.compiler import compile_tree
from mission.flight.commands import send_command
from mission.tree.context import (
    BLACKBOARD_COMMAND, BLACKBOARD_PERCEPTION, BLACKBOARD_REPORT, BLACKBOARD_SUMMARY, BLACKBOARD_TELEMETRY, FlightContext,
    PostFlightServices,
)
from mission.load.mission_file import Mission
from mission.host.manager import load_plugins, stage_specs
from mission.host.pipeline import Pipeline
from mission.record.recorder import FlightRecorder
from mission.stages import StageSpec
from mission.types import PerceptionResult, RopeDetection, Telemetry

STAGES = ["takeoff", "acquire_rope", "track_up", "land", "inspect"]
PM = load_plugins()


class ScriptedDrone:
    """A drone whose telemetry the test sets; it remembers every command it was sent."""

    def __init__(self) -> None:
        self.commands: list[tuple] = []

    def __getattr__(self, name: str):
        return lambda *args: self.commands.append((name, *args))


def flying(height_m: float = 2.0, battery: float = 0.9, link_age_s: float = 0.0) -> Telemetry:
    """Telemetry of a drone in the air at ``height_m`` (the harness stamps the time)."""
    return Telemetry(0.0, True, True, 0, 0, 0, 0, 0, 0, height_m, battery, link_age_s)


class Harness:
    """A compiled tree, its blackboard and a fake clock, ticked by hand."""

    def __init__(self, *, more_stages: Sequence[StageSpec] = (), **mission_overrides: object) -> None:
        raw = {"mission": "unit", "building": {"rope_length_m": 12, "takeoff": {"distance_m": 0.25}},
               "stages": [{"name": n} for n in STAGES]}
        raw.update(mission_overrides)
        self.mission = Mission.model_validate(raw)
        self.clock = SimClock()
        self.drone = ScriptedDrone()
        self.events: list[str] = []
        self._folder = tempfile.TemporaryDirectory(prefix="tree-harness-")  # removed with the harness
        self.flight_dir = Path(self._folder.name) / "flight"
        self.recorder = FlightRecorder(self.flight_dir, "mission: unit\n")
        self.ctx = FlightContext(
            self.mission, self.clock, on_event=lambda t, what: self.events.append(what),
            post_flight=PostFlightServices(self.recorder, Pipeline.from_mission(PM, self.mission)),
        )
        py_trees.blackboard.Blackboard.clear()
        self.bb = py_trees.blackboard.Client(name="test")
        for key in (BLACKBOARD_TELEMETRY, BLACKBOARD_PERCEPTION, BLACKBOARD_COMMAND, BLACKBOARD_SUMMARY, BLACKBOARD_REPORT):
            self.bb.register_key(key, access=Access.WRITE)
        specs = {**stage_specs(PM), **{spec.name: spec for spec in more_stages}}
        self.root = compile_tree(self.ctx, specs)
        self.tree = py_trees.trees.BehaviourTree(self.root)

    @property
    def post_flight_runs(self) -> int:
        """How many reports the post-flight branch wrote (0 or 1)."""
        return int((self.flight_dir / "report.json").exists())

    def node(self, name: str) -> py_trees.behaviour.Behaviour:
        return next(n for n in self.root.iterate() if n.name == name)

    def tick(self, telemetry: Telemetry, rope: bool = True, dt_s: float = 1 / 30) -> None:
        """One tick at the clock's time; with ``rope`` the ropes are centred at 25 cm, where the drone was put
        down (the pose estimate takes the sighting as the executive does)."""
        perception = None
        telemetry = replace(telemetry, time_s=self.clock.now())
        if telemetry.flying:
            self.ctx.state.lifted_off()
        self.ctx.pose.integrate_telemetry(telemetry)
        if rope:
            det = RopeDetection(160, 156, 164, 0.9, (156, 0, 8, 240), index=0, position_class=3)
            perception = PerceptionResult(0, self.clock.now(), (det,), 25.0, det, 0.0)
            self.ctx.state.rope_sighted(self.clock.now())
            taken = self.ctx.pose.observe_rope(0.25, 0.0, self.clock.now())
            self.ctx.rope_map.observe_rope(0.25, 0.0, taken)
        self.bb.set(BLACKBOARD_TELEMETRY, telemetry)
        self.bb.set(BLACKBOARD_PERCEPTION, perception)
        self.bb.set(BLACKBOARD_COMMAND, None)
        self.tree.tick()
        send_command(self.drone, self.mission.drone, self.bb.get(BLACKBOARD_COMMAND))
        self.clock.advance(dt_s)

    def ticks(self, seconds: float, telemetry: Telemetry, rope: bool = True) -> None:
        for _ in range(round(seconds * 30)):
            self.tick(telemetry, rope)

    def climb_to_tracking(self) -> None:
        """Take off and acquire, so that the next ticks are in Track up."""
        for _ in range(400):
            self.tick(flying(1.0))
            if self.node("Track up").status == Status.RUNNING:
                return
        pytest.fail("never reached Track up")

    def last(self, command: str) -> tuple:
        """The latest ``command`` the drone was sent, with its arguments."""
        return next(c for c in reversed(self.drone.commands) if c[0] == command)
