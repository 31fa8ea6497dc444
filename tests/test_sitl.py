"""The whole mission against ArduPilot's own copter SITL (``ARDUPILOT_SITL``: the ``arducopter`` binary).

Each test starts a fresh vehicle in its own folder and instance (tests/peers/ardupilot_sitl.py), flies
``ropescout run`` against it through a tap that sees the wire (tests/peers/mavlink_tap.py), and checks what
the vehicle itself witnessed on a second link. The camera is the simulator's shaft rendered from the pose
the autopilot reports (``camera=sim://``), so perception, the rope map and the inspection see the ropes
while ArduPilot's controller and estimator fly. Skipped, with the reason, when ``ARDUPILOT_SITL`` is unset
(``.ci/run`` sets it when ``../shared/sitl/arducopter`` exists beside the checkout).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

pytest.importorskip("pymavlink")

from peers.ardupilot_sitl import SITL_ENV, SitlVehicle, sitl_binary  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
BINARY = sitl_binary()
pytestmark = [
    pytest.mark.slow,
    pytest.mark.wall_clock,
    pytest.mark.skipif(
        BINARY is None or not BINARY.is_file(),
        reason=f"{SITL_ENV} is not set to an arducopter SITL binary (e.g. {SITL_ENV}=../shared/sitl/arducopter)",
    ),
]
SETPOINT = "SET_POSITION_TARGET_LOCAL_NED"


@pytest.fixture
def sitl(tmp_path: Path) -> Iterator[SitlVehicle]:
    """A fresh ArduCopter, started (not yet ready: each test says with which parameters); stopped afterwards."""
    assert BINARY is not None
    vehicle = SitlVehicle(BINARY, tmp_path / "sitl").start()
    try:
        yield vehicle
    finally:
        vehicle.stop()


def sitl_mission(uri: str, rope_length_m: float | None = None, camera: bool = True, **sections: Any) -> dict[str, Any]:
    """missions/demo.yaml flown by the "mavlink" backend at ``uri`` (``sections`` replace or extend its own)."""
    raw = yaml.safe_load((ROOT / "missions" / "demo.yaml").read_text())
    raw["drone"] = {"backend": "mavlink", "uri": uri + (";camera=sim://" if camera else ""), "flight_budget_min": 25}
    if rope_length_m is not None:
        raw["building"]["rope_length_m"] = rope_length_m
    for key, value in sections.items():
        raw[key] = {**raw.get(key, {}), **value} if isinstance(value, dict) and isinstance(raw.get(key), dict) else value
    return raw


class Run:
    """``ropescout run`` of one mission file in a child process (stopped by its pid if it outlives the test)."""

    def __init__(self, raw: dict[str, Any], folder: Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        self.out = folder / "flights"
        path = folder / "mission.yaml"
        path.write_text(yaml.safe_dump(raw, sort_keys=False))
        self.stderr_path = folder / "ropescout.stderr"
        with open(self.stderr_path, "w") as stderr:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "mission", "run", str(path), "--out", str(self.out), "--quiet"],
                cwd=ROOT, stdout=subprocess.PIPE, stderr=stderr, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"},
            )

    def finish(self, timeout_s: float) -> tuple[int, str]:
        """Wait for the exit; the exit code and the printed outcome line."""
        try:
            stdout, _ = self.process.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.communicate()
            pytest.fail(f"ropescout run still running after {timeout_s:g} s; stderr: {self.stderr_path.read_text()[-2000:]}")
        return self.process.returncode, stdout

    def report(self) -> dict[str, Any]:
        (flight,) = self.out.iterdir()
        return json.loads((flight / "report.json").read_text())

    def events(self) -> list[str]:
        return [event["what"] for event in self.report()["events"]]


def airborne(vehicle: SitlVehicle, height_m: float = 0.8) -> bool:
    return vehicle.seen.armed and vehicle.seen.altitude_m > height_m


def rate_hz(times_s: list[float]) -> float:
    return (len(times_s) - 1) / (times_s[-1] - times_s[0])


PLACED = [(1, "rust", 4.0, 4.4), (2, "rouge", 8.0, 8.3), (3, "undersize", 6.0, 7.0)]
"""The defects missions/demo.yaml places: rope, kind, from and to height (m)."""


def test_demo_mission_against_a_just_started_arducopter_completes_finds_its_defects_and_streams_clean_setpoints(
    sitl: SitlVehicle, tmp_path: Path,
) -> None:
    sitl.hand_over_early(boot_s=15.0)  # switched on just now: its EKF needs about 25 s more
    raw = sitl_mission(sitl.uri, stages=[{"takeoff": {"height_m": 1.0, "timeout_s": 60}}, {"acquire_rope": {"standoff_cm": 25}},
                                         {"track_up": {"standoff_cm": 25, "climb_m_s": 0.3}}, "land", "inspect"])
    run = Run(raw, tmp_path)
    code, stdout = run.finish(300.0)
    report = run.report()
    assert code == 0 and report["outcome"] == "complete", (stdout, report["landing_reason"], report["events"])
    assert report["landed"] and report["coverage"]["fraction"] >= 0.95
    found = {(rope["index"], d["kind"]): (d["from_m"], d["to_m"]) for rope in report["ropes"] for d in rope["defects"]}
    for rope, kind, from_m, to_m in PLACED:
        assert (rope, kind) in found, found
        got_from_m, got_to_m = found[(rope, kind)]
        assert got_from_m < to_m and got_to_m > from_m and abs(got_from_m - from_m) < 0.3 and abs(got_to_m - to_m) < 0.3
    assert set(found) == {(rope, kind) for rope, kind, _f, _t in PLACED}, found  # nothing found where nothing was placed
    # The clean rope is never to be replaced; its diameter may read "monitor" (4 %): flown by ArduPilot's own
    # controller, the stand-off wobbles and the smallest point of its profile has read 4.7 % thin (issue 9).
    assert report["ropes"][0]["verdict"] in ("ok", "monitor") and not report["ropes"][0]["defects"]

    # Where ropescout asked before the EKF was ready: the vehicle's own words, then the retry that waited for it
    # (which words depends on how far its start-up got: "Arm: Gyros inconsistent", "AHRS: waiting for home",
    # "Need Position Estimate"). Whether it asked that early is a race against the wall clock that a busy machine
    # can lose (it did once, a campaign flying beside the tests); the refusal path itself is test_mavlink_backend's.
    events = run.events()
    refusal = "arming refused by the vehicle, not ready yet (retrying every 2 s): "
    refused = next((i for i, event in enumerate(events) if event.startswith(refusal)), None)
    if refused is not None:
        assert all(f"vehicle: {words}" in events[:refused] for words in events[refused].removeprefix(refusal).split("; "))
        assert any(e.startswith("arming accepted after") for e in events[refused:])

    assert sitl.tap is not None
    takeoff_s = next(s.time_s for s in sitl.tap.of_type("COMMAND_LONG") if s.msg.command == 22)
    setpoints = sitl.tap.of_type(SETPOINT)
    times = [s.time_s for s in setpoints]
    assert times[0] > takeoff_s + 1.0  # none before or during ArduPilot's own take-off
    assert {(s.msg.coordinate_frame, s.msg.type_mask, s.msg.target_system) for s in setpoints} == {(9, 1479, 1)}
    # 20 Hz on average, and never a hole near ArduPilot's own limit (it stops a GUIDED velocity 3 s after the last
    # setpoint): on a busy 2-core machine the sender thread has waited 0.42 s for a core once, so the bound is 1 s
    assert 19.0 <= rate_hz(times) <= 21.0 and max(b - a for a, b in zip(times, times[1:])) < 1.0
    assert sitl.wait_for(lambda: not sitl.seen.armed, 10.0)  # its own account: it disarms once down
    print(f"\ndemo: {report['outcome']}, flight {report['flight_time_s']:.1f} s, found "
          + ", ".join(f"{kind} on rope {rope} at {a:.2f}-{b:.2f} m" for (rope, kind), (a, b) in sorted(found.items()))
          + f"; setpoints {rate_hz(times):.2f} Hz over {times[-1] - times[0]:.0f} s, frame 9, mask 1479")


def test_a_switch_to_land_from_a_second_ground_station_is_noticed_within_a_second_and_reported(
    sitl: SitlVehicle, tmp_path: Path,
) -> None:
    sitl.wait_ready()
    run = Run(sitl_mission(sitl.uri), tmp_path)
    assert sitl.wait_for(lambda: airborne(sitl), 40.0), run.stderr_path.read_text()[-2000:]
    time.sleep(2.0)
    switched_s = sitl.set_mode("LAND")
    code, stdout = run.finish(60.0)
    assert code == 3, stdout
    assert sitl.tap is not None
    setpoints = [s.time_s for s in sitl.tap.of_type(SETPOINT)]
    assert len([t for t in setpoints if switched_s - 1.0 < t < switched_s]) >= 15  # streaming when it was switched
    last_setpoint_s = max(setpoints)
    assert last_setpoint_s - switched_s < 1.0  # noticed: the adapter stopped streaming
    report = run.report()
    assert report["landed"] and "LAND" in report["landing_reason"] and "a pilot or another ground station" in report["landing_reason"]
    assert any(e.startswith("the vehicle switched to LAND by itself, not asked by ropescout") for e in run.events())
    assert sitl.wait_for(lambda: not sitl.seen.armed, 10.0)  # its own account: it disarms once down
    print(f"\nmode change: {report['outcome']}, flight {report['flight_time_s']:.1f} s, last setpoint on the wire "
          f"{last_setpoint_s - switched_s:+.2f} s from the switch; {report['landing_reason']}")


def test_sigterm_lands_the_vehicle_and_ends_the_flight_with_the_operators_stop(sitl: SitlVehicle, tmp_path: Path) -> None:
    sitl.wait_ready()
    run = Run(sitl_mission(sitl.uri, camera=False), tmp_path)
    assert sitl.wait_for(lambda: airborne(sitl), 40.0), run.stderr_path.read_text()[-2000:]
    run.process.send_signal(signal.SIGTERM)
    code, stdout = run.finish(60.0)
    assert code == 3, stdout
    report = run.report()
    assert report["landed"] and report["landing_reason"] == "operator stop (SIGTERM)"
    assert sitl.wait_for(lambda: not sitl.seen.armed, 10.0) and sitl.seen.altitude_m < 0.3  # its own account: down, disarmed
    assert sitl.seen.modes[-1][1] == 9  # it came down in LAND
    print(f"\nSIGTERM: {report['outcome']}, flight {report['flight_time_s']:.1f} s, {report['landing_reason']}")


def test_link_loss_holds_then_the_vehicles_own_failsafe_lands_it_and_the_flight_ends_landed(sitl: SitlVehicle, tmp_path: Path) -> None:
    sitl.wait_ready(params={"FS_GCS_ENABLE": 5, "FS_GCS_TIMEOUT": 3})  # its GCS failsafe: land after 3 s of silence
    run = Run(sitl_mission(sitl.uri, camera=False, safety={"link": {"hold_after_s": 0.5, "land_after_s": 2.0}}), tmp_path)
    assert sitl.wait_for(lambda: airborne(sitl), 40.0), run.stderr_path.read_text()[-2000:]
    time.sleep(1.0)
    assert sitl.tap is not None
    sitl.tap.cut()
    cut_s = time.monotonic()
    assert sitl.wait_for(lambda: not sitl.seen.armed, 30.0)  # down by itself: it heard nobody
    landed_s = time.monotonic()
    sitl.tap.restore()
    code, stdout = run.finish(60.0)
    assert code == 3, stdout
    report = run.report()
    assert report["landed"] and report["landing_reason"].startswith("link lost"), report["landing_reason"]
    last_beat_s = max(s.time_s for s in sitl.tap.of_type("HEARTBEAT") if s.time_s < cut_s)
    land_modes = [t for t, mode in sitl.seen.modes if mode == 9 and t > cut_s]
    assert land_modes and 2.5 < land_modes[0] - last_beat_s < 5.0  # FS_GCS_TIMEOUT after the last heartbeat that got through
    assert any("GCS" in text and "ailsafe" in text for text in sitl.texts()), sitl.texts()
    events = run.events()
    assert any(e.startswith("failsafe: link stale") for e in events) and any(e.startswith("failsafe: link lost") for e in events)
    print(f"\nlink loss: {report['outcome']}, flight {report['flight_time_s']:.1f} s, vehicle landed "
          f"{landed_s - cut_s:.1f} s after the cut; {report['landing_reason']}")


def test_battery_reported_by_arducopter_lands_the_flight_early(sitl: SitlVehicle, tmp_path: Path) -> None:
    sitl.wait_ready(params={"BATT_CAPACITY": 400})  # a 400 mAh pack: SITL's hover drains it at about 2 %/s
    raw = sitl_mission(sitl.uri, camera=False, stages=[{"takeoff": {"height_m": 1.0}}, {"acquire_rope": {"timeout_s": 60}},
                                                      "land", "inspect"])
    raw["drone"]["battery"] = {"reserve_pct": 30, "critical_pct": 20}
    run = Run(raw, tmp_path)
    code, stdout = run.finish(90.0)
    assert code == 3, stdout
    report = run.report()
    assert report["landed"] and report["landing_reason"].startswith("battery"), report["landing_reason"]
    assert 20 < report["battery_at_landing_pct"] < 60
    assert sitl.wait_for(lambda: not sitl.seen.armed, 10.0)  # its own account: it disarms once down
    print(f"\nbattery: {report['outcome']}, flight {report['flight_time_s']:.1f} s, {report['landing_reason']}, "
          f"{report['battery_at_landing_pct']:.0f}% at landing")
