"""Flight model of the simulated drone: a quadrotor as a point mass with a velocity loop, drag and gusts.

The autopilot tracks a body-frame velocity setpoint with a PI loop on its own (biased) velocity estimate,
so it drifts with the estimate's bias as a real optical-flow drone does; the thrust it can tilt sideways is
limited by the mission's ``drone.max_tilt_deg`` (a_max = g tan(tilt)), and the thrust follows the command
with the attitude loop's lag. Roll and pitch follow from the thrust direction.
Wind in the shaft is an Ornstein-Uhlenbeck gust acceleration. Plain floats: this runs 120 times a second.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Iterable

import numpy as np

from mission.api import Command
from mission.sim.scene import Scene
from mission.sim.settings import Turbulence

GRAVITY_M_S2 = 9.81
THRUST_TO_WEIGHT = 1.7
"""The most thrust the motors give, in hovers: (T/W - 1) g is all the drone has against a downdraft (AirSim's
quadrotor has 1.7; ArduPilot's hover throttle is usually 0.2 to 0.6). At 1.2 a 1 m/s^2 RMS shaft's downdraft put
the drone on the floor from 1.8 m while it commanded a climb."""
VELOCITY_TAU_S = 0.2
"""Time constant of the velocity loop's proportional part."""
VELOCITY_INTEGRAL_PER_S2 = 6.0
"""Integral gain of the velocity loop. It integrates the gap to the ideal first-order response, so it
rejects gusts without making setpoint steps overshoot."""
ATTITUDE_TAU_S = 0.08
"""Lag of the thrust direction behind the velocity loop's command (the attitude loop)."""
YAW_RATE_TAU_S = 0.15
MAX_YAW_RATE_RAD_S = math.radians(100.0)
LINEAR_DRAG_PER_S = 0.25
QUADRATIC_DRAG_PER_M = 0.35
HOVER_HEIGHT_M = 1.0
TAKEOFF_CLIMB_M_S = 0.5
TAKEOFF_APPROACH_PER_S = 1.5
"""Near the hover height the take-off climb slows in proportion to the remaining height."""
TAKEOFF_DONE_M = 0.02
LANDING_DESCENT_M_S = 0.4
PROP_GUARD_RADIUS_M = 0.12
"""How far the prop guards reach from the drone's centre, horizontally: what touches a wall or a rope."""
CAMERA_AHEAD_M = 0.06
"""The front camera sits this far ahead of the centre, so the guards reach 6 cm past the lens."""
CRASH_SPEED_M_S = 1.0


class FlightMode(str, Enum):
    """What the drone is doing, as the flight model sees it."""

    GROUND = "on ground"
    TAKEOFF = "taking off"
    FLYING = "flying"
    LANDING = "landing"
    FALLING = "falling"
    """Motors cut in the air: it lands softly only if it hits the floor slower than CRASH_SPEED_M_S."""
    CRASHED = "crashed"


POWERED_MODES = (FlightMode.TAKEOFF, FlightMode.FLYING, FlightMode.LANDING)


@dataclass
class BodyState:
    """True state of the drone's body in the world frame (m, m/s, rad)."""

    x_m: float
    y_m: float
    z_m: float
    yaw_rad: float
    vx_m_s: float = 0.0
    vy_m_s: float = 0.0
    vz_m_s: float = 0.0
    yaw_rate_rad_s: float = 0.0
    thrust_x_m_s2: float = 0.0
    thrust_y_m_s2: float = 0.0
    thrust_z_m_s2: float = 0.0
    """Thrust acceleration beyond hover (sideways and upwards), as achieved by the attitude loop."""

    def forward(self) -> tuple[float, float]:
        return math.sin(self.yaw_rad), math.cos(self.yaw_rad)

    def right(self) -> tuple[float, float]:
        return math.cos(self.yaw_rad), -math.sin(self.yaw_rad)

    def body_velocity(self) -> tuple[float, float, float]:
        """(forward, right, down) velocity in m/s."""
        fx, fy = self.forward()
        rx, ry = self.right()
        return self.vx_m_s * fx + self.vy_m_s * fy, self.vx_m_s * rx + self.vy_m_s * ry, -self.vz_m_s

    def roll_pitch_rad(self) -> tuple[float, float]:
        """Attitude that points the thrust where it is: roll right to push right, nose down to push forward."""
        fx, fy = self.forward()
        rx, ry = self.right()
        lift = GRAVITY_M_S2 + self.thrust_z_m_s2
        push_forward = self.thrust_x_m_s2 * fx + self.thrust_y_m_s2 * fy
        push_right = self.thrust_x_m_s2 * rx + self.thrust_y_m_s2 * ry
        return math.atan2(push_right, lift), -math.atan2(push_forward, lift)

    def thrust_ratio(self) -> float:
        """Thrust over hover thrust."""
        return math.hypot(self.thrust_x_m_s2, self.thrust_y_m_s2, GRAVITY_M_S2 + self.thrust_z_m_s2) / GRAVITY_M_S2


class Gust:
    """Ornstein-Uhlenbeck gust acceleration, one independent process per axis (seeded)."""

    def __init__(self, turbulence: Turbulence, rng: np.random.Generator) -> None:
        self._rms_m_s2 = turbulence.gust_m_s2
        self._correlation_s = turbulence.correlation_s
        self._normals = NormalDraws(rng)
        self._factors: tuple[float, float, float] = (math.nan, 0.0, 0.0)
        """(dt_s, keep, kick) of the last step: the sub-step is fixed, so they are worked out once."""
        self.acceleration_m_s2 = (0.0, 0.0, 0.0)

    def step(self, dt_s: float) -> tuple[float, float, float]:
        """Advance by ``dt_s`` (exact discretisation) and return the gust acceleration."""
        if self._factors[0] != dt_s:
            keep = math.exp(-dt_s / self._correlation_s)
            self._factors = (dt_s, keep, self._rms_m_s2 * math.sqrt(1 - keep * keep))
        _, keep, kick = self._factors
        n0, n1, n2 = self._normals.take(3)
        gx, gy, gz = self.acceleration_m_s2
        self.acceleration_m_s2 = (keep * gx + kick * n0, keep * gy + kick * n1, keep * gz + kick * n2)
        return self.acceleration_m_s2


class NormalDraws:
    """Standard normal draws from a generator, fetched a block at a time: the same numbers in the same
    order as drawing them a few at a time, without a NumPy call per sub-step."""

    BLOCK = 3 * 512

    def __init__(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._block: list[float] = []
        self._next = 0

    def take(self, count: int) -> list[float]:
        """The next ``count`` draws."""
        end = self._next + count
        if end > len(self._block):
            self._block = self._block[self._next:] + self._rng.standard_normal(self.BLOCK).tolist()
            self._next, end = 0, count
        draws = self._block[self._next:end]
        self._next = end
        return draws


def _drag_m_s2(velocity_m_s: float, speed_m_s: float) -> float:
    """Drag deceleration on one axis: linear plus quadratic in the speed."""
    return -(LINEAR_DRAG_PER_S + QUADRATIC_DRAG_PER_M * speed_m_s) * velocity_m_s


class Quadrotor:
    """The flight model: modes, the velocity autopilot, and the physics of one fixed sub-step."""

    def __init__(self, state: BodyState, turbulence: Turbulence, rng: np.random.Generator, max_tilt_rad: float) -> None:
        self.state = state
        self.max_tilt_rad = max_tilt_rad
        self.mode = FlightMode.GROUND
        self._gust = Gust(turbulence, rng)
        self._reset_loop()

    @property
    def motors_on(self) -> bool:
        return self.mode in POWERED_MODES

    def takeoff(self) -> None:
        """Start climbing to the hover height (only from the ground)."""
        if self.mode is FlightMode.GROUND:
            self.mode = FlightMode.TAKEOFF
            self._reset_loop()

    def land(self) -> None:
        """Start descending where the drone is."""
        if self.mode in (FlightMode.TAKEOFF, FlightMode.FLYING):
            self.mode = FlightMode.LANDING

    def cut_motors(self) -> None:
        """Stop the motors: on the ground it stays there, in the air it falls."""
        if self.motors_on:
            self.mode = FlightMode.FALLING if self.state.z_m > 0 else FlightMode.GROUND
            self._zero_thrust()

    def crash(self) -> None:
        """The drone hit something: motors off, it drops."""
        self.mode = FlightMode.CRASHED
        self._zero_thrust()
        self.state.vx_m_s = self.state.vy_m_s = 0.0

    def step(self, dt_s: float, command: Command, velocity_bias_m_s: tuple[float, float, float],
             push_m_s2: tuple[float, float] = (0.0, 0.0)) -> None:
        """Advance the body by ``dt_s`` under ``command`` (used only while flying); the autopilot sees its
        velocity with ``velocity_bias_m_s`` (forward, right, down) added, as a real one does. ``push_m_s2`` is
        a world-frame (x, y) acceleration on top of the turbulence: an injected gust."""
        if self.mode is FlightMode.GROUND or (self.mode is FlightMode.CRASHED and self.state.z_m <= 0):
            return
        if self.mode is FlightMode.TAKEOFF and self.state.z_m >= HOVER_HEIGHT_M - TAKEOFF_DONE_M:
            self.mode = FlightMode.FLYING
        if self.motors_on:
            self._steer(dt_s, self._target_world_velocity(command), velocity_bias_m_s)
            gust_x, gust_y, gust_z = self._gust.step(dt_s)
            self._move(dt_s, (gust_x + push_m_s2[0], gust_y + push_m_s2[1], gust_z))
        else:
            self._move(dt_s, (push_m_s2[0], push_m_s2[1], 0.0))

    def floor_contact(self) -> bool:
        """True once, when the drone reaches the floor moving down; settles it there (crash if too fast)."""
        s = self.state
        if s.z_m > 0 or s.vz_m_s >= 0:
            return False
        if self.mode is FlightMode.TAKEOFF:
            s.z_m, s.vz_m_s = 0.0, 0.0
            return False
        hard = -s.vz_m_s > CRASH_SPEED_M_S and self.mode is not FlightMode.CRASHED
        self.mode = FlightMode.CRASHED if hard or self.mode is FlightMode.CRASHED else FlightMode.GROUND
        s.z_m, s.vx_m_s, s.vy_m_s, s.vz_m_s, s.yaw_rate_rad_s = 0.0, 0.0, 0.0, 0.0, 0.0
        self._zero_thrust()
        return hard

    def _zero_thrust(self) -> None:
        self.state.thrust_x_m_s2 = self.state.thrust_y_m_s2 = self.state.thrust_z_m_s2 = 0.0

    def _target_world_velocity(self, command: Command) -> tuple[float, float, float, float]:
        """World (vx, vy, vz) and yaw rate the autopilot aims for in the current mode."""
        if self.mode is FlightMode.LANDING:
            return 0.0, 0.0, -LANDING_DESCENT_M_S, 0.0
        fx, fy = self.state.forward()
        rx, ry = self.state.right()
        vx, vy = command.forward_m_s * fx + command.right_m_s * rx, command.forward_m_s * fy + command.right_m_s * ry
        if self.mode is FlightMode.TAKEOFF:  # its own climb; the horizontal setpoint is the drone's position hold
            return vx, vy, min(TAKEOFF_CLIMB_M_S, TAKEOFF_APPROACH_PER_S * (HOVER_HEIGHT_M - self.state.z_m)), 0.0
        return vx, vy, -command.down_m_s, command.yaw_rate_rad_s

    def _steer(self, dt_s: float, target: tuple[float, float, float, float], bias: tuple[float, float, float]) -> None:
        """The velocity loop (with drag feed-forward, tilt-limited) and the attitude loop's lag."""
        s = self.state
        fx, fy = s.forward()
        rx, ry = s.right()
        seen_vx = s.vx_m_s + bias[0] * fx + bias[1] * rx
        seen_vy = s.vy_m_s + bias[0] * fy + bias[1] * ry
        seen_vz = s.vz_m_s - bias[2]
        tx, ty, tz, yaw_rate = target
        target_speed = math.hypot(tx, ty, tz)
        limit = GRAVITY_M_S2 * math.tan(self.max_tilt_rad)
        ax, ay, az = (self._pi_m_s2(axis, wanted, seen, dt_s, limit) - _drag_m_s2(wanted, target_speed)
                      for axis, wanted, seen in ((0, tx, seen_vx), (1, ty, seen_vy), (2, tz, seen_vz)))
        sideways = math.hypot(ax, ay)
        if sideways > limit:
            ax, ay = ax * limit / sideways, ay * limit / sideways
        az = max(-GRAVITY_M_S2, min((THRUST_TO_WEIGHT - 1) * GRAVITY_M_S2, az))  # from motors idle to full thrust
        follow = dt_s / ATTITUDE_TAU_S
        s.thrust_x_m_s2 += (ax - s.thrust_x_m_s2) * follow
        s.thrust_y_m_s2 += (ay - s.thrust_y_m_s2) * follow
        s.thrust_z_m_s2 += (az - s.thrust_z_m_s2) * follow
        yaw_rate = max(-MAX_YAW_RATE_RAD_S, min(MAX_YAW_RATE_RAD_S, yaw_rate))
        s.yaw_rate_rad_s += (yaw_rate - s.yaw_rate_rad_s) * dt_s / YAW_RATE_TAU_S

    def _reset_loop(self) -> None:
        """Start the velocity loop afresh: no integral, the ideal response at rest."""
        self._integral_m = [0.0, 0.0, 0.0]
        self._ideal_m_s = [0.0, 0.0, 0.0]

    def _pi_m_s2(self, axis: int, wanted_m_s: float, seen_m_s: float, dt_s: float, limit_m_s2: float) -> float:
        """The velocity loop on one axis: proportional to the setpoint error, plus the integral of the gap to
        the ideal response (clamped to ``limit_m_s2``, no wind-up)."""
        self._ideal_m_s[axis] += (wanted_m_s - self._ideal_m_s[axis]) * dt_s / VELOCITY_TAU_S
        bound = limit_m_s2 / VELOCITY_INTEGRAL_PER_S2
        gap_m = self._integral_m[axis] + (self._ideal_m_s[axis] - seen_m_s) * dt_s
        self._integral_m[axis] = max(-bound, min(bound, gap_m))
        return (wanted_m_s - seen_m_s) / VELOCITY_TAU_S + VELOCITY_INTEGRAL_PER_S2 * self._integral_m[axis]

    def _move(self, dt_s: float, gust: tuple[float, float, float]) -> None:
        """Integrate thrust, gravity (when unpowered), drag and gust (semi-implicit Euler)."""
        s = self.state
        speed = math.hypot(s.vx_m_s, s.vy_m_s, s.vz_m_s)
        fall = 0.0 if self.motors_on else -GRAVITY_M_S2
        s.vx_m_s += (s.thrust_x_m_s2 + _drag_m_s2(s.vx_m_s, speed) + gust[0]) * dt_s
        s.vy_m_s += (s.thrust_y_m_s2 + _drag_m_s2(s.vy_m_s, speed) + gust[1]) * dt_s
        s.vz_m_s += (s.thrust_z_m_s2 + fall + _drag_m_s2(s.vz_m_s, speed) + gust[2]) * dt_s
        s.x_m += s.vx_m_s * dt_s
        s.y_m += s.vy_m_s * dt_s
        s.z_m += s.vz_m_s * dt_s
        s.yaw_rad = math.remainder(s.yaw_rad + s.yaw_rate_rad_s * dt_s, 2 * math.pi)


def obstacle_hit(scene: Scene, state: BodyState) -> str | None:
    """What the drone's prop guards touch (a wall or a rope), or None: the collision check.

    The guards are a disc of ``PROP_GUARD_RADIUS_M`` around the drone's centre, which lies ``CAMERA_AHEAD_M``
    behind the camera (the pose is the camera's): a wall touches them at their radius, a rope at its own
    radius (the local one: an under-size stretch is thinner) plus theirs. Straight ahead that is the rope's
    radius plus 6 cm from the lens; behind, 18 cm from the lens to the wall.
    """
    forward_x, forward_y = state.forward()
    centre_x_m, centre_y_m = state.x_m - CAMERA_AHEAD_M * forward_x, state.y_m - CAMERA_AHEAD_M * forward_y
    half_w = scene.shaft_width_m / 2
    walls = {
        "left wall": centre_x_m + half_w,
        "right wall": half_w - centre_x_m,
        "back wall": centre_y_m,
        "rope wall": scene.shaft_depth_m - centre_y_m,
    }
    for name, clearance_m in walls.items():
        if clearance_m < PROP_GUARD_RADIUS_M:
            return name
    if not scene.rope_bottom_m <= state.z_m <= scene.rope_top_m:
        return None
    if abs(centre_y_m - scene.rope_y_m) >= scene.nominal_radius_m + PROP_GUARD_RADIUS_M:
        return None  # farther from the rope plane than any rope reaches (no rope is thicker than nominal)
    for index, rope_x_m in enumerate(scene.rope_x_m):
        reach_m = scene.radius_m(index, state.z_m) + PROP_GUARD_RADIUS_M
        if math.hypot(centre_x_m - rope_x_m, centre_y_m - scene.rope_y_m) < reach_m:
            return f"rope {index}"
    return None


class StateEstimator:
    """The drone's own estimate of its motion: optical-flow velocity with a slowly drifting bias, and an
    ultrasound-like height, each with white noise (seeded)."""

    BIAS_RMS_M_S = (0.01, 0.01, 0.004)
    """Spread of the velocity bias (forward, right, down); it never exceeds twice this."""
    BIAS_CORRELATION_S = 30.0
    VELOCITY_NOISE_M_S = 0.01
    HEIGHT_NOISE_M = 0.006
    ATTITUDE_NOISE_RAD = math.radians(0.2)
    YAW_NOISE_RAD = math.radians(0.3)

    def __init__(self, rng: np.random.Generator) -> None:
        self._normals = NormalDraws(rng)
        self.velocity_bias_m_s = self._bounded(rms * n for rms, n in zip(self.BIAS_RMS_M_S, self._normals.take(3)))
        self.bias_step_m_s = (0.0, 0.0, 0.0)
        """An injected step (forward, right, down) on top of the drifting bias (the velocity_bias fault)."""
        self._factors: tuple[float, float, float] = (math.nan, 0.0, 0.0)
        """(dt_s, keep, spread) of the last step, worked out once for the fixed sub-step."""

    @property
    def total_bias_m_s(self) -> tuple[float, float, float]:
        """The bias the velocity estimate carries now: the drift plus any injected step."""
        (b0, b1, b2), (s0, s1, s2) = self.velocity_bias_m_s, self.bias_step_m_s
        return b0 + s0, b1 + s1, b2 + s2

    def step(self, dt_s: float) -> None:
        """Let the velocity bias drift (Ornstein-Uhlenbeck)."""
        if self._factors[0] != dt_s:
            keep = math.exp(-dt_s / self.BIAS_CORRELATION_S)
            self._factors = (dt_s, keep, math.sqrt(1 - keep * keep))
        _, keep, spread = self._factors
        n0, n1, n2 = self._normals.take(3)
        (b0, b1, b2), (r0, r1, r2) = self.velocity_bias_m_s, self.BIAS_RMS_M_S
        self.velocity_bias_m_s = self._bounded((keep * b0 + r0 * spread * n0, keep * b1 + r1 * spread * n1,
                                                keep * b2 + r2 * spread * n2))

    def _bounded(self, bias_m_s: Iterable[float]) -> tuple[float, float, float]:
        """The bias kept within twice its spread on each axis."""
        (b0, b1, b2), (r0, r1, r2) = bias_m_s, self.BIAS_RMS_M_S
        return max(-2 * r0, min(2 * r0, b0)), max(-2 * r1, min(2 * r1, b1)), max(-2 * r2, min(2 * r2, b2))

    def measure(self, state: BodyState) -> dict[str, float]:
        """One noisy reading of attitude, body velocity (forward, right, down) and height."""
        n = self._normals.take(7)
        roll, pitch = state.roll_pitch_rad()
        forward, right, down = state.body_velocity()
        bias = self.total_bias_m_s
        return {
            "roll_rad": roll + self.ATTITUDE_NOISE_RAD * n[0],
            "pitch_rad": pitch + self.ATTITUDE_NOISE_RAD * n[1],
            "yaw_rad": math.remainder(state.yaw_rad + self.YAW_NOISE_RAD * n[2], 2 * math.pi),
            "velocity_forward_m_s": forward + bias[0] + self.VELOCITY_NOISE_M_S * n[3],
            "velocity_right_m_s": right + bias[1] + self.VELOCITY_NOISE_M_S * n[4],
            "velocity_down_m_s": down + bias[2] + self.VELOCITY_NOISE_M_S * n[5],
            "height_m": state.z_m + self.HEIGHT_NOISE_M * n[6],
        }
