"""Speed of the simulator: camera frames rendered per second and flight-model sub-steps per second.

Renders the default four-rope shaft (with a rust patch in view) from a typical inspection pose, 25 cm from
a rope and slightly tilted, on one core (OpenCV threads off), with and without the sensor stage (noise and
JPEG round trip), and prints the median milliseconds per frame and frames per second. Then flies a
SimDrone in hover without rendering and prints simulated sub-steps per second of wall time.

    python benchmarks/sim_render.py [--frames 500] [--seconds 60]
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from mission.clock import SimClock
from mission.load.mission_file import Mission
from mission.sim.drone import STEP_S, SimDrone
from mission.sim.render import Pose, render_view
from mission.sim.scene import Scene
from mission.sim.settings import SimSettings
from mission.types import CameraIntrinsics


def benchmark_mission() -> Mission:
    """The default shaft and camera, with a rust patch where the camera looks."""
    return Mission.model_validate({
        "mission": "benchmark",
        "building": {"rope_length_m": 12},
        "stages": [{"name": "takeoff"}],
        "sim": {"defects": [{"rope": 2, "kind": "rust", "from_m": 0.95, "to_m": 1.2}]},
    })


def median_render_ms(mission: Mission, frames: int, sensor: bool) -> float:
    """Median wall time of one ``render_view`` call, in ms."""
    scene = Scene.from_mission(mission)
    camera = mission.drone.camera
    intrinsics = CameraIntrinsics.from_fov(camera.width_px, camera.height_px, camera.hfov_deg, camera.vfov_deg)
    pose = Pose(0.02, scene.rope_y_m - 0.25, 1.0, 0.03, roll_rad=0.02, pitch_rad=-0.03)
    rng = np.random.default_rng(0)
    noise, quality = (SimSettings.of(mission).camera_noise, SimSettings.of(mission).jpeg_quality) if sensor else (0.0, None)
    times_s = []
    for _ in range(frames):
        start = time.perf_counter()
        render_view(scene, pose, intrinsics, SimSettings.of(mission).lighting, rng, noise, quality)
        times_s.append(time.perf_counter() - start)
    return 1000 * float(np.median(times_s))


def physics_steps_per_s(mission: Mission, seconds: float) -> float:
    """Flight-model sub-steps per second of wall time, hovering with a 30 Hz executive and no frames."""
    clock = SimClock()
    drone = SimDrone(mission, clock, 0)
    drone.takeoff()
    ticks = round(seconds * 30)
    start = time.perf_counter()
    for _ in range(ticks):
        drone.hold()
        clock.advance(1 / 30)
        drone.telemetry()
    return seconds / STEP_S / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=500)
    parser.add_argument("--seconds", type=float, default=60.0, help="Simulated hover time for the physics figure")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    mission = benchmark_mission()
    camera = mission.drone.camera
    print(f"camera {camera.width_px}x{camera.height_px}, one core")
    for sensor, what in ((False, "render only"), (True, f"render + noise {SimSettings.of(mission).camera_noise} + JPEG q{SimSettings.of(mission).jpeg_quality}")):
        ms = median_render_ms(mission, args.frames, sensor)
        print(f"{what:40s} median {ms:.3f} ms/frame  {1000 / ms:.0f} frames/s")
    steps = physics_steps_per_s(mission, args.seconds)
    print(f"{'flight model (1/120 s sub-steps)':40s} {steps:.0f} steps/s  ({steps * STEP_S:.0f}x real time)")


if __name__ == "__main__":
    main()
