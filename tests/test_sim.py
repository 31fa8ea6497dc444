"""The simulator: flight model, battery, watchdog, crashes, camera faults, determinism, and the backend hook."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mission.clock import SimClock
from mission.drone import SETPOINT_TIMEOUT_S, Drone
from mission.load.mission_file import Mission
from mission.sim import SimDrone
from mission.sim.dynamics import CAMERA_AHEAD_M, PROP_GUARD_RADIUS_M, BodyState, obstacle_hit

TICK_S = 1 / 30


def make_mission(ropes: dict | None = None, drone: dict | None = None, **sim: object) -> Mission:
    return Mission.model_validate({
        "mission": "sim test",
        "building": {"rope_length_m": 10},
        "stages": [{"name": "takeoff", "params": {}}],
        "ropes": ropes or {},
        "drone": drone or {},
        "sim": sim,
    })


def fly(drone: SimDrone, clock: SimClock, seconds: float, command: tuple[float, float, float, float] | None = (0, 0, 0, 0),
        frames: bool = False) -> None:
    """Tick the clock like the executive does, sending ``command`` every tick (None: send nothing)."""
    for _ in range(round(seconds / TICK_S)):
        if command is not None:
            drone.set_velocity(*command)
        clock.advance(TICK_S)
        drone.telemetry()
        if frames:
            drone.frame()


def hold_still(drone: SimDrone, clock: SimClock, seconds: float) -> None:
    """Hold the take-off spot by steering on the truth (the bias drift would otherwise reach a wall)."""
    start = drone.truth().pose
    for _ in range(round(seconds / TICK_S)):
        pose = drone.truth().pose
        dx_m, dy_m = start.x_m - pose.x_m, start.y_m - pose.y_m
        forward = dx_m * math.sin(pose.yaw_rad) + dy_m * math.cos(pose.yaw_rad)
        right = dx_m * math.cos(pose.yaw_rad) - dy_m * math.sin(pose.yaw_rad)
        drone.set_velocity(forward, right, pose.z_m - start.z_m, 0.0)
        clock.advance(TICK_S)


def airborne(mission: Mission | None = None, seed: int = 0) -> tuple[SimDrone, SimClock]:
    """A drone that has taken off and settled at its hover height."""
    clock = SimClock()
    drone = SimDrone(mission or make_mission(turbulence={"gust_m_s2": 0.0}), clock, seed)
    drone.connect()
    drone.takeoff()
    fly(drone, clock, 5.0)
    return drone, clock


def test_same_seed_same_flight_and_images_other_seed_differs():
    def record(seed: int) -> tuple[list, list]:
        clock = SimClock()
        drone = SimDrone(make_mission(), clock, seed)
        drone.takeoff()
        telemetry, images = [], []
        for tick in range(150):
            drone.set_velocity(0.1, 0.05 * math.sin(tick / 10), 0.0, 0.1)
            clock.advance(TICK_S)
            telemetry.append(drone.telemetry())
            frame = drone.frame()
            if frame is not None and tick % 30 == 0:
                images.append(frame.image.copy())
        return telemetry, images

    telemetry_a, images_a = record(7)
    telemetry_b, images_b = record(7)
    telemetry_c, images_c = record(8)
    assert telemetry_a == telemetry_b
    assert all(np.array_equal(a, b) for a, b in zip(images_a, images_b, strict=True))
    assert telemetry_a != telemetry_c
    assert not np.array_equal(images_a[-1], images_c[-1])


def test_takeoff_climbs_to_one_metre_and_landing_disarms_on_the_floor():
    clock = SimClock()
    drone = SimDrone(make_mission(), clock, 1)
    assert not drone.telemetry().flying
    drone.takeoff()
    fly(drone, clock, 5.0)
    telemetry, truth = drone.telemetry(), drone.truth()
    assert telemetry.flying and telemetry.armed
    assert truth.pose.z_m == pytest.approx(1.0, abs=0.06)
    assert telemetry.height_m == pytest.approx(truth.pose.z_m, abs=0.03)
    drone.land()
    fly(drone, clock, 4.0, command=None)
    telemetry, truth = drone.telemetry(), drone.truth()
    assert truth.mode == "on ground" and truth.pose.z_m == 0.0
    assert not telemetry.flying and not telemetry.armed and not telemetry.crashed


def test_velocity_setpoints_are_tracked_in_the_body_frame():
    drone, clock = airborne()
    fly(drone, clock, 1.0, command=(0.0, 0.0, 0.0, 0.5))
    yaw_rad = drone.truth().pose.yaw_rad
    assert yaw_rad == pytest.approx(0.5, abs=0.1)
    fly(drone, clock, 2.0, command=(0.15, -0.1, -0.2, 0.0))
    truth = drone.truth()
    forward, right = (math.sin(truth.pose.yaw_rad), math.cos(truth.pose.yaw_rad)), (math.cos(truth.pose.yaw_rad), -math.sin(truth.pose.yaw_rad))
    vx, vy, vz = truth.velocity_m_s
    assert vx * forward[0] + vy * forward[1] == pytest.approx(0.15, abs=0.03)
    assert vx * right[0] + vy * right[1] == pytest.approx(-0.1, abs=0.03)
    assert vz == pytest.approx(0.2, abs=0.03)
    assert drone.telemetry().velocity_forward_m_s == pytest.approx(0.15, abs=0.06)
    assert truth.pose.pitch_rad == pytest.approx(0.0, abs=math.radians(3))


def test_watchdog_holds_when_setpoints_stop():
    drone, clock = airborne()
    fly(drone, clock, 1.5, command=(0.0, 0.3, 0.0, 0.0))
    fly(drone, clock, SETPOINT_TIMEOUT_S - 0.1, command=None)
    assert math.hypot(*drone.truth().velocity_m_s[:2]) > 0.25
    fly(drone, clock, 1.5, command=None)
    assert math.hypot(*drone.truth().velocity_m_s) < 0.04


@pytest.mark.parametrize("ask", ["hold", "watchdog"])
def test_holding_holds_the_position_in_gusts_not_just_a_zero_velocity(ask: str):
    """DESIGN: a drone told to hold, or left without setpoints, holds its position (PX4's Hold, the AR.Drone's
    hover). A zero velocity setpoint alone lets every gust push it along."""
    gusty = make_mission(turbulence={"gust_m_s2": 0.7, "correlation_s": 1.2})
    drifts_m = {}
    for how in (ask, "zero velocity"):
        drone, clock = airborne(gusty, seed=4)
        start = drone.truth().pose
        farthest_m = 0.0
        for _ in range(round(10.0 / TICK_S)):
            if how == "hold":
                drone.hold()
            elif how == "zero velocity":
                drone.set_velocity(0.0, 0.0, 0.0, 0.0)
            clock.advance(TICK_S)
            pose = drone.truth().pose
            farthest_m = max(farthest_m, math.hypot(pose.x_m - start.x_m, pose.y_m - start.y_m))
        drifts_m[how] = farthest_m
    assert drifts_m[ask] < 0.15 and drifts_m[ask] < 0.7 * drifts_m["zero velocity"]


def test_a_take_off_holds_its_spot_in_gusts():
    """As PX4's take-off does: issue 10's gusty shaft blew a take-off that climbed at zero velocity 17 cm back
    in 2 s, into the back wall."""
    clock = SimClock()
    drone = SimDrone(make_mission(turbulence={"gust_m_s2": 0.7, "correlation_s": 1.2}), clock, 4)
    drone.connect()
    drone.takeoff()
    start, farthest_m = drone.truth().pose, 0.0
    clock.advance(TICK_S)
    while drone.truth().mode == "taking off":
        drone.set_velocity(0.0, 0.0, 0.0, 0.0)  # a zero velocity: the take-off holds its spot regardless
        clock.advance(TICK_S)
        pose = drone.truth().pose
        farthest_m = max(farthest_m, math.hypot(pose.x_m - start.x_m, pose.y_m - start.y_m))
    assert drone.truth().pose.z_m > 0.9 and farthest_m < 0.13  # 0.20 m when it climbed at zero velocity


@pytest.mark.parametrize("tilt_deg", [12.0, 25.0])
def test_the_autopilot_tilts_no_further_than_the_missions_limit(tilt_deg: float):
    drone, clock = airborne(make_mission(turbulence={"gust_m_s2": 0.0}, drone={"max_tilt_deg": tilt_deg}))
    steepest_deg = 0.0
    for _ in range(round(1.5 / TICK_S)):
        drone.set_velocity(0.0, 3.0, 0.0, 0.0)  # far beyond the mission's speed limit: the tilt limit decides
        clock.advance(TICK_S)
        steepest_deg = max(steepest_deg, abs(math.degrees(drone.truth().pose.roll_rad)))
    assert tilt_deg - 1.0 < steepest_deg <= tilt_deg + 0.01


def test_the_prop_guards_touch_a_rope_at_its_radius_plus_theirs_and_a_wall_at_theirs():
    """The guards are a 12 cm disc around the drone's centre, 6 cm behind the lens: a rope straight ahead
    touches at its radius + 6 cm from the lens, one to the side at its radius + 12 cm from the centre, the
    back wall at 18 cm from the lens, a side wall at 12 cm."""
    scene = SimDrone(make_mission(ropes={"count": 1, "nominal_diameter_mm": 12}), SimClock()).truth().scene
    radius_m, rope_y_m = scene.radius_m(0, 1.0), scene.rope_y_m

    def hit(x_m: float, y_m: float) -> str | None:
        return obstacle_hit(scene, BodyState(x_m=x_m, y_m=y_m, z_m=1.0, yaw_rad=0.0))

    ahead_m = radius_m + PROP_GUARD_RADIUS_M - CAMERA_AHEAD_M
    assert hit(0.0, rope_y_m - ahead_m + 0.002) == "rope 0" and hit(0.0, rope_y_m - ahead_m - 0.002) is None
    side_m = radius_m + PROP_GUARD_RADIUS_M
    assert hit(side_m - 0.002, rope_y_m + CAMERA_AHEAD_M) == "rope 0" and hit(side_m + 0.002, rope_y_m + CAMERA_AHEAD_M) is None
    assert hit(0.0, PROP_GUARD_RADIUS_M + CAMERA_AHEAD_M - 0.002) == "back wall"
    assert hit(0.0, PROP_GUARD_RADIUS_M + CAMERA_AHEAD_M + 0.002) is None
    half_width_m = scene.shaft_width_m / 2
    assert hit(half_width_m - PROP_GUARD_RADIUS_M + 0.002, 0.3) == "right wall"


def test_flying_into_a_wall_crashes_and_says_so():
    drone, clock = airborne()
    fly(drone, clock, 6.0, command=(0.0, 0.5, 0.0, 0.0))
    truth, telemetry = drone.truth(), drone.telemetry()
    assert truth.crashed and truth.hit == "right wall"
    assert truth.crashed_at_s is not None and truth.crashed_at_s < clock.now()
    assert telemetry.crashed and not telemetry.flying
    x_at_crash = truth.pose.x_m
    fly(drone, clock, 1.0, command=(0.0, 0.5, 0.0, 0.0))
    assert drone.truth().pose.x_m == x_at_crash


def test_flying_into_a_rope_crashes():
    drone, clock = airborne()
    rope_x_m = drone.truth().scene.rope_x_m[2]
    for _ in range(150):
        drone.set_velocity(0.2, 2.0 * (rope_x_m - drone.truth().pose.x_m), 0.0, 0.0)  # aimed by the truth
        clock.advance(TICK_S)
    assert drone.truth().hit == "rope 2"


def test_emergency_stop_in_the_air_is_a_hard_landing():
    drone, clock = airborne()
    drone.emergency_stop()
    fly(drone, clock, 1.0, command=None)
    truth = drone.truth()
    assert truth.crashed and truth.hit == "floor" and truth.pose.z_m == 0.0


def test_battery_drains_a_full_charge_in_hover_minutes():
    drone, clock = airborne()
    start = drone.telemetry().battery_fraction
    hold_still(drone, clock, 60.0)
    assert not drone.truth().crashed
    drained_per_s = (start - drone.telemetry().battery_fraction) / 60.0
    assert drained_per_s == pytest.approx(1 / (25 * 60), rel=0.03)


def test_battery_idles_on_the_ground_and_empties_into_a_crash():
    clock = SimClock()
    drone = SimDrone(make_mission(), clock, 0)
    fly(drone, clock, 10.0, command=None)
    assert drone.telemetry().battery_fraction == 1.0
    drone, clock = airborne(make_mission(drone={"battery": {"start_pct": 0.5}}, turbulence={"gust_m_s2": 0.0}))
    fly(drone, clock, 10.0)
    truth = drone.truth()
    assert truth.crashed and truth.hit == "battery empty" and truth.battery_fraction == 0.0


def test_camera_blackout_and_drop_follow_flight_time():
    mission = make_mission(faults=[{"kind": "camera_blackout", "at_s": 1.0, "duration_s": 1.0},
                                   {"kind": "frame_drop", "at_s": 3.0, "duration_s": 1.0}])
    clock = SimClock()
    drone = SimDrone(mission, clock, 3)
    assert drone.frame() is None
    fly(drone, clock, 2.0, frames=True)  # on the ground: flight time has not started
    drone.takeoff()
    fly(drone, clock, 0.9, frames=True)
    assert np.percentile(drone.frame().image, 99.9) > 60
    fly(drone, clock, 0.5, frames=True)
    dark = drone.frame()
    assert np.percentile(dark.image, 99.9) < 30 and drone.truth().rope_truth_in_view() == []
    fly(drone, clock, 1.8, frames=True)
    before_drop = drone.frame()
    fly(drone, clock, 0.8, frames=True)
    during_drop = drone.frame()
    assert during_drop.seq == before_drop.seq and during_drop.time_s == before_drop.time_s
    fly(drone, clock, 0.5, frames=True)
    assert drone.frame().seq > before_drop.seq


def test_frames_arrive_at_the_camera_rate_with_increasing_seq():
    clock = SimClock()
    drone = SimDrone(make_mission(), clock, 0)
    seqs, times = [], []
    for _ in range(60):
        clock.advance(TICK_S)
        frame = drone.frame()
        if frame is not None and (not seqs or frame.seq != seqs[-1]):
            seqs.append(frame.seq)
            times.append(frame.time_s)
            assert frame.image.shape == (240, 320, 3) and frame.image.dtype == np.uint8
    assert seqs == sorted(seqs) and len(seqs) == pytest.approx(2.0 * 18, abs=2)
    assert np.median(np.diff(times)) == pytest.approx(1 / 18, abs=0.01)


def test_labels_of_a_flown_frame_match_its_image():
    drone, clock = airborne(make_mission(ropes={"count": 1}, start_distance_m=0.5), seed=2)
    fly(drone, clock, 1.5, command=(0.15, 0.0, 0.0, 0.0), frames=True)
    fly(drone, clock, 0.2, command=(0.0, 0.1, 0.0, 0.0), frames=True)
    frame, truth = drone.frame(), drone.truth()
    (label,) = truth.rope_truth_in_view()
    gray = frame.image.mean(axis=2)[118:123].mean(axis=0)
    assert truth.frame_seq == frame.seq and truth.frame_pose.roll_rad != 0.0
    assert abs(int(np.argmax(gray)) - label["center_x_px"]) <= 3
    axis_m = (truth.scene.rope_x_m[0] - truth.frame_pose.x_m, truth.scene.rope_y_m - truth.frame_pose.y_m)
    assert label["distance_cm"] == pytest.approx(100 * math.hypot(*axis_m))


def test_sim_backend_is_offered_through_the_hook():
    from mission.sim import ropescout_drone_backends

    backend = ropescout_drone_backends()["sim"]
    drone = backend.make(make_mission(), SimClock())
    assert backend.simulated and isinstance(drone, Drone) and isinstance(drone, SimDrone)
