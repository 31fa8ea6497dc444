"""The simulator's shaft as the camera of a real autopilot (``sim://``): rendered from the pose the vehicle reports,
with the shaft set where the vehicle's local frame puts its take-off spot, whatever that frame's origin and heading."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mission.api import VehiclePose, WallClock
from mission.host.manager import camera_sources, load_plugins
from mission.load.mission_file import Mission
from mission.sim.camera import CAMERA_STREAM, Anchor, ShaftCamera, open_shaft_camera
from mission.sim.render import Pose, render_view
from mission.sim.scene import Scene
from mission.sim.settings import SimSettings
from mission.types import CameraIntrinsics

YAW0_RAD = 1.1
"""The vehicle's heading at take-off in its own frame (east of north): anything but the shaft's own."""


def mission() -> Mission:
    return Mission.model_validate({
        "mission": "shaft camera",
        "building": {"rope_length_m": 10, "takeoff": {"distance_m": 0.35, "offset_m": 0.05}},
        "drone": {"backend": "mavlink", "uri": "udpin:0.0.0.0:14550;camera=sim://"},
        "stages": [{"name": "takeoff", "params": {}}],
        "ropes": {"count": 4, "nominal_diameter_mm": 10},
        "sim": {"seed": 4, "defects": [{"rope": 1, "kind": "rust", "from_m": 0.5, "to_m": 1.5}]},
    })


def reported(forward_m: float = 0.0, right_m: float = 0.0, up_m: float = 0.0, yaw_rad: float = 0.0,
             flying: bool = True, **tilt: float) -> VehiclePose:
    """A pose the vehicle reports, given as a move from its take-off spot (12.3 m N, 4.5 m W, 0.02 m down)."""
    cos0, sin0 = math.cos(YAW0_RAD), math.sin(YAW0_RAD)
    north_m = 12.3 + cos0 * forward_m - sin0 * right_m
    east_m = -4.5 + sin0 * forward_m + cos0 * right_m
    return VehiclePose(0.0, north_m, east_m, 0.02 - up_m, tilt.get("roll_rad", 0.0), tilt.get("pitch_rad", 0.0),
                       YAW0_RAD + yaw_rad, flying)


def test_the_take_off_spot_is_the_simulators_start_and_moves_are_in_the_take_off_frame() -> None:
    anchor = Anchor(0.05, 1.0)
    assert anchor.place(reported(flying=False)) == Pose(0.05, 1.0, 0.0, 0.0)
    moved = anchor.place(reported(forward_m=0.2, right_m=-0.1, up_m=3.0, yaw_rad=0.3, roll_rad=0.02, pitch_rad=-0.05))
    assert (moved.x_m, moved.y_m, moved.z_m, moved.yaw_rad) == pytest.approx((-0.05, 1.2, 3.0, 0.3))
    assert (moved.roll_rad, moved.pitch_rad) == (0.02, -0.05)
    assert anchor.place(reported(forward_m=0.5, flying=False)).y_m == pytest.approx(1.5)  # kept from the take-off on


def test_the_anchor_follows_the_vehicle_on_the_ground_until_its_first_take_off() -> None:
    anchor = Anchor(0.0, 1.0)
    anchor.place(reported(forward_m=-2.0, flying=False))  # carried to the shaft after switching on
    assert anchor.place(reported(flying=False)) == Pose(0.0, 1.0, 0.0, 0.0)


def test_a_frame_is_the_shaft_seen_from_the_simulators_start_when_the_vehicle_stands_at_its_take_off_spot() -> None:
    m = mission()
    pose = reported(flying=False)
    camera = ShaftCamera(m, WallClock(), lambda: pose)
    image = camera.read()
    sim = SimSettings.of(m)
    scene = Scene.from_mission(m, sim.seed)
    k = CameraIntrinsics.from_fov(m.drone.camera.width_px, m.drone.camera.height_px, m.drone.camera.hfov_deg,
                                  m.drone.camera.vfov_deg)
    start = Pose(0.05, scene.rope_y_m - 0.35, 0.0, 0.0)
    expected = render_view(scene, start, k, sim.lighting, np.random.default_rng([sim.seed, CAMERA_STREAM, 0]),
                           sim.camera_noise, sim.jpeg_quality)
    assert image is not None and image.shape == (k.height_px, k.width_px, 3)
    assert np.array_equal(image, expected)
    rust = render_view(scene, Pose(0.05, scene.rope_y_m - 0.35, 1.0, 0.0), k, sim.lighting)
    up = ShaftCamera(m, WallClock(), lambda: reported(up_m=1.0))
    up._anchor.place(pose)  # noqa: SLF001 -- the take-off spot, as the camera saw it on the ground
    assert np.abs(up.read().astype(int) - rust.astype(int)).mean() < 4.0  # only noise and JPEG apart


def test_no_frame_before_the_vehicle_reports_a_position() -> None:
    assert ShaftCamera(mission(), WallClock(), lambda: None).read() is None


def test_sim_is_a_camera_source_of_the_installed_plugins_and_takes_no_address() -> None:
    assert camera_sources(load_plugins())["sim"] is open_shaft_camera
    with pytest.raises(ConnectionError, match="takes no address or options; write sim://"):
        open_shaft_camera("sim://front", mission(), WallClock(), lambda: None)
