"""The "mavlink" backend against a loopback vehicle written with pymavlink (tests/peers/mavlink_vehicle.py).

Shown here: missions flown by the real executive through the backend (take-off, a setpoint stream that
never lapses, the ground-station heartbeat, a land command on low battery; a link cut mid-flight that ends
in the vehicle holding, then landing, while the executive keeps ticking), and the adapter's own duties:
the setpoint watchdog, honest link age, PX4's OFFBOARD order, arming refusals, connection errors.

These run beside other work on shared machines, so they assert order and content, causal bounds (nothing
arrives before it was sent) and hang bounds, never a rate. The figures users rely on are measured against
ArduPilot itself in tests/test_sitl.py (slow): the 20 Hz setpoint stream in
test_demo_mission_against_a_just_started_arducopter_completes_finds_its_defects_and_streams_clean_setpoints,
a takeover noticed within a second in test_a_switch_to_land_from_a_second_ground_station_is_noticed_within_a_second_and_reported.
"""

from __future__ import annotations

import contextlib
import json
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Callable

import cv2
import numpy as np
import pytest
import yaml

pytest.importorskip("pymavlink")

from pymavlink import mavutil  # noqa: E402

from mission.clock import WallClock  # noqa: E402
from mission.drone import Drone  # noqa: E402
from mission.flight.executive import Flight, FlightResult  # noqa: E402
from mission.record.jsonio import read_jsonl  # noqa: E402
from mission.load.mission_file import Mission  # noqa: E402
from mission.types import Takeover  # noqa: E402
from mission.host.manager import camera_sources, drone_backends, load_plugins  # noqa: E402
from peers.mavlink_vehicle import LoopbackVehicle  # noqa: E402
from peers.polling import assert_watchdog_held, poll_through_cut, wait_for_hold, wait_until  # noqa: E402
from peers.ports import free_udp_port  # noqa: E402
from plugins.mavlink.drone import MavlinkDrone  # noqa: E402
from plugins.mavlink.protocol import (  # noqa: E402
    MAV_CMD_DO_SET_MODE,
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_SET_MESSAGE_INTERVAL,
)

SET_POSITION_TARGET_LOCAL_NED = "SET_POSITION_TARGET_LOCAL_NED"
PM = load_plugins()



def stage(name: str, **params: Any) -> dict[str, Any]:
    """One entry of a mission's ``stages``."""
    return {"name": name, "params": params}


def mission_dict(port: int, uri_options: str = "", drone: dict[str, Any] | None = None,
                 stages: list[Any] | None = None, **sections: Any) -> dict[str, Any]:
    """A mission flying the "mavlink" backend on the loopback vehicle at ``port``."""
    return {
        "mission": "mavlink loopback",
        "building": {"rope_length_m": 5},
        "drone": {"backend": "mavlink", "uri": f"udpin:127.0.0.1:{port};heartbeat_timeout_s=3{uri_options}",
                  "max_climb_m_s": 1.0, "max_descent_m_s": 1.0, **(drone or {})},
        "stages": stages or [stage("takeoff", height_m=1.0)],
        **sections,
    }


@contextlib.contextmanager
def connected(
    uri_options: str = "", drone: dict[str, Any] | None = None, **vehicle: Any,
) -> Iterator[tuple[LoopbackVehicle, MavlinkDrone]]:
    """A loopback vehicle and a MavlinkDrone connected to it; both closed afterwards."""
    port = free_udp_port()
    peer = LoopbackVehicle(port, **vehicle).start()
    adapter = MavlinkDrone(Mission.model_validate(mission_dict(port, uri_options, drone)), WallClock(), camera_sources(PM))
    try:
        adapter.connect()
        yield peer, adapter
    finally:
        adapter.close()
        peer.close()


def fly(raw: dict[str, Any], tmp_path: Path, during: Callable[[], None] | None = None) -> FlightResult:
    """Fly ``raw`` with the real executive (``during`` runs on a helper thread meanwhile)."""
    helper = threading.Thread(target=during, name="test-helper", daemon=True) if during else None
    if helper:
        helper.start()
    result = Flight(Mission.model_validate(raw), yaml.safe_dump(raw), load_plugins(), tmp_path / "flight").run()
    if helper:
        helper.join(10.0)
    return result


def event_time_s(peer: LoopbackVehicle, prefix: str) -> float:
    """When the vehicle first logged an event starting with ``prefix``."""
    return next(t for t, what in peer.record.events if what.startswith(prefix))


# ---------------------------------------------------------------------------------------------- missions


def test_mission_through_mavlink_takes_off_streams_setpoints_keeps_heartbeat_and_lands_on_low_battery(tmp_path: Path) -> None:
    port = free_udp_port()
    peer = LoopbackVehicle(port, battery_pct=15.5, drain_pct_per_s=3.0).start()
    stages = [stage("takeoff", height_m=1.0), stage("acquire_rope", timeout_s=30), stage("land"), stage("inspect")]
    raw = mission_dict(port, stages=stages, safety={"trigger_hold_s": 0.2})
    started_s = time.monotonic()
    try:
        result = fly(raw, tmp_path)
    finally:
        peer.close()
    flight_s = time.monotonic() - started_s

    summary = result.summary
    assert summary.landed and summary.outcome == "incomplete"
    assert summary.landing_reason.startswith("battery"), summary.landing_reason
    assert summary.max_height_m > 0.9
    assert json.loads((result.flight_dir / "report.json").read_text())["landed"] is True

    events = [e for e in peer.events() if not e.startswith(("EKF ready", "arming refused"))]
    assert events[:3] == ["mode GUIDED", "armed", "take-off to 1 m"]
    assert "landing (land command)" in events and events[-1] == "landed and disarmed"
    assert any(command == MAV_CMD_NAV_LAND for _t, command, _params in peer.record.commands)

    # ArduPilot's own take-off climb is left undisturbed; from its end to the landing the stream runs, never
    # lapsing long enough for the vehicle's setpoint timeout to hold it (its rate: tests/test_sitl.py)
    takeoff_s, landing_s = event_time_s(peer, "take-off to"), event_time_s(peer, "landing")
    assert not [s for s in peer.record.setpoints if s.time_s <= takeoff_s]
    flown = [s for s in peer.record.setpoints if takeoff_s < s.time_s <= landing_s]
    assert len(flown) > 20
    assert "setpoints stopped: holding" not in events
    assert {(s.frame, s.type_mask) for s in flown} == {(9, 1479)}  # ArduPilot: BODY_OFFSET_NED, velocity + yaw rate
    # the ground-station heartbeat kept the vehicle's failsafe quiet, at 1 Hz and not with every setpoint:
    # sent at most once a GCS_HEARTBEAT_PERIOD_S (less 5 %) within the flight (a bound no delay can break)
    beats = peer.record.gcs_heartbeats
    assert "ground station lost: holding" not in events
    assert 3 <= len(beats) <= flight_s / 0.95 + 1, (len(beats), flight_s)


def test_link_cut_mid_flight_ends_in_hold_then_land_not_a_hang(tmp_path: Path) -> None:
    port = free_udp_port()
    peer = LoopbackVehicle(port, gcs_loss_s=1.2, failsafe_hold_s=0.3, land_m_s=2.0).start()  # GCS heartbeats come at 1 Hz
    stages = [stage("takeoff", height_m=1.0, timeout_s=5), stage("acquire_rope"), stage("land"), stage("inspect")]
    raw = mission_dict(port, stages=stages, safety={"link": {"hold_after_s": 0.5, "land_after_s": 1.0}})
    cut_s: list[float] = []

    def cut_when_airborne() -> None:
        if wait_until(lambda: len(peer.record.setpoints) > 5, 30.0):  # setpoints: the take-off is over
            cut_s.append(time.monotonic())
            peer.cut_link(2.0)

    started_s = time.monotonic()
    try:
        result = fly(raw, tmp_path, during=cut_when_airborne)
    finally:
        peer.close()
    took_s = time.monotonic() - started_s

    summary = result.summary
    assert summary.landed and summary.landing_reason.startswith("link lost"), summary
    assert cut_s and took_s < 60.0  # ended, not hung (a hang bound: a busy machine slows it, never this much)
    # the executive held (zero setpoints through the adapter) once the link was stale, and held on to the
    # end of the cut, then asked to land
    dropped = peer.record.dropped_setpoints
    assert len(dropped) >= 5  # the adapter kept streaming through the cut (20 Hz on a quiet machine)
    zero = [(s.vx, s.vy, s.vz) == (0, 0, 0) for s in dropped]
    hold_from = len(zero) - zero[::-1].index(False) if False in zero else 0
    assert zero[-1] and len(zero) - hold_from >= len(zero) / 3  # held from 0.5 s into the 2 s cut (the executive's clock)
    assert peer.record.dropped["COMMAND_LONG"] >= 1  # the land command, re-sent until it gets through
    assert peer.record.dropped["HEARTBEAT"] >= 1
    # the vehicle, not hearing the ground station, held and landed by its own failsafe
    events = peer.events()
    cut = events.index("link cut for 2 s")
    assert events[cut + 1:cut + 4] == ["ground station lost: holding", "landing (ground station lost)", "landed and disarmed"]
    # the executive kept ticking, and saw the link age grow and fall back
    ticks = read_jsonl(result.flight_dir / "telemetry.jsonl")
    link_ages = [tick["link_age_s"] for tick in ticks]
    assert max(link_ages) >= 1.0 and link_ages[-1] < 0.5  # up to land_after_s (what the landing reason says), and back
    assert sum(1 for age in link_ages if age >= 0.5) >= 3  # ticks while the link was stale, not one frozen tick


def report_events(result: FlightResult) -> list[str]:
    """The report's events, less the executive's note of a tick that overran (a busy machine's, not the flight's)."""
    return [event["what"] for event in result.report["events"] if not event["what"].startswith("tick overran")]


def test_a_take_off_the_vehicle_refuses_for_good_ends_grounded_at_once_in_its_words(tmp_path: Path) -> None:
    port = free_udp_port()
    peer = LoopbackVehicle(port, deny_arming="PreArm: Compass not calibrated").start()
    raw = mission_dict(port, stages=[stage("takeoff", height_m=1.0, timeout_s=20), stage("acquire_rope"), stage("land"), stage("inspect")])
    try:
        result = fly(raw, tmp_path)
    finally:
        peer.close()
    summary = result.summary
    assert (summary.outcome, result.exit_code, summary.landed) == ("grounded", 5, True)
    reason = "take-off failed: arming refused by the vehicle (failed): PreArm: Compass not calibrated"
    assert summary.landing_reason == f"Take off: refused by the drone: {reason}"
    assert result.report["landing_reason"] == summary.landing_reason
    assert json.loads((result.flight_dir / "flight.json").read_text())["outcome"] == "grounded"
    events = report_events(result)
    assert "vehicle: PreArm: Compass not calibrated" in events and reason in events
    refused_t_s = next(event["t_s"] for event in result.report["events"] if event["what"] == reason)
    assert refused_t_s < 20.0  # on the flight's own clock: at the refusal, not the take-off stage's 20 s timeout


def test_a_vehicle_that_never_gets_ready_ends_grounded_when_the_take_off_stage_gives_up(tmp_path: Path) -> None:
    port = free_udp_port()
    peer = LoopbackVehicle(port, ekf_ready_s=1000.0).start()
    raw = mission_dict(port, stages=[stage("takeoff", height_m=1.0, timeout_s=5), stage("land"), stage("inspect")])
    try:
        result = fly(raw, tmp_path)
    finally:
        peer.close()
    summary = result.summary
    assert (summary.outcome, result.exit_code) == ("grounded", 5)
    assert summary.landing_reason == ("Take off: not airborne within 5 s; the drone says it is not ready: "
                                      "Arm: Need Position Estimate")
    refusals = [e for e in peer.events() if e == "arming refused: Arm: Need Position Estimate"]
    assert len(refusals) >= 2  # asked again while the stage waited (every 2 s)
    assert peer.record.setpoints == []
    assert "arming refused by the vehicle, not ready yet (retrying every 2 s): Arm: Need Position Estimate" in report_events(result)


def test_a_pilot_takeover_pauses_the_mission_hands_off_and_a_landing_mode_lands_it_as_reported(tmp_path: Path) -> None:
    port, second_port = free_udp_port(), free_udp_port()
    peer = LoopbackVehicle(port, second_link_port=second_port).start()
    stages = [stage("takeoff", height_m=1.0), stage("acquire_rope", timeout_s=60), stage("land"), stage("inspect")]
    raw = mission_dict(port, stages=stages)
    switched: list[str] = []
    handed_off_s: list[float] = []

    def executive_said(words: str) -> bool:
        """The executive's own event log, written as it flies."""
        return any(words in line for log in tmp_path.rglob("events.jsonl") for line in log.read_text().splitlines())

    def pilot() -> None:
        """Take the vehicle, give it back once the executive has let go, land it once the mission flies again:
        each step waits (a hang bound) for what the executive did, not for a time."""
        link = mavutil.mavlink_connection(f"udpout:127.0.0.1:{second_port}", source_system=254, source_component=190)
        try:
            if not wait_until(lambda: peer.body.height_m > 0.9 and len(peer.record.setpoints) > 10, 30.0):
                return
            link.mav.command_long_send(1, 1, MAV_CMD_DO_SET_MODE, 0, 1, 5, 0, 0, 0, 0, 0)  # LOITER
            if not wait_until(lambda: executive_said("took control: LOITER"), 20.0):
                return
            handed_off_s.append(time.monotonic())
            link.mav.command_long_send(1, 1, MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0)  # GUIDED
            if not wait_until(lambda: executive_said("ropescout has control again") and setpoints_after("mode GUIDED") > 10, 20.0):
                return
            link.mav.command_long_send(1, 1, MAV_CMD_DO_SET_MODE, 0, 1, 9, 0, 0, 0, 0, 0)  # LAND
            switched.append("LAND")
        finally:
            link.close()

    def setpoints_after(event: str) -> int:
        return sum(1 for s in list(peer.record.setpoints) if s.time_s > event_time_s(peer, event))

    try:
        result = fly(raw, tmp_path, during=pilot)
    finally:
        peer.close()
    assert switched == ["LAND"], "the pilot never got to land it"
    summary = result.summary
    assert (summary.outcome, result.exit_code, summary.landed) == ("incomplete", 3, True)
    assert summary.landing_reason == ("the vehicle took control: LAND, not asked by ropescout "
                                      "(the vehicle gave no reason: a pilot or another ground station)")
    events = report_events(result)
    loiter = events.index("failsafe: the vehicle took control: LOITER, not asked by ropescout (the vehicle gave no "
                          "reason: a pilot or another ground station); hands off")
    assert events[loiter + 1] == "the vehicle is back in GUIDED: ropescout has control again"
    assert events[loiter + 2].startswith("failsafe over: the vehicle taken over, after ")
    assert events[loiter + 2].endswith(" s; the mission resumes")
    # hands off while taken: nothing the vehicle got from once the executive said so until it was given back
    # (the adapter had stopped before: at the mode it saw, half a second before the executive is told)
    setpoints = [s.time_s for s in peer.record.setpoints]
    assert not [t for t in setpoints if handed_off_s[0] < t < event_time_s(peer, "mode GUIDED")]
    assert not [t for t in setpoints if t > event_time_s(peer, "landed and disarmed")]
    assert peer.events()[-1] == "landed and disarmed"


# ---------------------------------------------------------------------------------------- the adapter


def test_watchdog_holds_a_cut_link_never_blocks_and_emergency_stop_disarms(tmp_path: Path) -> None:
    video = tmp_path / "camera.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 18, (160, 120))
    for i in range(30):
        writer.write(np.full((120, 160, 3), (i * 8) % 256, np.uint8))
    writer.release()
    with connected(f";camera={video}") as (peer, drone):
        assert isinstance(drone, Drone)
        drone.takeoff()
        assert wait_until(lambda: drone.telemetry().height_m > 0.9 and len(peer.record.setpoints) > 3, 20.0)
        set_s = time.monotonic()
        drone.set_velocity(0.3, 0.0, 0.0, 0.0)  # then the executive goes quiet

        def received() -> list[tuple[float, tuple[float, ...]]]:
            return [(s.time_s, tuple(round(v, 3) for v in (s.vx, s.vy, s.vz, s.yaw_rate)))
                    for s in list(peer.record.setpoints) if s.time_s > set_s]

        assert wait_for_hold(received, (0.3, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))
        assert_watchdog_held(received(), set_s, (0.3, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))

        cut = poll_through_cut(drone, peer, 1.2)
        cut.assert_link_age_honest_and_calls_unblocked()
        assert peer.record.dropped[SET_POSITION_TARGET_LOCAL_NED] >= 5  # the stream went on (24 on a quiet machine)
        assert wait_until(lambda: drone.telemetry().link_age_s < 0.2, 10.0)
        frame = drone.frame()
        assert frame is not None and frame.image.shape == (240, 320, 3) and frame.seq > 0

        drone.emergency_stop()
        assert wait_until(lambda: "force disarmed" in peer.events(), 5.0)


def test_px4_streams_setpoints_before_offboard_then_climbs_with_velocity() -> None:
    with connected(";takeoff_m=0.5", autopilot="px4") as (peer, drone):
        assert drone.autopilot is not None and drone.autopilot.name == "PX4"
        drone.takeoff()
        assert wait_until(lambda: drone.telemetry().height_m > 0.45, 20.0), drone.takeoff_refusal
        events = peer.events()
        assert events[:2] == ["armed", "mode OFFBOARD"]
        offboard_s = event_time_s(peer, "mode OFFBOARD")
        before = [s.time_s for s in peer.record.setpoints if s.time_s < offboard_s]
        assert len(before) >= 5  # a stream, as PX4 wants before it takes OFFBOARD (its rate: PX4 checks > 2 Hz)
        assert {(s.frame, s.type_mask) for s in peer.record.setpoints} == {(8, 1479)}  # PX4: BODY_NED
        assert not any(command == MAV_CMD_NAV_TAKEOFF for _t, command, _p in peer.record.commands)
        climbing = [s for s in peer.record.setpoints if s.time_s > offboard_s]
        assert min(s.vz for s in climbing) == pytest.approx(-1.0)  # the mission's climb limit, down is positive


def test_denied_arming_refuses_takeoff_at_once_with_the_vehicles_reason() -> None:
    with connected(deny_arming="PreArm: Compass not calibrated") as (peer, drone):
        drone.takeoff()
        assert wait_until(lambda: drone.takeoff_refusal is not None, 10.0)
        assert drone.takeoff_refusal == ("take-off failed: arming refused by the vehicle (failed): "
                                         "PreArm: Compass not calibrated")
        time.sleep(2.5)  # a retry would have come 2 s after the refusal: none comes
        assert drone.messages()[-2:] == ["vehicle: PreArm: Compass not calibrated", drone.takeoff_refusal]
        assert peer.events().count("arming refused: PreArm: Compass not calibrated") == 1
        assert not drone.telemetry().flying
        assert not any(command == MAV_CMD_NAV_TAKEOFF for _t, command, _p in peer.record.commands)


def test_arming_refused_while_the_ekf_starts_is_retried_until_the_vehicle_is_ready() -> None:
    with connected(ekf_ready_s=3.0) as (peer, drone):
        drone.takeoff()
        assert wait_until(lambda: drone.telemetry().height_m > 0.9, 10.0), drone.takeoff_refusal
        events = peer.events()
        refusals = [e for e in events if e.startswith("arming refused")]
        assert refusals and set(refusals) == {"arming refused: Arm: Need Position Estimate"}
        assert events.index("EKF ready") < events.index("armed") < events.index("take-off to 1 m")
        messages = drone.messages()
        assert messages[:2] == [
            "vehicle: Arm: Need Position Estimate",
            "arming refused by the vehicle, not ready yet (retrying every 2 s): Arm: Need Position Estimate",
        ]  # said once, however often it was refused
        assert messages[2].startswith("arming accepted after ") and messages[2].endswith(" s of waiting for the vehicle")
        assert drone.takeoff_refusal is None


def test_streams_are_asked_for_at_the_first_heartbeat_of_a_vehicle_silent_until_asked() -> None:
    with connected() as (peer, drone):  # the peer's ArduPilot default: heartbeats only, until asked
        asked = [(t, int(p[0]), p[1]) for t, command, p in peer.record.commands if command == MAV_CMD_SET_MESSAGE_INTERVAL]
        first_asked_s = asked[0][0]
        beats_s = peer.record.heartbeats_sent
        assert beats_s[0] < first_asked_s  # asked once it was heard, and ...
        assert drone.telemetry().battery_fraction == pytest.approx(1.0)  # ... connect() returned with the streams on
        intervals_us = {message_id: interval_us for _t, message_id, interval_us in asked}
        assert intervals_us[32] == pytest.approx(5e4) and intervals_us[30] == pytest.approx(5e4)  # position, attitude 20 Hz
        assert intervals_us[1] == pytest.approx(5e5) and intervals_us[0] == pytest.approx(2.5e5)  # SYS_STATUS, HEARTBEAT


def test_no_setpoint_reaches_ardupilot_before_its_takeoff_or_after_its_landing() -> None:
    with connected(ekf_ready_s=0.0) as (peer, drone):
        drone.set_velocity(0.2, 0.0, 0.0, 0.0)  # an executive that sends before take-off: kept, not sent
        time.sleep(0.5)
        assert peer.record.setpoints == []
        drone.takeoff()
        assert wait_until(lambda: len(peer.record.setpoints) > 10, 20.0)
        # nothing during GUIDED, arming, NAV_TAKEOFF nor the climb: the first setpoint was sent once the climb was
        # seen over, and a 1 m climb at 2 m/s takes 0.5 s of the vehicle's time (arrival is never before sending)
        reached_s = next(t for t, what in peer.record.events if what.startswith("take-off to"))
        assert not [s for s in peer.record.setpoints if s.time_s < reached_s + 0.3]
        drone.land()
        assert wait_until(lambda: "landed and disarmed" in peer.events(), 20.0)
        accepted_s, landed_s = event_time_s(peer, "landing (land command)"), event_time_s(peer, "landed and disarmed")
        time.sleep(0.5)
        after = [s for s in peer.record.setpoints if s.time_s > accepted_s]
        assert all((s.vx, s.vy, s.vz, s.yaw_rate) == (0, 0, 0, 0) for s in after)  # holds until the acceptance is heard
        assert not [s for s in after if s.time_s > landed_s]  # and then none: the descent took 0.7 s of the vehicle's time


def test_a_mode_switch_from_a_second_link_is_noticed_within_a_second_and_ends_the_setpoints() -> None:
    second_port = free_udp_port()
    with connected(ekf_ready_s=0.0, second_link_port=second_port) as (peer, drone):
        drone.takeoff()
        assert wait_until(lambda: drone.telemetry().height_m > 0.9 and len(peer.record.setpoints) > 5, 20.0)
        pilot = mavutil.mavlink_connection(f"udpout:127.0.0.1:{second_port}", source_system=254, source_component=190)
        try:
            pilot.mav.command_long_send(1, 1, MAV_CMD_DO_SET_MODE, 0, 1, 5, 0, 0, 0, 0, 0)  # LOITER
            assert wait_until(lambda: "mode LOITER from the second link" in peer.events(), 10.0)
            switched_s = event_time_s(peer, "mode LOITER")
            assert wait_until(lambda: drone.takeover is not None, 10.0)
            assert drone.takeover == Takeover("LOITER", False, "the vehicle gave no reason: a pilot or another ground station")
            # noticed within a second: the last setpoint after the switch, both on the vehicle's clock (its
            # next heartbeat says LOITER and the adapter stops at it); against ArduPilot: tests/test_sitl.py
            time.sleep(1.0)  # a stream that went on would show past the second
            last_s = max(s.time_s for s in peer.record.setpoints)
            assert last_s - switched_s < 1.0, last_s - switched_s
            assert ("the vehicle switched to LOITER by itself, not asked by ropescout "
                    "(the vehicle gave no reason: a pilot or another ground station)") in drone.messages()

            pilot.mav.command_long_send(1, 1, MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0)  # GUIDED again
            assert wait_until(lambda: drone.takeover is None, 10.0)
            back_s = time.monotonic()
            assert wait_until(lambda: any(s.time_s > back_s for s in peer.record.setpoints), 10.0)
            assert drone.messages() == ["the vehicle is back in GUIDED: ropescout has control again"]
        finally:
            pilot.close()


def test_a_sim_camera_renders_the_shaft_once_the_vehicle_reports_where_it_is() -> None:
    with connected(";camera=sim://", ekf_ready_s=2.0) as (peer, drone):  # no LOCAL_POSITION_NED before its EKF is ready
        assert wait_until(lambda: drone.frame() is not None, 20.0)
        seen_s, first = time.monotonic(), drone.frame()
        assert first is not None and first.image.shape == (240, 320, 3)
        assert seen_s > event_time_s(peer, "EKF ready")  # no pose, no frame
        assert wait_until(lambda: drone.frame().seq >= first.seq + 5, 10.0)  # new frames keep coming
        brightest_columns = np.argsort(first.image.mean(axis=(0, 2)))[-20:]
        assert 100 < brightest_columns.mean() < 220  # the torch-lit ropes, ahead at take-off


# ------------------------------------------------------------------------------------------ connecting


def test_no_vehicle_is_a_clear_connection_error() -> None:
    raw = mission_dict(free_udp_port())
    raw["drone"]["uri"] = raw["drone"]["uri"].replace("heartbeat_timeout_s=3", "heartbeat_timeout_s=0.3")
    drone = MavlinkDrone(Mission.model_validate(raw), WallClock())
    with pytest.raises(ConnectionError, match="no autopilot heartbeat on 'udpin:127.0.0.1:.*' within 0.3 s"):
        drone.connect()


def test_unknown_uri_option_lists_the_known_ones() -> None:
    raw = mission_dict(free_udp_port(), ";camra=0")
    with pytest.raises(ConnectionError, match="unknown mavlink option 'camra=0'; known options: baud, camera"):
        MavlinkDrone(Mission.model_validate(raw), WallClock())


def test_plugins_load_without_pymavlink_and_making_the_drone_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in [name for name in sys.modules if name.startswith("pymavlink")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "pymavlink", None)  # import pymavlink now fails
    backend = drone_backends(load_plugins())["mavlink"]
    assert not backend.simulated
    with pytest.raises(ConnectionError, match=r"pip install 'ropescout\[mavlink\]'"):
        backend.make(Mission.model_validate(mission_dict(14550)), WallClock())
