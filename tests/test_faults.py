"""The faults a mission injects: the schema, the schedule and its events, and each fault's honest effect on the
simulated drone (seen through telemetry and frames; the truth channel only checks what really happened)."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import get_args

import numpy as np
import pluggy
import pytest
import yaml
from pydantic import ValidationError

from mission import PROJECT, hookimpl
from mission.clock import SimClock
from mission.host import hookspecs
from mission.load.mission_file import Mission, Safety
from mission.sim.settings import FaultKind
from mission.sim import SimDrone
from mission.sim.drone import LINK_LOSS_LAND_S
from mission.flight.perception import SimulatedHang
from mission.sim.faults import FaultLog, FaultSchedule, FaultWindow, InjectedPluginError, PluginFaults
from mission.types import CameraIntrinsics, Frame
from mission.sim.settings import SimSettings

TICK_S = 1 / 30
SAFETY_PAGE = Path(__file__).resolve().parent.parent / "docs" / "safety.md"


def mission_with(faults: list[dict], **sim: object) -> Mission:
    """A mission with these faults, its ``sim`` section checked by the simulator's settings as the loader checks it."""
    mission = Mission.model_validate({
        "mission": "faults",
        "building": {"rope_length_m": 3},
        "stages": [{"name": "takeoff"}],
        "sim": {"turbulence": {"gust_m_s2": 0.0}, "faults": faults, **sim},
    })
    SimSettings.of(mission)
    return mission


def airborne(mission: Mission, seed: int = 0) -> tuple[SimDrone, SimClock]:
    """A drone that took off at flight time 0 and hovers at 1 m after 4 s."""
    clock = SimClock()
    drone = SimDrone(mission, clock, seed)
    drone.takeoff()
    fly(drone, clock, 4.0)
    return drone, clock


def fly(drone: SimDrone, clock: SimClock, seconds: float, command: tuple[float, float, float, float] = (0, 0, 0, 0)) -> None:
    for _ in range(round(seconds / TICK_S)):
        drone.set_velocity(*command)
        clock.advance(TICK_S)
        drone.telemetry()


# ------------------------------------------------------------------------------------------------ schema


@pytest.mark.parametrize(
    ("fault", "message"),
    [
        ({"kind": "camera_blackout", "duration_s": 1}, "give either at_s or rate_per_min"),
        ({"kind": "camera_blackout", "at_s": 1, "rate_per_min": 1, "duration_s": 1}, "give either at_s or rate_per_min"),
        ({"kind": "frame_drop", "at_s": 1}, "frame_drop needs duration_s"),
        ({"kind": "battery_sag", "at_s": 1, "duration_s": 2, "magnitude": 0.1}, "takes no duration_s"),
        ({"kind": "gust", "at_s": 1, "duration_s": 2}, r"gust needs a magnitude \(m/s\^2\)"),
        ({"kind": "torch_failure", "at_s": 1, "duration_s": 2, "magnitude": 3}, "torch_failure takes no magnitude"),
        ({"kind": "battery_sag", "at_s": 1, "magnitude": 1.5}, "at most 1 fraction of a full charge"),
        ({"kind": "plugin_error", "at_s": 1, "duration_s": 2, "direction_deg": 90}, "takes no direction_deg"),
        ({"kind": "lightning", "at_s": 1, "duration_s": 2}, "Input should be"),
    ],
)
def test_the_schema_says_what_a_fault_lacks_or_has_too_much_of(fault: dict, message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        mission_with([fault])


def documented_sections() -> dict[str, dict]:
    """The YAML blocks of docs/safety.md marked ``<!-- mission-section: NAME -->``, by name."""
    found = re.findall(r"<!-- mission-section: (\w+) -->\n```yaml\n(.*?)```", SAFETY_PAGE.read_text(), re.S)
    return {name: yaml.safe_load(body)[name] for name, body in found}


def test_the_safety_page_shows_the_defaults_and_an_example_that_loads() -> None:
    sections = documented_sections()
    assert Safety.model_validate(sections["safety"]) == Safety()
    example = mission_with(sections["sim"]["faults"])
    assert {fault.kind for fault in SimSettings.of(example).faults} == set(get_args(FaultKind))  # every kind is shown


def test_random_onsets_follow_the_seed_and_the_rate() -> None:
    mission = mission_with([{"kind": "frame_drop", "rate_per_min": 2, "duration_s": 0.5}])
    first, again, other = (FaultSchedule.from_mission(mission, SimSettings.of(mission).faults, seed) for seed in (4, 4, 5))
    assert first.windows == again.windows and first.windows != other.windows
    horizon_min = (25 * 60 + 300) / 60
    assert len(first.windows) == pytest.approx(2 * horizon_min, rel=0.3)
    assert all(w.end_s - w.start_s == pytest.approx(0.5) for w in first.windows)


def test_each_fault_starts_and_ends_in_the_events() -> None:
    schedule = FaultSchedule([
        FaultWindow("camera_blackout", 5.0, 10.0),
        FaultWindow("battery_sag", 7.0, 7.0, magnitude=0.2),
    ])
    log = FaultLog(schedule)
    assert log.events_until(4.9) == []
    assert log.events_until(5.0) == ["fault: camera blackout for 5.0 s"]
    assert log.events_until(12.0) == ["fault: battery sag of 20% of a full charge", "fault over: camera blackout"]
    assert log.events_until(20.0) == []


# ------------------------------------------------------------------------------------- simulated drone


def test_telemetry_freeze_stops_the_telemetry_and_its_link_age_grows() -> None:
    drone, clock = airborne(mission_with([{"kind": "telemetry_freeze", "at_s": 5, "duration_s": 2}]))
    fly(drone, clock, 1.5)
    frozen = drone.telemetry()
    fly(drone, clock, 1.0)
    later = drone.telemetry()
    assert later.time_s == frozen.time_s and later.link_age_s == pytest.approx(1.5, abs=0.05)
    fly(drone, clock, 1.0)
    assert drone.telemetry().link_age_s < 0.05


def test_telemetry_delay_brings_old_snapshots_with_their_age() -> None:
    drone, clock = airborne(mission_with([{"kind": "telemetry_delay", "at_s": 5, "duration_s": 3, "magnitude": 0.8}]))
    fly(drone, clock, 2.0)
    delayed = drone.telemetry()
    assert delayed.link_age_s == pytest.approx(0.8, abs=0.03) and delayed.time_s == pytest.approx(clock.now() - 0.8, abs=0.03)


def test_a_lost_command_link_drops_setpoints_reports_the_silence_and_the_drone_lands_itself() -> None:
    drone, clock = airborne(mission_with([{"kind": "command_link_loss", "at_s": 5, "duration_s": 30}]))
    fly(drone, clock, 1.5)
    x_m = drone.truth().pose.x_m
    fly(drone, clock, 2.0, command=(0.0, 0.4, 0.0, 0.0))
    assert drone.truth().pose.x_m == pytest.approx(x_m, abs=0.05)  # not heard: the watchdog holds
    assert drone.telemetry().link_age_s == pytest.approx(2.5, abs=0.05)
    fly(drone, clock, LINK_LOSS_LAND_S + 2.0)
    assert drone.truth().mode == "on ground" and not drone.truth().crashed


def test_a_gust_pushes_the_drone_and_the_telemetry_sees_it() -> None:
    drone, clock = airborne(mission_with([{"kind": "gust", "at_s": 5, "duration_s": 1.5, "magnitude": 3.0, "direction_deg": 90}]))
    fly(drone, clock, 1.0)
    x_m = drone.truth().pose.x_m
    fly(drone, clock, 1.0)
    assert drone.truth().pose.x_m - x_m > 0.1
    assert drone.telemetry().velocity_right_m_s > 0.1


def test_a_velocity_bias_drifts_the_drone_where_its_telemetry_cannot_see() -> None:
    drone, clock = airborne(mission_with([{"kind": "velocity_bias", "at_s": 5, "duration_s": 10, "magnitude": 0.2,
                                           "direction_deg": 90}]))
    fly(drone, clock, 2.0)
    x_m = drone.truth().pose.x_m
    fly(drone, clock, 2.0)
    assert drone.truth().pose.x_m - x_m == pytest.approx(-0.4, abs=0.08)  # the autopilot thinks it drifts right
    assert abs(drone.telemetry().velocity_right_m_s) < 0.05


def test_a_battery_sag_drops_the_charge_at_its_onset() -> None:
    drone, clock = airborne(mission_with([{"kind": "battery_sag", "at_s": 5, "magnitude": 0.3}]))
    before = drone.telemetry().battery_fraction
    fly(drone, clock, 1.5)
    assert before - drone.telemetry().battery_fraction == pytest.approx(0.3, abs=0.005)


def test_a_torch_failure_leaves_the_frame_lit_by_the_ambient_light_only() -> None:
    mission = mission_with([{"kind": "torch_failure", "at_s": 5, "duration_s": 2}], lighting={"ambient": 0.2}, camera_noise=0.0)
    drone, clock = airborne(mission)
    lit = drone.frame().image.astype(float)
    fly(drone, clock, 1.5)
    dark = drone.frame().image.astype(float)
    profile = dark.mean(axis=(0, 2))
    assert dark.max() < 0.6 * lit.max()
    assert profile.max() - np.median(profile) > 10  # the ropes still show, by the ambient light
    assert "torch_failure" in drone.truth().active_faults


# ----------------------------------------------------------------------------------------- plugin faults


class Recognition:
    """A recognition plugin that always finds one rope."""

    @hookimpl
    def ropescout_recognise_ropes(self, frame: Frame) -> list[str]:
        return ["rope"]


def recognition_under(faults: PluginFaults) -> pluggy.PluginManager:
    """A plugin manager with the recognition plugin and the faults wrapped around it, as in a simulated flight."""
    pm = pluggy.PluginManager(PROJECT)
    pm.add_hookspecs(hookspecs)
    pm.register(Recognition(), name="recognition")
    pm.register(faults, name="sim: flight plugin 0")
    return pm


def recognise(pm: pluggy.PluginManager, time_s: float) -> list:
    return pm.hook.ropescout_recognise_ropes(frame=frame_at(time_s), telemetry=None, ropes=None, options=None)


def frame_at(time_s: float) -> Frame:
    return Frame(np.zeros((4, 4, 3), np.uint8), time_s, 0, CameraIntrinsics.ardrone_front())


def test_plugin_faults_raise_or_hang_recognition_only_in_their_windows() -> None:
    schedule = FaultSchedule([FaultWindow("plugin_error", 2.0, 3.0), FaultWindow("plugin_hang", 5.0, 6.0, magnitude=30.0)])
    faults = PluginFaults(schedule, takeoff_time_s=lambda: 10.0)
    pm = recognition_under(faults)
    assert recognise(pm, 11.0) == ["rope"]
    with pytest.raises(InjectedPluginError):
        recognise(pm, 12.5)
    with pytest.raises(SimulatedHang) as hang:  # 30 s of simulated time, said at once, with the plugin's answer
        recognise(pm, 15.5)
    assert (hang.value.hang_s, hang.value.answer) == (30.0, ["rope"])
    assert recognise(pm, 16.0) == ["rope"]  # the window is over


def test_plugin_faults_wait_for_the_take_off() -> None:
    faults = PluginFaults(FaultSchedule([FaultWindow("plugin_error", 0.0, math.inf)]), takeoff_time_s=lambda: None)
    assert recognise(recognition_under(faults), 1.0) == ["rope"]
