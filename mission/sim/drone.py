"""SimDrone: the simulated shaft and drone behind the ``Drone`` interface (the default backend).

Nothing runs by itself: whenever a method is called the physics is advanced in fixed sub-steps up to the
injected clock's time, so a flight is the same for the same seed however the executive paces it, and the
wall clock is never read. The camera exposes at its frame rate; a frame is rendered only when ``frame()``
asks for it, with noise drawn from (seed, frame number), so skipping frames changes nothing else.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from mission.clock import Clock
from mission.drone import SETPOINT_TIMEOUT_S
from mission.mission_file import Mission
from mission.sim.battery import Battery
from mission.sim.dynamics import MAX_YAW_RATE_RAD_S, BodyState, FlightMode, Quadrotor, StateEstimator, obstacle_hit
from mission.sim.render import Pose, blackout_view, render_view
from mission.sim.scene import Scene
from mission.sim.truth import SimTruth
from mission.types import CameraIntrinsics, Command, Frame, Telemetry

STEP_S = 1 / 120
TELEMETRY_EVERY_STEPS = 2
"""Telemetry (navdata) is refreshed at 60 Hz."""
CAMERA_STREAM = 3
"""Seed-sequence key of the camera noise, apart from the flight's and the sensors' streams."""
HOLD = Command()


@dataclass(frozen=True)
class _Exposure:
    """A camera exposure waiting to be rendered."""

    seq: int
    time_s: float
    pose: Pose
    blackout: bool


class SimDrone:
    """A simulated drone in a simulated shaft, implementing ``mission.drone.Drone``; ``truth()`` is the
    separate channel of what really happened."""

    def __init__(self, mission: Mission, clock: Clock, seed: int) -> None:
        self._mission = mission
        self._clock = clock
        self._seed = seed
        flight_seed, sensor_seed = np.random.SeedSequence(seed).spawn(2)
        self._scene = Scene.from_mission(mission, seed)
        camera = mission.drone.camera
        self._intrinsics = CameraIntrinsics.from_fov(camera.width_px, camera.height_px, camera.hfov_deg, camera.vfov_deg)
        self._frame_period_s = 1 / camera.fps
        start = BodyState(x_m=mission.sim.start_offset_m, y_m=self._scene.rope_y_m - mission.sim.start_distance_m,
                          z_m=0.0, yaw_rad=0.0)
        self._body = Quadrotor(start, mission.sim.turbulence, np.random.default_rng(flight_seed))
        self._estimator = StateEstimator(np.random.default_rng(sensor_seed))
        self._battery = Battery(mission.drone.battery)
        self._start_s = clock.now()
        self._steps = 0
        self._command, self._command_s = HOLD, -math.inf
        self._takeoff_s: float | None = None
        self._hit: str | None = None
        self._crashed_at_s: float | None = None
        self._next_exposure = 0
        self._exposure: _Exposure | None = None
        self._frame: Frame | None = None
        self._telemetry = self._measure(self._start_s)

    # ------------------------------------------------------------------------------- Drone interface

    def connect(self) -> None:
        """Nothing to open: the simulator is always there."""
        self._advance()

    def close(self) -> None:
        """Nothing to release."""

    def takeoff(self) -> None:
        """Start climbing to the 1 m hover; flight time (camera faults) counts from the first call."""
        self._advance()
        if self._body.mode is FlightMode.GROUND and not self._battery.empty:
            if self._takeoff_s is None:
                self._takeoff_s = self._clock.now()
            self._body.takeoff()

    def land(self) -> None:
        """Start descending at 0.4 m/s to the floor, then disarm."""
        self._advance()
        self._body.land()

    def hold(self) -> None:
        """Zero velocity setpoint (refreshes the setpoint watchdog)."""
        self.set_velocity(0.0, 0.0, 0.0, 0.0)

    def emergency_stop(self) -> None:
        """Cut the motors; in the air the drone falls."""
        self._advance()
        self._body.cut_motors()

    def set_velocity(self, forward_m_s: float, right_m_s: float, down_m_s: float, yaw_rate_rad_s: float) -> None:
        """Body-frame velocity setpoint, clipped to the mission's limits; latest wins."""
        self._advance()
        drone = self._mission.drone
        sideways = math.hypot(forward_m_s, right_m_s)
        scale = min(1.0, drone.max_horizontal_m_s / sideways) if sideways > 0 else 1.0
        self._command = Command(
            forward_m_s=forward_m_s * scale,
            right_m_s=right_m_s * scale,
            down_m_s=max(-drone.max_climb_m_s, min(drone.max_descent_m_s, down_m_s)),
            yaw_rate_rad_s=max(-MAX_YAW_RATE_RAD_S, min(MAX_YAW_RATE_RAD_S, yaw_rate_rad_s)),
        )
        self._command_s = self._clock.now()

    def telemetry(self) -> Telemetry:
        """The latest telemetry snapshot (60 Hz), with its age."""
        self._advance()
        return dataclasses.replace(self._telemetry, link_age_s=max(0.0, self._clock.now() - self._telemetry.time_s))

    def frame(self) -> Frame | None:
        """The latest camera frame, or None before the first exposure."""
        self._advance()
        if self._exposure is not None and (self._frame is None or self._frame.seq != self._exposure.seq):
            self._frame = self._render(self._exposure)
        return self._frame

    # ---------------------------------------------------------------------------------- truth channel

    def truth(self) -> SimTruth:
        """What really happened: for tests and evaluation only."""
        self._advance()
        s = self._body.state
        exposure = self._exposure
        now_s = self._clock.now()
        return SimTruth(
            time_s=now_s,
            pose=self._pose(),
            velocity_m_s=(s.vx_m_s, s.vy_m_s, s.vz_m_s),
            mode=self._body.mode.value,
            crashed=self._body.mode is FlightMode.CRASHED,
            hit=self._hit,
            crashed_at_s=self._crashed_at_s,
            battery_fraction=self._battery.fraction,
            flight_time_s=None if self._takeoff_s is None else now_s - self._takeoff_s,
            scene=self._scene,
            intrinsics=self._intrinsics,
            frame_seq=None if exposure is None else exposure.seq,
            frame_pose=None if exposure is None else exposure.pose,
            frame_blackout=exposure is not None and exposure.blackout,
        )

    # -------------------------------------------------------------------------------------- stepping

    def _advance(self) -> None:
        """Run the physics in fixed sub-steps up to the clock's time."""
        due = math.floor((self._clock.now() - self._start_s) / STEP_S + 1e-6)
        while self._steps < due:
            self._steps += 1
            self._step(self._start_s + self._steps * STEP_S)

    def _step(self, time_s: float) -> None:
        """One sub-step: flight model, contacts, battery, sensors, camera."""
        command = self._command if time_s - self._command_s <= SETPOINT_TIMEOUT_S else HOLD
        self._body.step(STEP_S, command, self._estimator.velocity_bias_m_s)
        self._check_contacts(time_s)
        if self._body.motors_on:
            self._battery.drain(STEP_S, self._body.state.thrust_ratio())
            if self._battery.empty:
                self._crash(time_s, "battery empty")
        self._estimator.step(STEP_S)
        if self._steps % TELEMETRY_EVERY_STEPS == 0:
            self._telemetry = self._measure(time_s)
        if time_s >= self._start_s + self._next_exposure * self._frame_period_s - 1e-9:
            self._expose(time_s)

    def _check_contacts(self, time_s: float) -> None:
        """Floor, walls and ropes: a hard touch is a crash, recorded with what was hit and when."""
        if self._body.mode is FlightMode.GROUND:
            return
        if self._body.floor_contact():
            self._crash(time_s, "floor")
        elif self._body.mode is not FlightMode.CRASHED:
            hit = obstacle_hit(self._scene, self._body.state)
            if hit is not None:
                self._crash(time_s, hit)

    def _crash(self, time_s: float, what: str) -> None:
        self._body.crash()
        if self._hit is None:
            self._hit, self._crashed_at_s = what, time_s

    def _measure(self, time_s: float) -> Telemetry:
        """A telemetry snapshot: the estimator's noisy readings, the battery gauge, the mode flags."""
        mode = self._body.mode
        return Telemetry(
            time_s=time_s,
            armed=self._body.motors_on,
            flying=self._body.motors_on or mode is FlightMode.FALLING,
            battery_fraction=self._battery.fraction,
            link_age_s=0.0,
            crashed=mode is FlightMode.CRASHED,
            **self._estimator.measure(self._body.state),
        )

    # ---------------------------------------------------------------------------------------- camera

    def _pose(self) -> Pose:
        s = self._body.state
        roll_rad, pitch_rad = s.roll_pitch_rad()
        return Pose(s.x_m, s.y_m, s.z_m, s.yaw_rad, roll_rad, pitch_rad)

    def _expose(self, time_s: float) -> None:
        """Take the scheduled exposure, unless a camera fault drops it."""
        fault = self._camera_fault(time_s)
        if fault != "drop":
            self._exposure = _Exposure(self._next_exposure, time_s, self._pose(), fault == "blackout")
        self._next_exposure += 1

    def _camera_fault(self, time_s: float) -> str | None:
        """The kind of camera fault active at ``time_s`` of flight time, if any."""
        if self._takeoff_s is None:
            return None
        flight_s = time_s - self._takeoff_s
        for fault in self._mission.sim.camera_faults:
            if fault.at_s <= flight_s < fault.at_s + fault.duration_s:
                return fault.kind
        return None

    def _render(self, exposure: _Exposure) -> Frame:
        """Render an exposure; its noise depends only on the seed and the frame number."""
        sim = self._mission.sim
        rng = np.random.default_rng([self._seed, CAMERA_STREAM, exposure.seq])
        if exposure.blackout:
            image = blackout_view(self._intrinsics, rng, sim.camera_noise, sim.jpeg_quality)
        else:
            image = render_view(self._scene, exposure.pose, self._intrinsics, sim.lighting, rng, sim.camera_noise, sim.jpeg_quality)
        return Frame(image=image, time_s=exposure.time_s, seq=exposure.seq, intrinsics=self._intrinsics)
