"""The simulated shaft as the camera of a real autopilot: frames rendered from the pose the vehicle reports.

For flying ArduPilot's SITL (or any autopilot) through the simulated shaft (``camera=sim://`` in a
``mavlink`` URI): the autopilot's own controller and estimator fly, and its own position estimate
(LOCAL_POSITION_NED, ATTITUDE) places the camera. The shaft is set where the autopilot's local frame puts
the take-off spot: the pose the vehicle reports while it stands before its first take-off is the
simulator's start (``building.takeoff``, or ``sim.start_*``: that far in front of the rope group and to its
right, facing it), and that anchor is kept from the take-off on. Where the autopilot's estimate drifts from
its simulated physics is not corrected here: what it believes is where the camera is, as it would be for
the real shaft.

The camera renders at ``drone.camera.fps`` with the mission's lighting, sensor noise and JPEG quality;
the simulator's faults (``sim.faults``) and its turbulence are the simulated drone's, not applied here.
"""

from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from mission.api import CameraIntrinsics, Clock, Mission, VehiclePose
from mission.sim.render import Pose, render_view
from mission.sim.scene import Scene
from mission.sim.settings import SimSettings

CAMERA_STREAM = 3
"""Seed-sequence key of the camera noise (the simulated drone's camera uses the same)."""
NO_POSE_WAIT_S = 0.05


class Anchor:
    """Where the take-off spot is in the autopilot's local frame: followed on the ground, kept from the first take-off."""

    def __init__(self, start_x_m: float, start_y_m: float) -> None:
        self.start_x_m, self.start_y_m = start_x_m, start_y_m
        self._spot: tuple[float, float, float, float] | None = None
        self._kept = False

    def place(self, pose: VehiclePose) -> Pose:
        """The camera pose in the shaft's world frame (x right, y towards the ropes, z up from the take-off height)."""
        if self._spot is None or not (self._kept or pose.flying):  # on the ground before the first take-off
            self._spot = (pose.north_m, pose.east_m, pose.down_m, pose.yaw_rad)
        self._kept = self._kept or pose.flying
        north0_m, east0_m, down0_m, yaw0_rad = self._spot
        north_m, east_m = pose.north_m - north0_m, pose.east_m - east0_m
        cos0, sin0 = math.cos(yaw0_rad), math.sin(yaw0_rad)
        forward_m, right_m = cos0 * north_m + sin0 * east_m, -sin0 * north_m + cos0 * east_m
        return Pose(
            x_m=self.start_x_m + right_m,
            y_m=self.start_y_m + forward_m,
            z_m=down0_m - pose.down_m,
            yaw_rad=math.remainder(pose.yaw_rad - yaw0_rad, math.tau),
            roll_rad=pose.roll_rad,
            pitch_rad=pose.pitch_rad,
        )


class ShaftCamera:
    """A frame reader (``read()``/``close()``) that renders the mission's shaft from ``pose()`` at the camera's rate.

    ``read()`` waits for the next exposure, then renders; it returns None while the vehicle reports no pose.
    """

    def __init__(self, mission: Mission, clock: Clock, pose: Callable[[], VehiclePose | None]) -> None:
        self._sim = sim = SimSettings.of(mission)
        self._clock = clock
        self._pose = pose
        self._scene = Scene.from_mission(mission, sim.seed)
        camera = mission.drone.camera
        self._intrinsics = CameraIntrinsics.from_fov(camera.width_px, camera.height_px, camera.hfov_deg, camera.vfov_deg)
        self._period_s = 1.0 / camera.fps
        start_x_m, start_distance_m = sim.start_xy_m(mission)
        self._anchor = Anchor(start_x_m, self._scene.rope_y_m - start_distance_m)
        self._next_s = clock.now()
        self._seq = 0

    def read(self) -> np.ndarray | None:
        """The next frame (BGR), at the camera's rate; None if the vehicle has reported no pose yet."""
        time.sleep(max(0.0, self._next_s - self._clock.now()))
        self._next_s = max(self._next_s + self._period_s, self._clock.now())
        reported = self._pose()
        if reported is None:
            time.sleep(NO_POSE_WAIT_S)
            return None
        sim = self._sim
        rng = np.random.default_rng([sim.seed, CAMERA_STREAM, self._seq])
        self._seq += 1
        return render_view(self._scene, self._anchor.place(reported), self._intrinsics, sim.lighting, rng,
                           sim.camera_noise, sim.jpeg_quality)

    def close(self) -> None:
        """Nothing to release."""


def open_shaft_camera(uri: str, mission: Mission, clock: Clock, pose: Callable[[], VehiclePose | None]) -> ShaftCamera:
    """The ``sim://`` camera source: the mission's shaft seen from ``pose`` (the URI carries nothing more)."""
    if uri.rstrip("/") != "sim:":
        raise ConnectionError(f"camera {uri!r}: the simulator's camera takes no address or options; write sim://")
    return ShaftCamera(mission, clock, pose)
