"""The failsafes: each one's fault injected, and the tree's reaction checked (which branch ran, that the drone
came down, the event in the log). First on a scripted drone and a fake clock, then in whole simulated flights
on a 3 m shaft (the truth channel only checks what really happened), and a SIGTERM to ``ropescout run``."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from py_trees.common import Status

from mission.tree import compiler
from mission.flight.executive import Flight, TickOverruns
from mission.state.drain import DrainEstimator
from mission.state.pose import PoseEstimate
from mission.load.loader import load_mission_text
from mission.load.mission_file import Mission
from mission.clock import SimClock
from mission.flight.perception import WALL_BACKSTOP_S, GuardedPerception, PerceptionStep, SimulatedHang
from mission.types import CameraIntrinsics, Frame, Refusal, RopeDetection, Takeover, Telemetry, as_reading
from mission.host.catalogue import plugin_catalogue
from tree_harness import PM, STAGES, Harness, flying

def test_the_failsafes_run_in_the_documented_order() -> None:
    h = Harness()
    flight = [child.name for child in h.node("Flight").children]
    fly = [child.name for child in h.node("Fly").children]
    assert flight == ["Crash", "Taken over, down", "Down unasked", "Operator stop", "Battery critical", "Link lost", "Turbulence", "Return",
                      "Fly", "Abort and land"]
    assert fly == ["Taken over", "Link stale", "Cage", "Stages"]
    labels = [line.split("── ")[1] for line in (compiler.__doc__ or "").splitlines() if "── " in line]
    documented = [label.split(" ->")[0].split(" [")[0].strip() for label in labels]
    assert documented == ["Flight", "Crashed", "Taken over, down", "Down unasked", "Operator stop", "Battery critical", "Link lost",
                          "Turbulence", "Return required", "Fly", "Taken over", "Link stale", "Cage", "Stages", "Abort", "Post-flight"]


PILOT = Takeover("LOITER", lands=False, by="the vehicle gave no reason: a pilot or another ground station")


def test_a_drone_a_pilot_took_is_left_alone_the_mission_resumes_when_it_is_back_and_ends_when_it_is_down() -> None:
    h = Harness()
    h.climb_to_tracking()
    sent = len(h.drone.commands)
    h.ticks(1.0, replace(flying(3.0), takeover=PILOT))
    assert h.node("Hands off").status == Status.RUNNING and h.node("Track up").status == Status.RUNNING  # paused
    assert len(h.drone.commands) == sent  # nothing asked of a drone someone else flies
    h.ticks(0.5, flying(3.0))  # back in the executive's mode
    assert h.node("Taken over").status == Status.FAILURE and h.node("Track up").status == Status.RUNNING
    assert h.events.count("take-off") == 1 and len(h.drone.commands) > sent
    h.ticks(1.0, replace(flying(3.0), takeover=PILOT))
    on_ground = Telemetry(0.0, False, False, 0, 0, 0, 0, 0, 0, 0.0, 0.9, 0.0, takeover=PILOT)
    h.ticks(0.2, on_ground)  # the pilot landed it
    assert h.node("Flight over").status == Status.SUCCESS
    assert h.ctx.state.landing_reason == ("the vehicle took control: LOITER, not asked by ropescout (the vehicle gave no "
                                          "reason: a pilot or another ground station), and it is down")


def test_a_drone_that_switches_to_a_landing_mode_of_its_own_is_landed_and_the_report_says_who() -> None:
    h = Harness()
    h.climb_to_tracking()
    failsafe = Takeover("LAND", lands=True, by="the vehicle said: Battery 1 is low 10.45V; Battery Failsafe")
    h.ticks(0.2, replace(flying(3.0), takeover=failsafe))
    assert h.node("Land as taken over").status == Status.RUNNING and h.last("land") == ("land",)
    h.ticks(0.2, flying(2.5))  # the land ropescout sent is accepted: LAND is its own mode now
    assert h.node("Land as taken over").status == Status.RUNNING  # still landing: the failsafe stays fired
    assert h.ctx.state.landing_reason == ("the vehicle took control: LAND, not asked by ropescout (the vehicle said: "
                                          "Battery 1 is low 10.45V; Battery Failsafe)")


def test_a_drone_put_on_the_floor_unasked_ends_the_flight_and_the_report_says_so() -> None:
    """A campaign flight in 1 m/s^2 gusts: a downdraft put the drone on the floor mid-climb, the autopilot
    disarmed, and Track up went on commanding the disarmed drone for 29 minutes until the time limit."""
    h = Harness()
    h.climb_to_tracking()
    on_floor = Telemetry(0.0, False, False, 0, 0, 0, 0, 0, 0, 0.0, 0.9, 0.0)
    h.ticks(0.5, on_floor)  # a bounce is not a landing: it must stay down for safety.trigger_hold_s
    assert h.node("Track up").status == Status.RUNNING and h.ctx.state.landing_reason is None
    h.ticks(1.0, on_floor)
    assert h.node("Flight over").status == Status.SUCCESS and h.post_flight_runs == 1
    assert h.ctx.state.landing_reason.startswith("down unasked: the drone is on the ground with no landing under way")
    assert not h.ctx.state.mission_complete
    assert "failsafe: " + h.ctx.state.landing_reason in h.events


def test_a_landing_the_mission_asked_for_is_not_down_unasked() -> None:
    h = Harness()
    h.climb_to_tracking()
    h.ticks(3.0, flying(12.5))  # the top of the rope: the descent stage lands it
    h.ticks(1.5, Telemetry(0.0, False, False, 0, 0, 0, 0, 0, 0, 0.0, 0.9, 0.0))
    assert h.ctx.state.mission_complete and not h.ctx.state.landing_reason.startswith("down unasked")
    assert h.node("Down unasked").status != Status.SUCCESS


def test_a_failsafe_that_takes_over_the_missions_own_descent_gives_the_landing_reason() -> None:
    """A report read "incomplete: mission complete" when gusts took over the last descent."""
    h = Harness()
    h.climb_to_tracking()
    h.ticks(1.0, flying(12.5))  # the top of the rope: the mission's own descent begins
    assert h.node("Descend and land").status == Status.RUNNING and h.ctx.state.landing_reason == "mission complete"
    h.ticks(2.0, flying(8.0, battery=0.03))
    assert h.node("Land now").status == Status.RUNNING
    assert h.ctx.state.landing_reason.startswith("battery critical")
    h.ticks(1.0, flying(8.0, battery=0.2))  # a reason a failsafe gave stands, as before
    assert h.ctx.state.landing_reason.startswith("battery critical")


def test_a_take_off_refused_for_good_fails_at_once_and_one_not_ready_yet_is_waited_for() -> None:
    h = Harness()
    on_ground = Telemetry(0.0, False, False, 0, 0, 0, 0, 0, 0, 0.0, 0.9, 0.0)
    h.tick(on_ground)
    waiting = replace(on_ground, refusal=Refusal("take-off", "Arm: Need Position Estimate", final=False))
    h.ticks(2.0, waiting)
    assert h.node("Take off").status == Status.RUNNING
    assert h.node("Take off").feedback_message == "waiting for the drone: Arm: Need Position Estimate"
    refused = replace(on_ground, refusal=Refusal("take-off", "arming refused (failed): PreArm: Compass not calibrated", True))
    h.tick(refused)
    h.ticks(0.2, on_ground)
    assert h.node("Flight over").status == Status.SUCCESS
    assert h.ctx.state.landing_reason == "Take off: refused by the drone: arming refused (failed): PreArm: Compass not calibrated"
    assert not h.ctx.state.left_ground


def test_outside_the_cage_the_mission_pauses_backs_off_and_resumes_where_it_was() -> None:
    h = Harness()
    h.climb_to_tracking()
    h.ctx.pose.xy_m = np.array([h.ctx.cage.x_max_m + 0.05, 0.0])  # drifted past the right wall's margin
    h.ticks(0.5, flying(3.0))
    assert h.node("Back off into the cage").status == Status.RUNNING
    assert h.node("Track up").status == Status.RUNNING  # paused, not cancelled
    _, forward, right, down, _yaw = h.last("set_velocity")
    assert right < -0.1 and down == 0.0
    assert any(e.startswith("failsafe: outside the cage") and "right wall" in e for e in h.events)
    h.ctx.pose.xy_m = np.array([h.ctx.cage.x_max_m - 0.15, 0.0])  # back inside by more than the hysteresis
    h.ticks(0.5, flying(3.0))
    assert h.node("Cage").status == Status.FAILURE and h.node("Track up").status == Status.RUNNING
    assert h.events.count("take-off") == 1 and any(e.startswith("failsafe over: outside the cage") for e in h.events)
    assert h.last("set_velocity")[3] < 0  # climbing again


def test_battery_outranks_the_cage() -> None:
    h = Harness()
    h.climb_to_tracking()
    h.ctx.pose.xy_m = np.array([h.ctx.cage.x_min_m - 0.05, 0.0])
    h.ticks(2.0, flying(10.0, battery=0.105))
    assert h.node("Return and land").status == Status.RUNNING
    assert h.node("Back off into the cage").status == Status.INVALID
    _, forward, right, down, _yaw = h.last("set_velocity")
    assert down > 0  # coming down, and steering back inside while it does
    assert any(e.startswith("failsafe: battery low") for e in h.events)


def test_a_stale_link_holds_and_the_mission_resumes_when_it_is_back() -> None:
    h = Harness()
    h.climb_to_tracking()
    h.ticks(1.0, flying(3.0, link_age_s=0.8))
    assert h.node("Hold for the link").status == Status.RUNNING and h.drone.commands[-1] == ("hold",)
    h.ticks(0.5, flying(3.0))
    assert h.node("Track up").status == Status.RUNNING
    assert any(e.startswith("failsafe: link stale") for e in h.events)
    assert any(e.startswith("failsafe over: link stale") for e in h.events)


def test_a_link_stale_for_the_timeout_lands_now_and_keeps_saying_so() -> None:
    h = Harness(safety={"link": {"hold_after_s": 0.5, "land_after_s": 2.0}})
    h.climb_to_tracking()
    h.ticks(1.5, flying(3.0, link_age_s=1.0))
    assert h.node("Hold for the link").status == Status.RUNNING
    h.ticks(1.0, flying(3.0, link_age_s=2.0))
    assert h.node("Land for the link").status == Status.RUNNING
    assert h.drone.commands[-3:] == [("land",)] * 3  # repeated: a lost command is sent again
    assert h.ctx.state.landing_reason.startswith("link lost")


def test_an_operator_stop_descends_and_lands() -> None:
    h = Harness()
    h.climb_to_tracking()
    h.ctx.state.stop_requested = "SIGTERM"
    h.ticks(0.5, flying(3.0, battery=0.05))  # even a critical battery waits behind the operator's landing
    assert h.node("Stop and land").status == Status.RUNNING and h.last("set_velocity")[3] > 0
    assert "failsafe: operator stop (SIGTERM)" in h.events and h.ctx.state.landing_reason == "operator stop (SIGTERM)"


def test_an_operator_stop_before_take_off_never_takes_off() -> None:
    h = Harness()
    h.ctx.state.stop_requested = "SIGINT"
    on_ground = Telemetry(0.0, False, False, 0, 0, 0, 0, 0, 0, 0.0, 0.9, 0.0)
    for _ in range(5):
        h.tick(on_ground)
    assert ("takeoff",) not in h.drone.commands and h.node("Flight over").status == Status.SUCCESS


def test_the_shaft_position_learns_the_velocity_bias_in_sight_and_carries_it_blind() -> None:
    shaft = PoseEstimate(rope_group_xy_m=(0.0, 0.4), fix_within_m=0.32)
    biased = Telemetry(0.0, True, True, 0, 0, 0, 0, 0.1, 0, 1.0, 0.9, 0.0)  # reads 0.1 m/s right, truly still
    for tick in range(30 * 15):  # 15 s holding 25 cm in front of the ropes, in sight
        t_s = tick / 30
        shaft.integrate_telemetry(replace(biased, time_s=t_s))
        shaft.observe_rope(0.25, 0.0, t_s)
    assert shaft.bias_m_s[1] == pytest.approx(0.1, abs=0.01) and shaft.xy_m == pytest.approx([0.0, 0.15], abs=0.01)
    for tick in range(30 * 5):  # 5 s blind, holding still by its own (biased) estimate: it truly drifts left
        shaft.integrate_telemetry(replace(biased, time_s=15 + tick / 30, velocity_right_m_s=0.0))
    assert shaft.xy_m[0] == pytest.approx(-0.5, abs=0.05)


def test_a_battery_sag_lowers_the_charge_but_not_the_measured_drain() -> None:
    drain = DrainEstimator(prior_per_s=1 / 1500)
    for tick in range(30 * 30):
        t_s = tick / 30
        drain.add(t_s, 0.9 - t_s / 1500 - (0.3 if t_s >= 20 else 0.0))
    assert drain.per_s() == pytest.approx(1 / 1500, rel=0.05)


# ------------------------------------------------------------------------------------ perception guard


class ScriptedPlugins:
    """Recognition that answers, raises or blocks as the test says."""

    def __init__(self) -> None:
        self.mode = "answer"
        self.release = threading.Event()
        self.calls = 0
        self.simulated_hang_s = 0.0

    def find_ropes(self, frame, telemetry):
        self.calls += 1
        found = [RopeDetection(160, 156, 164, 0.9, (156, 0, 8, 240))]
        if self.mode == "raise":
            raise ValueError("bad frame")
        if self.mode == "hang":
            self.release.wait(10.0)
        if self.mode == "dicts":
            return [{"center_x_px": 160}]
        if self.mode == "slow":  # longer than the limit on the wall clock, returning by itself
            time.sleep(0.3)
        if self.mode == "simulated hang":
            raise SimulatedHang(self.simulated_hang_s, found)
        return found

    def distance_reading(self, frame, detection, telemetry):
        return as_reading("25 cm" if self.mode == "text distance" else 25.0)  # as the host's pipeline answers


def guarded(timeout_s: float = 0.1, **simulated: object) -> tuple[GuardedPerception, ScriptedPlugins, list[str]]:
    """A guard on a real drone (wall time), or with ``clock`` and ``wall_backstop_s`` as in a simulated flight."""
    mission = Mission.model_validate({"mission": "unit", "building": {"rope_length_m": 3}, "stages": [{"name": "takeoff"}],
                                      "ropes": {"count": 1}, "pipeline": {"recognition": "paper"}})
    plugins, events = ScriptedPlugins(), []
    return GuardedPerception(PerceptionStep(mission, plugins), timeout_s, events.append, **simulated), plugins, events  # type: ignore[arg-type]


def frame(seq: int) -> Frame:
    return Frame(np.zeros((240, 320, 3), np.uint8), seq / 18, seq, CameraIntrinsics.ardrone_front())


def wait_for_the_abandoned_call(perceive: GuardedPerception) -> None:
    """Until the released plugin call has returned on the worker thread (however busy the machine)."""
    deadline = time.monotonic() + 30.0
    while perceive.abandoned_call_running and time.monotonic() < deadline:
        time.sleep(0.01)


def test_a_plugin_that_raises_costs_its_frames_and_is_logged_once_with_a_count() -> None:
    perceive, plugins, events = guarded()
    assert perceive(frame(0), None).rope_in_sight
    plugins.mode = "raise"
    assert not any(perceive(frame(seq), None).rope_in_sight for seq in range(1, 6))
    plugins.mode = "answer"
    assert perceive(frame(6), None).rope_in_sight
    events += perceive.summary_lines()
    assert events == [
        "perception: recognition plugin 'paper' raised ValueError: bad frame on frame 1 (later ones are counted)",
        "perception: recognition plugin 'paper' raised on 5 frames",
    ]


def test_a_plugin_answer_of_the_wrong_type_costs_its_frame_like_an_exception() -> None:
    perceive, plugins, events = guarded()
    plugins.mode = "dicts"
    assert not perceive(frame(0), None).rope_in_sight
    plugins.mode = "text distance"
    assert not perceive(frame(1), None).rope_in_sight
    plugins.mode = "answer"
    assert perceive(frame(2), None).rope_in_sight
    assert events[:2] == [
        "perception: recognition plugin 'paper' raised TypeError: returned dict, not a mission.api.RopeDetection on frame 0 "
        "(later ones are counted)",
        "perception: distance plugin 'default' raised TypeError: returned str, not a Reading, a number or None on frame 1 "
        "(later ones are counted)",
    ]
    assert len(events) == 2


def test_a_plugin_that_hangs_is_cut_off_at_the_limit_and_skipped_until_it_returns() -> None:
    perceive, plugins, events = guarded(timeout_s=0.1)
    plugins.mode = "hang"  # for up to 10 s: returning before that is the cut-off (no tighter wall-clock bound)
    started = time.monotonic()
    assert not perceive(frame(0), None).rope_in_sight
    assert time.monotonic() - started < 5.0 and perceive.busy
    assert not perceive(frame(1), None).rope_in_sight  # still busy: skipped, the plugin not called again
    assert plugins.calls == 1
    plugins.mode = "answer"
    plugins.release.set()
    wait_for_the_abandoned_call(perceive)
    assert perceive(frame(2), None).rope_in_sight
    events += perceive.summary_lines()
    assert events[0].startswith("perception: recognition plugin 'paper' did not answer within 0.1 s on frame 0")
    assert events[-1] == "perception: recognition plugin 'paper' took longer than 0.1 s on 1 frames, 1 frames skipped while it was still busy"


def test_in_a_simulated_flight_a_call_slow_on_the_wall_clock_is_waited_for() -> None:
    """Computing takes no simulated time: a busy machine (a slow call) must not cost a frame."""
    perceive, plugins, events = guarded(timeout_s=0.1, clock=SimClock(), wall_backstop_s=WALL_BACKSTOP_S)
    plugins.mode = "slow"
    assert perceive(frame(0), None).rope_in_sight and perceive(frame(1), None).rope_in_sight
    assert events == [] and perceive.summary_lines() == []


def test_a_simulated_hang_is_given_up_and_its_frames_skipped_until_the_simulated_clock_passes_its_end() -> None:
    clock = SimClock(10.0)
    perceive, plugins, events = guarded(timeout_s=0.1, clock=clock, wall_backstop_s=WALL_BACKSTOP_S)
    plugins.mode, plugins.simulated_hang_s = "simulated hang", 1.0
    assert not perceive(frame(0), None).rope_in_sight and perceive.busy
    plugins.mode = "answer"
    seen = []
    for seq in range(1, 7):  # 0.25 s apart: the hang that began at 10.0 is over at 11.0, frame 4
        clock.advance(0.25)
        seen.append(perceive(frame(seq), None).rope_in_sight)
    assert seen == [False, False, False, True, True, True] and plugins.calls == 4 and not perceive.busy
    events += perceive.summary_lines()
    assert events == [  # word for word what a hang on the wall clock says (above)
        "perception: recognition plugin 'paper' did not answer within 0.1 s on frame 0; frames are skipped until it returns "
        "(later ones are counted)",
        "perception: recognition plugin 'paper' took longer than 0.1 s on 1 frames, 3 frames skipped while it was still busy",
    ]


def test_a_simulated_hang_within_the_limit_answers() -> None:
    perceive, plugins, events = guarded(timeout_s=0.5, clock=SimClock(), wall_backstop_s=WALL_BACKSTOP_S)
    plugins.mode, plugins.simulated_hang_s = "simulated hang", 0.3
    assert perceive(frame(0), None).rope_in_sight and not perceive.busy and events == []


def test_in_a_simulated_flight_a_call_stuck_past_the_wall_backstop_is_given_up() -> None:
    perceive, plugins, events = guarded(timeout_s=0.5, clock=SimClock(), wall_backstop_s=0.1)
    plugins.mode = "hang"
    assert not perceive(frame(0), None).rope_in_sight and perceive.abandoned_call_running
    assert not perceive(frame(1), None).rope_in_sight and plugins.calls == 1
    plugins.mode = "answer"
    plugins.release.set()
    wait_for_the_abandoned_call(perceive)
    assert perceive(frame(2), None).rope_in_sight
    events += perceive.summary_lines()
    assert events[0].startswith("perception: recognition plugin 'paper' did not answer within 0.1 s of wall time on frame 0")
    assert events[-1] == ("perception: recognition plugin 'paper' took longer than 0.1 s of wall time on 1 frames, "
                          "1 frames skipped while it was still busy")
    perceive.close()


def test_ticks_that_overrun_their_period_are_counted() -> None:
    events: list[str] = []
    overruns = TickOverruns(1 / 30, events.append)
    for compute_s in (0.01, 0.05, 0.02, 0.08):
        overruns.add(compute_s)
    assert events == ["tick overran its period: 50 ms > 33 ms (later ones are counted)"]
    assert overruns.summary_lines() == ["ticks that overran the 33 ms period: 2 of 4 (longest 80 ms)"]


# ----------------------------------------------------------------------------------- simulated flights


def short_mission(**overrides: object) -> dict:
    """A 3 m shaft, the paper's pipeline (the stable baseline) fitted to the simulator's torch, and the overrides."""
    raw: dict = {
        "mission": "failsafe", "building": {"rope_length_m": 3}, "stages": STAGES,
        "pipeline": {"recognition": "paper", "distance": "paper", "diameter": "paper", "defects": ["paper"],
                     "options": {"paper": {"distance_a": -5.751, "distance_b": 61.443}}},
        "sim": {"seed": 1},
    }
    for dotted, value in overrides.items():
        *path, last = dotted.split(".")
        section = raw
        for key in path:
            section = section.setdefault(key, {})
        section[last] = value
    return raw


class Watched:
    """A flight in the simulator, watched through the truth channel: the closest it came to a wall or a rope."""

    def __init__(self, tmp_path: Path, raw: dict) -> None:
        loaded = load_mission_text(yaml.safe_dump(raw), Path("failsafe.yaml"), plugin_catalogue(PM))
        self.flight = Flight(loaded.mission, loaded.text, PM, tmp_path / "flight")
        self.closest_m = np.inf
        self.ticks_while_a_call_hung = 0
        self._tick = self.flight.tick
        self.flight.tick = self._watched_tick  # type: ignore[method-assign]

    def _watched_tick(self) -> None:
        self._tick()
        truth = self.flight.drone.truth()
        self.ticks_while_a_call_hung += bool(self.flight.perceive.busy)
        scene, pose = truth.scene, truth.pose
        self.closest_m = min(self.closest_m, scene.shaft_width_m / 2 - abs(pose.x_m), pose.y_m, scene.rope_y_m - pose.y_m)

    def run(self) -> tuple[dict, list[str]]:
        result = self.flight.run()
        return result.report, [event["what"] for event in result.report["events"]]

    def tree_ran(self, name: str) -> bool:
        lines = (self.flight.flight_dir / "tree.jsonl").read_text().splitlines()
        return any(json.loads(line)["statuses"].get(name) == "RUNNING" for line in lines)


def landed_safely(watched: Watched, report: dict) -> bool:
    truth = watched.flight.drone.truth()
    return report["landed"] and truth.mode == "on ground" and truth.hit is None


@pytest.mark.slow
def test_a_second_stop_during_the_inspection_ends_it_at_the_next_frame(tmp_path: Path) -> None:
    """Issue 13: a campaign stopped while a flight of an 85 m shaft was being inspected waited 2 min 12 s for
    the inspection to finish. A stop at once now ends the inspection at the next recorded frame; the flight's
    folder is closed and says so, and no report is written."""
    watched = Watched(tmp_path, short_mission())
    flight = watched.flight
    services = flight.ctx.post_flight
    assert services is not None
    seen: list[int] = []

    def progress_then_stop_twice(done: int, total: int) -> None:
        seen.append(done)
        if done == 40:
            flight.request_stop("SIGINT")
            flight.request_stop("SIGINT")

    flight.ctx.post_flight = replace(services, progress=progress_then_stop_twice)
    result = flight.run()
    events = [what for _t, what in flight.events]
    total = len(flight.recorder.flight_dir.joinpath("detections.jsonl").read_text().splitlines())
    assert seen[-1] == 40 and total > 100
    assert f"inspection stopped after 41 of {total} recorded frames: the flight was stopped (run `ropescout inspect` on this folder)" in events
    assert result.summary.landed and result.summary.outcome == "complete"
    assert (flight.flight_dir / "flight.json").is_file() and not (flight.flight_dir / "report.json").exists()


@pytest.mark.slow
def test_a_battery_sag_turns_the_drone_back_and_it_lands(tmp_path: Path) -> None:
    # 40 % less 30 % leaves 9 % at about 2 m: the Return fires at once and the descent costs 0.4 %
    watched = Watched(tmp_path, short_mission(**{"drone.battery.start_pct": 40,
                                                 "sim.faults": [{"kind": "battery_sag", "at_s": 10, "magnitude": 0.30}]}))
    report, events = watched.run()
    assert "fault: battery sag of 30% of a full charge" in events
    assert any(e.startswith("failsafe: battery low") for e in events) and watched.tree_ran("Return and land")
    assert landed_safely(watched, report) and report["outcome"] == "incomplete"
    assert report["battery_at_landing_pct"] > 8.0  # above the land-now level


@pytest.mark.slow
def test_a_velocity_bias_learned_in_sight_keeps_a_drone_searching_blind_off_the_wall(tmp_path: Path) -> None:
    faults = [{"kind": "velocity_bias", "at_s": 8, "duration_s": 40, "magnitude": 0.15, "direction_deg": 90},
              {"kind": "camera_blackout", "at_s": 14, "duration_s": 10}]
    watched = Watched(tmp_path, short_mission(**{"building.rope_length_m": 5, "sim.faults": faults,
                                                 "safety.rope_lost": {"search_timeout_s": 4, "retries": 1}}))
    report, events = watched.run()
    assert "searching for the rope (17 waypoints around where it was last seen)" in events  # it flew blind, by the pose
    assert watched.flight.ctx.pose.bias_m_s[1] == pytest.approx(0.15, abs=0.05)  # the bias learned before the blackout
    assert landed_safely(watched, report) and watched.closest_m > 0.12  # the drone's frame never touched


@pytest.mark.slow
def test_ropes_alike_found_again_after_a_blind_drift_are_numbered_from_the_rows_ends(tmp_path: Path) -> None:
    # eight ropes 5 cm apart seen five or six at a time; blind, an unlearnable bias carries the drone 8 cm left
    # of where the pose has it: by the pose alone the ropes come back numbered one or two off, rust and all
    faults = [{"kind": "camera_blackout", "at_s": 9, "duration_s": 4},
              {"kind": "velocity_bias", "at_s": 10, "duration_s": 2, "magnitude": 0.04, "direction_deg": 90}]
    rust = {"rope": 5, "kind": "rust", "from_m": 3.6, "to_m": 3.9, "severity": 0.8}
    watched = Watched(tmp_path, short_mission(**{"building.rope_length_m": 5, "ropes.count": 8, "ropes.spacing_mm": 50,
                                                 "sim.faults": faults, "sim.defects": [rust]}))
    report, events = watched.run()
    assert any(e.startswith("numbering the ropes from the row's ends") for e in events)
    found = [(rope["index"], d["kind"]) for rope in report["ropes"] for d in rope["defects"]]
    assert found == [(5, "rust")] and landed_safely(watched, report)


class SpeedWatched(Watched):
    """A watched flight that also keeps the true horizontal speed of every tick from ``from_s`` to ``to_s``."""

    def __init__(self, tmp_path: Path, raw: dict, from_s: float, to_s: float) -> None:
        super().__init__(tmp_path, raw)
        self.window_s = (from_s, to_s)
        self.speeds_m_s: list[float] = []

    def _watched_tick(self) -> None:
        super()._watched_tick()
        truth = self.flight.drone.truth()
        if truth.flight_time_s is not None and self.window_s[0] <= truth.flight_time_s <= self.window_s[1]:
            self.speeds_m_s.append(float(np.hypot(*truth.velocity_m_s[:2])))


@pytest.mark.slow
def test_a_hold_over_a_link_late_by_0_18_s_does_not_swing(tmp_path: Path) -> None:
    """Telemetry 0.18 s late for 8 s from just after take-off: at the hold's full gain the loop kept 4 degrees of
    phase margin, swung at 0.37 m/s RMS and acquired the ropes only once the link was on time again; blind as
    well, a drone swinging so drifted 0.5 m into the wall (randomised demo shaft, seed 148). The gain now falls
    with the link's age."""
    faults = [{"kind": "telemetry_delay", "at_s": 3, "duration_s": 8, "magnitude": 0.18}]
    watched = SpeedWatched(tmp_path, short_mission(**{"sim.faults": faults}), 5.0, 11.0)
    report, events = watched.run()
    rms_m_s = float(np.sqrt(np.mean(np.square(watched.speeds_m_s))))
    assert rms_m_s < 0.1, f"the hold swung at {rms_m_s:.2f} m/s RMS over the late link"
    acquired = next(i for i, event in enumerate(events) if event.startswith("rope acquired"))
    assert acquired < events.index("fault over: telemetry delay")  # while the link was late
    assert report["outcome"] == "complete" and landed_safely(watched, report)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["telemetry_freeze", "command_link_loss"])
def test_a_lost_link_holds_then_lands(tmp_path: Path, kind: str) -> None:
    watched = Watched(tmp_path, short_mission(**{"safety.link.land_after_s": 2.0,
                                                 "sim.faults": [{"kind": kind, "at_s": 10, "duration_s": 4}]}))
    report, events = watched.run()
    stale = next(i for i, e in enumerate(events) if e.startswith("failsafe: link stale"))
    lost = next(i for i, e in enumerate(events) if e.startswith("failsafe: link lost"))
    assert stale < lost and watched.tree_ran("Hold for the link") and watched.tree_ran("Land for the link")
    assert landed_safely(watched, report) and report["landing_reason"].startswith("link lost")


@pytest.mark.slow
def test_a_plugin_that_raises_is_isolated_and_the_flight_completes(tmp_path: Path) -> None:
    watched = Watched(tmp_path, short_mission(**{"sim.faults": [{"kind": "plugin_error", "at_s": 10, "duration_s": 1.5}]}))
    report, events = watched.run()
    assert any(e.startswith("perception: recognition plugin 'paper' raised InjectedPluginError") for e in events)
    assert any(e.startswith("perception: recognition plugin 'paper' raised on ") for e in events)
    assert report["outcome"] == "complete" and landed_safely(watched, report)


@pytest.mark.slow
def test_a_plugin_that_hangs_costs_the_frames_of_its_hang_and_the_flight_completes(tmp_path: Path) -> None:
    """An injected hang of 1 s per call past a 0.1 s limit, in simulated time: the frame is given up, the ticks go on
    and the frames of the next second are skipped (on any machine, however busy), then the plugin answers again."""
    faults = [{"kind": "plugin_hang", "at_s": 10, "duration_s": 0.5, "magnitude": 1.0}]
    watched = Watched(tmp_path, short_mission(**{"safety.perception_timeout_s": 0.1, "sim.faults": faults}))
    report, events = watched.run()
    assert watched.ticks_while_a_call_hung >= 29  # 1 s of 30 Hz ticks went on with the call not over
    perception = [e for e in events if e.startswith("perception:")]
    assert perception[0].startswith("perception: recognition plugin 'paper' did not answer within 0.1 s on frame ")
    assert perception[-1] == ("perception: recognition plugin 'paper' took longer than 0.1 s on 1 frames, "
                              "18 frames skipped while it was still busy")  # 1 s of an 18 fps camera
    assert report["outcome"] == "complete" and landed_safely(watched, report)


@pytest.mark.slow
def test_a_camera_blackout_mid_climb_is_searched_out_and_the_mission_completes(tmp_path: Path) -> None:
    watched = Watched(tmp_path, short_mission(**{"sim.faults": [{"kind": "camera_blackout", "at_s": 9, "duration_s": 5}]}))
    report, events = watched.run()
    assert events.index("fault: camera blackout for 5.0 s") < events.index("rope found again")
    assert watched.tree_ran("Search by rope map (Track up)")
    assert report["outcome"] == "complete" and landed_safely(watched, report)


@pytest.mark.slow
def test_sigterm_during_a_flight_lands_writes_the_report_and_exits_3(tmp_path: Path) -> None:
    mission = tmp_path / "long.yaml"
    mission.write_text(yaml.safe_dump(short_mission(**{"building.rope_length_m": 30})))
    out = tmp_path / "out"
    process = subprocess.Popen([sys.executable, "-m", "mission", "run", str(mission), "--out", str(out), "--quiet"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not any("rope acquired" in p.read_text() for p in out.glob("*/events.jsonl")):
            assert process.poll() is None, process.communicate()
            time.sleep(0.05)
        process.send_signal(signal.SIGTERM)
        stdout, stderr = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 3, stderr
    (flight_dir,) = out.iterdir()
    report = json.loads((flight_dir / "report.json").read_text())
    assert report["landed"] and report["outcome"] == "incomplete" and report["landing_reason"] == "operator stop (SIGTERM)"
    assert "failsafe: operator stop (SIGTERM)" in [e["what"] for e in report["events"]]
    assert (flight_dir / "flight.json").is_file() and "operator stop (SIGTERM)" in stdout


@pytest.mark.slow
def test_a_second_stop_ends_the_flight_at_once_and_still_closes_the_folder(tmp_path: Path) -> None:
    watched = Watched(tmp_path, short_mission())
    flight, tick = watched.flight, watched.flight.tick

    def tick_then_stop_twice() -> None:
        tick()
        if flight.ctx.flight_time_s() > 9.0 and len(flight.signals) < 2:
            flight.request_stop("SIGINT")

    flight.tick = tick_then_stop_twice  # type: ignore[method-assign]
    result = flight.run()
    events = [what for _t, what in flight.events]
    assert result.exit_code == 4 and not result.summary.landed  # still in the air when the loop stopped
    assert events.index("failsafe: operator stop (SIGINT)") < next(i for i, e in enumerate(events) if e.startswith("operator stop, again"))
    assert (flight.flight_dir / "flight.json").is_file() and not (flight.flight_dir / "report.json").exists()
    assert flight.drone.truth().mode == "landing"  # the last landing command was heard
