"""Stage plugins are isolated like perception plugins (issue 10): a stage that raises, returns no Status or
cannot be built ends as a failure, the abort branch lands the drone, the event names the stage and its
plugin, and the report is written."""

from __future__ import annotations

from pathlib import Path

import yaml
from py_trees.common import Status

from mission import hookimpl
from mission.api import FlightBehaviour, StageParams, StageSpec
from mission.flight.executive import Flight
from mission.host.catalogue import plugin_catalogue
from mission.host.manager import load_plugins
from mission.load.loader import load_mission_text
from tree_harness import Harness, flying


class ExplodeParams(StageParams):
    after_s: float = 1.0
    returns: str = "raise"


class Explode(FlightBehaviour):
    """Hovers for ``after_s``, then raises, or returns something that is not a Status."""

    def __init__(self, ctx, params: ExplodeParams) -> None:
        super().__init__("Explode", ctx)
        self.params = params
        self._start_s = 0.0

    def initialise(self) -> None:
        self._start_s = self.ctx.clock.now()

    def update(self):
        if self.ctx.clock.now() - self._start_s < self.params.after_s:
            return Status.RUNNING
        if self.params.returns == "raise":
            raise RuntimeError("boom")
        return {"status": "done"}


def explode_spec(build=lambda ctx, p: Explode(ctx, p)) -> StageSpec:
    return StageSpec("explode", ExplodeParams, build, "a stage with a bug", plugin="ropescout_bad")


def stages_with_explode(**params: object) -> list[dict]:
    return [{"name": "takeoff"}, {"name": "explode", "params": params}, {"name": "acquire_rope"}, {"name": "land"}]


def fly_to_explode(h: Harness, seconds: float = 3.0) -> None:
    h.ticks(1.0, flying(0.2))
    h.ticks(seconds, flying(1.0))


def test_a_stage_that_raises_fails_and_the_abort_branch_lands_naming_the_plugin():
    h = Harness(more_stages=[explode_spec()], stages=stages_with_explode())
    fly_to_explode(h)
    assert h.node("Abort and land").status == Status.RUNNING
    assert "stage 'explode' (plugin 'ropescout_bad') raised RuntimeError: boom; the stage failed" in h.events
    assert "ropescout_bad" in h.ctx.state.landing_reason and "boom" in h.ctx.state.landing_reason
    assert h.node("Acquire rope").status == Status.INVALID  # the stages after it never ran
    _name, _forward, _right, down, *_ = h.last("set_velocity")
    assert down > 0  # coming down


def test_a_stage_that_returns_no_status_fails_like_one_that_raises():
    h = Harness(more_stages=[explode_spec()], stages=stages_with_explode(returns="dict"))
    fly_to_explode(h)
    assert h.node("Abort and land").status == Status.RUNNING
    assert any(e.startswith("stage 'explode' (plugin 'ropescout_bad') returned something that is not a py_trees Status")
               for e in h.events)


def test_a_stage_whose_build_raises_compiles_and_fails_when_its_turn_comes():
    def build(ctx, p):
        raise KeyError("no such door")

    h = Harness(more_stages=[explode_spec(build)], stages=stages_with_explode())
    fly_to_explode(h, seconds=0.5)
    assert h.node("Abort and land").status == Status.RUNNING
    assert any("could not be built: KeyError" in e and "ropescout_bad" in e for e in h.events)


def test_a_stage_whose_build_returns_no_behaviour_fails_when_its_turn_comes():
    h = Harness(more_stages=[explode_spec(lambda ctx, p: "not a behaviour")], stages=stages_with_explode())
    fly_to_explode(h, seconds=0.5)
    assert h.node("Abort and land").status == Status.RUNNING
    assert any("its build returned str, not a py_trees behaviour" in e for e in h.events)


def test_the_event_is_told_once_however_often_the_failed_stage_is_ticked():
    h = Harness(more_stages=[explode_spec()], stages=stages_with_explode())
    fly_to_explode(h, seconds=5.0)
    assert sum("the stage failed" in e for e in h.events) == 1


class BadPlugin:
    """A plugin offering the stage that raises."""

    @hookimpl
    def ropescout_tree_stages(self) -> list[StageSpec]:
        return [StageSpec("explode", ExplodeParams, lambda ctx, p: Explode(ctx, p), "raises")]


def test_a_simulated_flight_with_a_raising_stage_lands_and_writes_its_report(tmp_path: Path):
    """Issue 10's stage-raises mission: before, a traceback, exit 1, the drone left flying, no report."""
    pm = load_plugins()
    pm.register(BadPlugin(), name="ropescout_bad")
    raw = {"mission": "stage-raises", "building": {"rope_length_m": 3},
           "stages": ["takeoff", {"explode": {"after_s": 2.0}}, "acquire_rope", "track_up", "land", "inspect"],
           "sim": {"seed": 1}}
    loaded = load_mission_text(yaml.safe_dump(raw), Path("stage-raises.yaml"), plugin_catalogue(pm))
    flight = Flight(loaded.mission, loaded.text, pm, tmp_path / "flight")
    result = flight.run()
    events = [e["what"] for e in result.report["events"]]
    assert "stage 'explode' (plugin 'ropescout_bad') raised RuntimeError: boom; the stage failed" in events
    assert result.report["landed"] and result.report["outcome"] == "incomplete"
    assert "ropescout_bad" in result.report["landing_reason"]
    assert (tmp_path / "flight" / "report.json").exists()
    truth = flight.drone.truth()
    assert truth.mode == "on ground" and truth.hit is None
