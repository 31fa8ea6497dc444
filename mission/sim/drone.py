"""SimDrone: the simulated shaft and drone behind the ``Drone`` interface (the default backend).

Nothing runs by itself: whenever a method is called the physics is advanced in fixed sub-steps up to the
injected clock's time, so a flight is the same for the same seed however the executive paces it, and the
wall clock is never read. The camera exposes at its frame rate; a frame is rendered only when ``frame()``
asks for it, with noise drawn from (seed, frame number), so skipping frames changes nothing else.

The mission's ``sim.faults`` (``mission.sim.faults``) act here by their honest effects only: black, missing
or unlit frames, telemetry that stops or lags (its ``link_age_s`` says so), commands that do not arrive
(``link_age_s`` then carries the drone's own count of the silence), a push, a velocity-estimate bias, a
charge that drops. After ``LINK_LOSS_LAND_S`` of silence from the ground the drone lands by itself, as
PX4's data-link-loss action and the AR.Drone do.

Holding (``hold()``, or no setpoint for ``SETPOINT_TIMEOUT_S``) is a position hold on the drone's own
estimate, as PX4's Hold mode and the AR.Drone's hover are: it stays where it was, give or take the drift of
its velocity estimate's bias, instead of drifting with every gust as a zero velocity setpoint would.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from mission.api import (
    SETPOINT_TIMEOUT_S,
    CameraIntrinsics,
    Clock,
    Command,
    Frame,
    Mission,
    Telemetry,
)
from mission.sim.battery import Battery
from mission.sim.dynamics import (
    BodyState,
    FlightMode,
    Quadrotor,
    StateEstimator,
    obstacle_hit,
)
from mission.sim.faults import FaultLog, FaultSchedule, PluginFaults
from mission.sim.render import Pose, blackout_view, jpeg_round_trip, render_view
from mission.sim.scene import Scene
from mission.sim.settings import SimSettings
from mission.sim.truth import SimTruth

STEP_S = 1 / 120
TELEMETRY_EVERY_STEPS = 2
"""Telemetry (navdata) is refreshed at 60 Hz."""
CAMERA_STREAM = 3
"""Seed-sequence key of the camera noise, apart from the flight's and the sensors' streams."""
HOLD = Command.hold()
HOLD_GAIN_PER_S = 1.5
"""The autopilot's own position hold: speed asked for per metre away from where the hold began."""
LINK_LOSS_LAND_S = 10.0
"""Silence from the ground after which the drone lands by itself."""


@dataclass(frozen=True)
class _Exposure:
    """A camera exposure waiting to be rendered."""

    seq: int
    time_s: float
    pose: Pose
    blackout: bool
    torch_off: bool = False


class SimDrone:
    """A simulated drone in a simulated shaft, implementing ``mission.drone.Drone``; ``truth()`` is the
    separate channel of what really happened."""

    def __init__(self, mission: Mission, clock: Clock, seed: int | None = None) -> None:
        """A drone on the floor of ``mission``'s simulated shaft; ``seed`` defaults to the mission's ``sim.seed``."""
        self._mission = mission
        self._sim = sim = SimSettings.of(mission)
        self._clock = clock
        self._seed = seed = sim.seed if seed is None else seed
        flight_seed, sensor_seed = np.random.SeedSequence(seed).spawn(2)
        self._scene = Scene.from_mission(mission, seed)
        camera = mission.drone.camera
        self._intrinsics = CameraIntrinsics.from_fov(camera.width_px, camera.height_px, camera.hfov_deg, camera.vfov_deg)
        self._frame_period_s = 1 / camera.fps
        start_x_m, start_distance_m = sim.start_xy_m(mission)
        start = BodyState(x_m=start_x_m, y_m=self._scene.rope_y_m - start_distance_m,
                          z_m=0.0, yaw_rad=0.0)
        tilt_rad = math.radians(mission.drone.max_tilt_deg)
        self._body = Quadrotor(start, sim.turbulence, np.random.default_rng(flight_seed), tilt_rad)
        self._estimator = StateEstimator(np.random.default_rng(sensor_seed))
        self._battery = Battery(mission.drone.battery)
        self._faults = FaultSchedule.from_mission(mission, sim.faults, seed)
        self._fault_log = FaultLog(self._faults)
        self._plugin_faults = PluginFaults(self._faults, lambda: self._takeoff_s)
        delay_steps = math.ceil(self._faults.largest_magnitude("telemetry_delay") / (STEP_S * TELEMETRY_EVERY_STEPS))
        self._published: deque[Telemetry] = deque(maxlen=delay_steps + 2)
        self._sagged_until_s = -math.inf
        """Flight time up to which battery_sag onsets have been applied."""
        self._start_s = clock.now()
        self._steps = 0
        self._command, self._command_s = HOLD, -math.inf
        self._own_xy_m = (0.0, 0.0)
        """Where the autopilot believes it is (its biased velocity, integrated): what its position hold holds."""
        self._hold_at_m: tuple[float, float] | None = None
        self._takeoff_s: float | None = None
        self._hit: str | None = None
        self._crashed_at_s: float | None = None
        self._next_exposure = 0
        self._exposure: _Exposure | None = None
        self._frame: Frame | None = None
        self._telemetry = self._measure(self._start_s)
        self._published.append(self._telemetry)

    # ------------------------------------------------------------------------------- Drone interface

    def connect(self) -> None:
        """Nothing to open: the simulator is always there."""
        self._advance()

    def close(self) -> None:
        """Nothing to release."""

    def takeoff(self) -> None:
        """Start climbing to the 1 m hover; flight time (faults) counts from the first call."""
        self._advance()
        if self._uplink_lost():
            return
        if self._body.mode is FlightMode.GROUND and not self._battery.empty:
            if self._takeoff_s is None:
                self._takeoff_s = self._clock.now()
            self._body.takeoff()

    def land(self) -> None:
        """Start descending at 0.4 m/s to the floor, then disarm."""
        self._advance()
        if not self._uplink_lost():
            self._body.land()

    def hold(self) -> None:
        """Hold position where the drone is, by its own estimate (refreshes the setpoint watchdog)."""
        self._advance()
        if not self._uplink_lost():
            self._command, self._command_s = HOLD, self._clock.now()

    def emergency_stop(self) -> None:
        """Cut the motors; in the air the drone falls."""
        self._advance()
        if not self._uplink_lost():
            self._body.cut_motors()

    def set_velocity(self, forward_m_s: float, right_m_s: float, down_m_s: float, yaw_rate_rad_s: float) -> None:
        """Body-frame velocity setpoint (the executive has clipped it to the mission's limits); latest wins."""
        self._advance()
        if self._uplink_lost():
            return
        self._command = Command(forward_m_s, right_m_s, down_m_s, yaw_rate_rad_s)
        self._command_s = self._clock.now()

    def telemetry(self) -> Telemetry:
        """The latest telemetry snapshot (60 Hz) to arrive, with the age of the link: that of the snapshot, or
        the drone's own count of the silence from the ground if that is longer."""
        self._advance()
        now_s = self._clock.now()
        snapshot = self._arrived_telemetry(now_s)
        link_age_s = max(now_s - snapshot.time_s, self._uplink_silence_s(now_s))
        return Telemetry(**{**vars(snapshot), "link_age_s": max(0.0, link_age_s)})  # replace(), without its field walk

    def frame(self) -> Frame | None:
        """The latest camera frame, or None before the first exposure."""
        self._advance()
        if self._exposure is not None and (self._frame is None or self._frame.seq != self._exposure.seq):
            self._frame = self._render(self._exposure)
        return self._frame

    def messages(self) -> list[str]:
        """The injected faults that started or ended since the last call, as the flight's events say them."""
        self._advance()
        flight_s = self._flight_s(self._clock.now())
        return [] if flight_s is None else self._fault_log.events_until(flight_s)

    @property
    def plugin_faults(self) -> PluginFaults:
        """The hook wrapper that makes the recognition plugin fail as ``plugin_error``/``plugin_hang`` faults say."""
        return self._plugin_faults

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
            active_faults=self._active_fault_kinds(now_s),
        )

    # -------------------------------------------------------------------------------------- stepping

    def _advance(self) -> None:
        """Run the physics in fixed sub-steps up to the clock's time."""
        due = math.floor((self._clock.now() - self._start_s) / STEP_S + 1e-6)
        while self._steps < due:
            self._steps += 1
            self._step(self._start_s + self._steps * STEP_S)

    def _step(self, time_s: float) -> None:
        """One sub-step: faults, flight model, contacts, battery, sensors, camera."""
        flight_s = self._flight_s(time_s)
        command = self._autopilot_setpoint(self._command if time_s - self._command_s <= SETPOINT_TIMEOUT_S else HOLD)
        if self._uplink_silence_s(time_s) >= LINK_LOSS_LAND_S:
            self._body.land()
        self._estimator.bias_step_m_s = self._bias_step_m_s(flight_s)
        self._body.step(STEP_S, command, self._estimator.total_bias_m_s, self._push_m_s2(flight_s))
        self._check_contacts(time_s)
        self._sag_battery(flight_s)
        if self._body.motors_on:
            self._battery.drain(STEP_S, self._body.state.thrust_ratio())
            if self._battery.empty:
                self._crash(time_s, "battery empty")
        self._estimator.step(STEP_S)
        if self._steps % TELEMETRY_EVERY_STEPS == 0:
            self._publish(self._measure(time_s), flight_s)
        if time_s >= self._start_s + self._next_exposure * self._frame_period_s - 1e-9:
            self._expose(time_s)

    def _autopilot_setpoint(self, command: Command) -> Command:
        """The velocity the autopilot flies this sub-step: the command, or while holding or taking off (as PX4's
        take-off does), back towards where the hold began by the drone's own (biased) position estimate."""
        state, bias = self._body.state, self._estimator.total_bias_m_s
        (fx, fy), (rx, ry) = state.forward(), state.right()
        seen_x_m_s = state.vx_m_s + bias[0] * fx + bias[1] * rx
        seen_y_m_s = state.vy_m_s + bias[0] * fy + bias[1] * ry
        self._own_xy_m = (self._own_xy_m[0] + STEP_S * seen_x_m_s, self._own_xy_m[1] + STEP_S * seen_y_m_s)
        if command.kind != "hold" and self._body.mode is not FlightMode.TAKEOFF:  # a take-off holds its spot
            self._hold_at_m = None
            return command
        if self._hold_at_m is None:
            self._hold_at_m = self._own_xy_m
        away_x_m, away_y_m = self._own_xy_m[0] - self._hold_at_m[0], self._own_xy_m[1] - self._hold_at_m[1]
        return Command(-HOLD_GAIN_PER_S * (away_x_m * fx + away_y_m * fy), -HOLD_GAIN_PER_S * (away_x_m * rx + away_y_m * ry))

    # ---------------------------------------------------------------------------------------- faults

    def _flight_s(self, time_s: float) -> float | None:
        """Flight time at ``time_s``, or None before take-off."""
        return None if self._takeoff_s is None else time_s - self._takeoff_s

    def _uplink_lost(self) -> bool:
        """True while a command_link_loss fault keeps commands from reaching the drone."""
        return self._faults.active("command_link_loss", self._flight_s(self._clock.now())) is not None

    def _uplink_silence_s(self, time_s: float) -> float:
        """How long the drone has heard nothing from the ground (0 while the link works)."""
        flight_s = self._flight_s(time_s)
        lost = self._faults.active("command_link_loss", flight_s)
        return 0.0 if lost is None or flight_s is None else flight_s - lost.start_s

    def _bias_step_m_s(self, flight_s: float | None) -> tuple[float, float, float]:
        """The injected (forward, right, down) velocity-estimate bias: the sum of the active velocity_bias faults."""
        forward_m_s = right_m_s = 0.0
        for w in self._faults.covering("velocity_bias", flight_s):
            forward, right = w.forward_right()
            forward_m_s, right_m_s = forward_m_s + forward, right_m_s + right
        return forward_m_s, right_m_s, 0.0

    def _push_m_s2(self, flight_s: float | None) -> tuple[float, float]:
        """The world-frame (x, y) acceleration of the active gust faults."""
        x_m_s2 = y_m_s2 = 0.0
        for w in self._faults.covering("gust", flight_s):
            forward, right = w.forward_right()  # the take-off frame: forward is +y, right is +x
            x_m_s2, y_m_s2 = x_m_s2 + right, y_m_s2 + forward
        return x_m_s2, y_m_s2

    def _active_fault_kinds(self, time_s: float) -> tuple[str, ...]:
        """Kinds of the faults active at ``time_s`` (truth channel)."""
        flight_s = self._flight_s(time_s)
        return tuple(w.kind for w in self._faults.windows if flight_s is not None and w.covers(flight_s))

    def _sag_battery(self, flight_s: float | None) -> None:
        """Drop the charge by each battery_sag fault that struck since the last sub-step."""
        if flight_s is None:
            return
        for w in self._faults.onsets_between("battery_sag", self._sagged_until_s, flight_s):
            self._battery.sag(w.magnitude or 0.0)
        self._sagged_until_s = flight_s

    def _publish(self, telemetry: Telemetry, flight_s: float | None) -> None:
        """Send a snapshot down the link, unless a telemetry_freeze fault holds the link's picture still."""
        if self._faults.active("telemetry_freeze", flight_s) is None:
            self._telemetry = telemetry
            self._published.append(telemetry)

    def _arrived_telemetry(self, now_s: float) -> Telemetry:
        """The newest snapshot that has arrived: with a telemetry_delay fault, the newest one that old."""
        delay = self._faults.active("telemetry_delay", self._flight_s(now_s))
        if delay is None:
            return self._telemetry
        arrived = [t for t in self._published if t.time_s <= now_s - (delay.magnitude or 0.0)]
        return arrived[-1] if arrived else self._published[0]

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
        """Take the scheduled exposure, unless a frame_drop fault drops it; camera_blackout and torch_failure
        faults darken it."""
        flight_s = self._flight_s(time_s)
        if self._faults.active("frame_drop", flight_s) is None:
            blackout = self._faults.active("camera_blackout", flight_s) is not None
            torch_off = self._faults.active("torch_failure", flight_s) is not None
            self._exposure = _Exposure(self._next_exposure, time_s, self._pose(), blackout, torch_off)
        self._next_exposure += 1

    def _render(self, exposure: _Exposure) -> Frame:
        """Render an exposure; its noise depends only on the seed and the frame number."""
        sim = self._sim
        rng = np.random.default_rng([self._seed, CAMERA_STREAM, exposure.seq])
        if exposure.blackout:
            image = blackout_view(self._intrinsics, rng, sim.camera_noise)
        else:
            lighting = sim.lighting.model_copy(update={"torch_power": 0.0}) if exposure.torch_off else sim.lighting
            image = render_view(self._scene, exposure.pose, self._intrinsics, lighting, rng, sim.camera_noise)
        image, jpeg = jpeg_round_trip(image, sim.jpeg_quality)
        return Frame(image=image, time_s=exposure.time_s, seq=exposure.seq, intrinsics=self._intrinsics, jpeg=jpeg)
