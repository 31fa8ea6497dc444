"""A MAVLink multicopter on loopback, written with pymavlink, for testing the "mavlink" backend.

By default it behaves as ArduPilot Copter does out of the box (what the SITL runs in tests/test_sitl.py
showed): it sends only its 1 Hz HEARTBEAT until a ground station asks for messages
(MAV_CMD_SET_MESSAGE_INTERVAL or REQUEST_DATA_STREAM); it refuses to arm until its "EKF" is ready
(``ekf_ready_s`` after start, 1 s unless set; PX4's start is not modelled), answering COMMAND_ACK FAILED and then a STATUSTEXT with the reason, and
sends no LOCAL_POSITION_NED before then; and a second link (``second_link_port``) can switch its mode,
as a pilot's transmitter or another ground station would. As PX4 it streams without being asked.

It answers mode changes (GUIDED / LOITER / BRAKE / LAND, OFFBOARD / AUTO.LAND), arming, take-off and
land with COMMAND_ACK; flies the body-velocity setpoints it receives in GUIDED / OFFBOARD (recording each
with its arrival time) with a first-order lag; streams HEARTBEAT, SYS_STATUS, BATTERY_STATUS,
EXTENDED_SYS_STATE, ATTITUDE, LOCAL_POSITION_NED and a downward DISTANCE_SENSOR. It can drain its battery
fast, report no charge (``battery_pct=None``), refuse to arm with a pre-arm message, refuse every stream
request (``deny_streams``), and cut its link for a while (silent both ways). Like a real
autopilot it has a ground-station-loss failsafe: no GCS heartbeat for ``gcs_loss_s`` in the air -> hold
for ``failsafe_hold_s`` -> LAND; and, as both autopilots do, it holds when the setpoints stop in GUIDED /
OFFBOARD (logged, so a test can say the stream never lapsed). Its thread runs at 100 Hz and stops by
itself after ``max_life_s``.
"""

from __future__ import annotations

import math
import threading
import time
from collections import Counter
from dataclasses import dataclass, field

from pymavlink import mavutil

mavlink = mavutil.mavlink

ARDUPILOT_MODES = {"STABILIZE": 0, "GUIDED": 4, "LOITER": 5, "LAND": 9, "BRAKE": 17}
PX4_MODES = {"POSCTL": 3 << 16, "OFFBOARD": 6 << 16, "AUTO.LOITER": (4 << 16) | (3 << 24), "AUTO.LAND": (4 << 16) | (6 << 24)}
HOLDING_MODES = {"LOITER", "BRAKE", "AUTO.LOITER", "POSCTL"}
LANDING_MODES = {"LAND", "AUTO.LAND"}
STEP_S = 0.01
VELOCITY_LAG_S = 0.15
RANGE_OFFSET_M = 0.05
"""The rangefinder sits 5 cm above the ground when the vehicle stands on it."""
ARDUPILOT_SETPOINT_TIMEOUT_S = 3.0
PX4_OFFBOARD_LOSS_S = 0.5
NOT_READY_TEXT = "Arm: Need Position Estimate"
"""What ArduPilot Copter 4.7 says when asked to arm in GUIDED before its EKF uses GPS (seen in SITL)."""
EKF_READY_TEXT = "EKF3 IMU0 is using GPS"

STREAMED = {  # message -> default period (s) once streams are on
    "ATTITUDE": 0.05, "LOCAL_POSITION_NED": 0.05, "DISTANCE_SENSOR": 0.05,
    "SYS_STATUS": 0.5, "EXTENDED_SYS_STATE": 0.5, "BATTERY_STATUS": 1.0,
}
MESSAGE_NAMES = {getattr(mavlink, f"MAVLINK_MSG_ID_{name}"): name for name in [*STREAMED, "HEARTBEAT"]}


@dataclass(frozen=True)
class ReceivedSetpoint:
    """One SET_POSITION_TARGET_LOCAL_NED as the vehicle received it (time on ``time.monotonic()``)."""

    time_s: float
    frame: int
    type_mask: int
    vx: float
    vy: float
    vz: float
    yaw_rate: float


def received_setpoint(msg, now_s: float) -> ReceivedSetpoint:
    """A SET_POSITION_TARGET_LOCAL_NED message as recorded."""
    return ReceivedSetpoint(now_s, msg.coordinate_frame, msg.type_mask, msg.vx, msg.vy, msg.vz, msg.yaw_rate)


@dataclass
class Body:
    """Position (NED, m), velocity (NED, m/s) and heading of the vehicle."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    vz: float = 0.0
    yaw: float = 0.0

    @property
    def height_m(self) -> float:
        """Height above the ground (NED z is down)."""
        return -self.z


@dataclass
class Record:
    """What the vehicle saw of the ground station, for the tests to check."""

    setpoints: list[ReceivedSetpoint] = field(default_factory=list)
    gcs_heartbeats: list[float] = field(default_factory=list)
    heartbeats_sent: list[float] = field(default_factory=list)
    commands: list[tuple[float, int, tuple[float, ...]]] = field(default_factory=list)
    events: list[tuple[float, str]] = field(default_factory=list)
    dropped: Counter = field(default_factory=Counter)
    dropped_setpoints: list[ReceivedSetpoint] = field(default_factory=list)


class LoopbackVehicle:
    """The vehicle; ``start()`` it before connecting the adapter to ``udpin:127.0.0.1:<gcs_port>``."""

    def __init__(
        self, gcs_port: int, autopilot: str = "ardupilot", battery_pct: float | None = 100.0, drain_pct_per_s: float = 0.0,
        deny_arming: str | None = None, gcs_loss_s: float = 2.5, failsafe_hold_s: float = 1.0,
        climb_m_s: float = 2.0, land_m_s: float = 1.5, stream_hz: float = 20.0, max_life_s: float = 60.0,
        ekf_ready_s: float | None = None, streams_on_request: bool | None = None, second_link_port: int | None = None,
        deny_streams: bool = False,
    ) -> None:
        self.px4 = autopilot == "px4"
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{gcs_port}", source_system=1, source_component=1)
        self.second = (
            mavutil.mavlink_connection(f"udpin:127.0.0.1:{second_link_port}", source_system=1, source_component=1)
            if second_link_port is not None else None
        )
        self.battery_pct = battery_pct if battery_pct is not None else 100.0
        self.drain_pct_per_s = drain_pct_per_s
        self.deny_arming = deny_arming
        self.gcs_loss_s = gcs_loss_s
        self.failsafe_hold_s = failsafe_hold_s
        self.climb_m_s = climb_m_s
        self.land_m_s = land_m_s
        self.max_life_s = max_life_s
        self.ekf_ready_s = ekf_ready_s if ekf_ready_s is not None else 1.0
        self.deny_streams = deny_streams
        self.battery_known = battery_pct is not None
        on_request = not self.px4 if streams_on_request is None else streams_on_request
        self.periods_s: dict[str, float] = {"HEARTBEAT": 1.0}
        if not on_request:
            self.periods_s.update({name: 1.0 / stream_hz if period_s < 0.1 else period_s for name, period_s in STREAMED.items()})
        self.record = Record()
        self.body = Body()
        self.armed = False
        self.ekf_ready = self.px4  # PX4's start-up is not modelled
        self.mode = "POSCTL" if self.px4 else "STABILIZE"
        self.control = "idle"  # idle | takeoff | velocity | hold | land
        self.takeoff_target_m = 0.0
        self.target_body = (0.0, 0.0, 0.0, 0.0)
        self.last_setpoint_s = -math.inf
        self.stream_start_s = -math.inf
        self.last_gcs_heartbeat_s = -math.inf
        self.failsafe_since_s: float | None = None
        self.cut_until_s = -math.inf
        self._start_s = time.monotonic()
        self._next_send_s: dict[str, float] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="loopback-vehicle", daemon=True)

    # --------------------------------------------------------------------------------------- control

    def start(self) -> "LoopbackVehicle":
        """Start streaming and answering."""
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the thread and close the sockets."""
        self._stop.set()
        self._thread.join(2.0)
        self.conn.close()
        if self.second is not None:
            self.second.close()

    def cut_link(self, seconds: float) -> None:
        """Go silent both ways for ``seconds``: nothing sent, everything received dropped (and counted)."""
        self.cut_until_s = time.monotonic() + seconds
        self._event(f"link cut for {seconds:g} s")

    def link_cut(self) -> bool:
        """True while the link is cut."""
        return time.monotonic() < self.cut_until_s

    def events(self) -> list[str]:
        """The vehicle's events in order, without their times."""
        return [what for _t, what in list(self.record.events)]

    # ------------------------------------------------------------------------------------------ loop

    def _run(self) -> None:
        next_s = time.monotonic()
        while not self._stop.is_set() and time.monotonic() - self._start_s < self.max_life_s:
            now_s = time.monotonic()
            self._receive_all(now_s)
            self._step(now_s)
            if not self.link_cut():
                self._stream(now_s)
            next_s += STEP_S
            self._stop.wait(max(0.0, next_s - time.monotonic()))

    def _receive_all(self, now_s: float) -> None:
        while (msg := self.conn.recv_match(blocking=False)) is not None:
            if msg.get_type() == "BAD_DATA":
                continue
            if self.link_cut():
                self.record.dropped[msg.get_type()] += 1
                if msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
                    self.record.dropped_setpoints.append(received_setpoint(msg, now_s))
                continue
            self._handle(msg, now_s)
        while self.second is not None and (msg := self.second.recv_match(blocking=False)) is not None:
            if msg.get_type() == "COMMAND_LONG" and msg.command == mavlink.MAV_CMD_DO_SET_MODE:
                result = self._set_mode((msg.param1, msg.param2, msg.param3), now_s, "second link")
                self.second.mav.command_ack_send(msg.command, result)

    def _handle(self, msg, now_s: float) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT" and msg.type == mavlink.MAV_TYPE_GCS:
            self.last_gcs_heartbeat_s = now_s
            self.record.gcs_heartbeats.append(now_s)
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            self._on_setpoint(msg, now_s)
        elif kind == "REQUEST_DATA_STREAM":
            self._request_all_streams(msg.req_message_rate if msg.start_stop else 0.0)
        elif kind == "COMMAND_LONG":
            params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
            self.record.commands.append((now_s, msg.command, params))
            result = self._on_command(msg.command, params, now_s)
            self._ack(msg.command, result)
            if result == mavlink.MAV_RESULT_FAILED and msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                self._status_text(mavlink.MAV_SEVERITY_CRITICAL, self._arming_refusal())  # after the ACK, as ArduPilot does

    def _on_setpoint(self, msg, now_s: float) -> None:
        self.record.setpoints.append(received_setpoint(msg, now_s))
        if now_s - self.last_setpoint_s > PX4_OFFBOARD_LOSS_S:
            self.stream_start_s = now_s
        self.last_setpoint_s = now_s
        if self._accepts_setpoints():
            self.target_body = (msg.vx, msg.vy, msg.vz, msg.yaw_rate)
            self.control = "velocity"

    def _accepts_setpoints(self) -> bool:
        if not self.armed or self.failsafe_since_s is not None:
            return False
        if self.px4:
            return self.mode == "OFFBOARD"
        return self.mode == "GUIDED" and self.control in ("velocity", "hold")

    # -------------------------------------------------------------------------------------- commands

    def _on_command(self, command: int, p: tuple[float, ...], now_s: float) -> int:
        """The MAV_RESULT of one command, with its effect."""
        if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._set_interval(int(p[0]), p[1])
        if command == mavlink.MAV_CMD_DO_SET_MODE:
            return self._set_mode(p, now_s, "ground station")
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._arm(p[0] == 1.0) if p[1] != 21196 else self._force_disarm()
        if command == mavlink.MAV_CMD_NAV_TAKEOFF and not self.px4:
            if not (self.armed and self.mode == "GUIDED" and self.body.height_m < 0.05):
                return mavlink.MAV_RESULT_FAILED
            self.control, self.takeoff_target_m = "takeoff", p[6]
            self._event(f"take-off to {p[6]:g} m")
            return mavlink.MAV_RESULT_ACCEPTED
        if command == mavlink.MAV_CMD_NAV_LAND:
            if not self.armed:
                return mavlink.MAV_RESULT_DENIED
            self._land("land command")
            return mavlink.MAV_RESULT_ACCEPTED
        return mavlink.MAV_RESULT_UNSUPPORTED

    def _set_interval(self, message_id: int, interval_us: float) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL: -1 stops a message, 0 restores its default rate."""
        name = MESSAGE_NAMES.get(message_id)
        if name is None or self.deny_streams:
            return mavlink.MAV_RESULT_DENIED
        if interval_us < 0:
            self.periods_s.pop(name, None)
        else:
            self.periods_s[name] = interval_us / 1e6 if interval_us > 0 else STREAMED.get(name, 1.0)
        return mavlink.MAV_RESULT_ACCEPTED

    def _request_all_streams(self, rate_hz: float) -> None:
        """REQUEST_DATA_STREAM (MAV_DATA_STREAM_ALL): every streamed message at ``rate_hz``, or none at 0."""
        if self.deny_streams:
            return
        for name in STREAMED:
            if rate_hz > 0:
                self.periods_s[name] = 1.0 / rate_hz
            else:
                self.periods_s.pop(name, None)

    def _set_mode(self, p: tuple[float, ...], now_s: float, source: str) -> int:
        if self.px4:
            wanted = {name: mode for mode, name in PX4_MODES.items()}.get(int(p[1]) << 16 | int(p[2]) << 24)
            streaming_s = now_s - self.stream_start_s if now_s - self.last_setpoint_s < PX4_OFFBOARD_LOSS_S else 0.0
            if wanted is None:
                return mavlink.MAV_RESULT_UNSUPPORTED
            if wanted == "OFFBOARD" and streaming_s < 1.0:
                self._event("OFFBOARD refused: no setpoint stream")
                return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        else:
            wanted = {mode: name for name, mode in ARDUPILOT_MODES.items()}.get(int(p[1]))
            if wanted is None:
                return mavlink.MAV_RESULT_UNSUPPORTED
        self.mode = wanted
        self._event(f"mode {wanted}" + ("" if source == "ground station" else f" from the {source}"))
        if wanted in LANDING_MODES:
            self._land(f"{wanted} mode")
        elif wanted in HOLDING_MODES and self.control in ("velocity", "takeoff"):
            self.control = "hold"
        return mavlink.MAV_RESULT_ACCEPTED

    def _arming_refusal(self) -> str:
        return self.deny_arming or NOT_READY_TEXT

    def _arm(self, arm: bool) -> int:
        if not arm:
            if self.body.height_m > 0.05:
                return mavlink.MAV_RESULT_DENIED
            self._disarm("disarmed")
            return mavlink.MAV_RESULT_ACCEPTED
        if self.deny_arming or not self.ekf_ready:
            self._event(f"arming refused: {self._arming_refusal()}")
            return mavlink.MAV_RESULT_FAILED
        self.armed = True
        self._event("armed")
        return mavlink.MAV_RESULT_ACCEPTED

    def _force_disarm(self) -> int:
        self.body.z = 0.0
        self.body.vx = self.body.vy = self.body.vz = 0.0
        self._disarm("force disarmed")
        return mavlink.MAV_RESULT_ACCEPTED

    def _disarm(self, what: str) -> None:
        self.armed = False
        self.control = "idle"
        self.failsafe_since_s = None
        self._event(what)

    def _land(self, why: str) -> None:
        self.mode = "AUTO.LAND" if self.px4 else "LAND"
        if self.control != "land":
            self.control = "land"
            self._event(f"landing ({why})")

    def _ack(self, command: int, result: int) -> None:
        if not self.link_cut():
            self.conn.mav.command_ack_send(command, result)

    def _status_text(self, severity: int, text: str) -> None:
        if not self.link_cut():
            self.conn.mav.statustext_send(severity, text.encode())

    def _event(self, what: str) -> None:
        self.record.events.append((time.monotonic(), what))

    # --------------------------------------------------------------------------------------- physics

    def _step(self, now_s: float) -> None:
        if not self.ekf_ready and now_s - self._start_s >= self.ekf_ready_s:
            self.ekf_ready = True
            self._event("EKF ready")
            self._status_text(mavlink.MAV_SEVERITY_INFO, EKF_READY_TEXT)
        if self.armed:
            self.battery_pct = max(0.0, self.battery_pct - self.drain_pct_per_s * STEP_S)
            self._failsafes(now_s)
        vx, vy, vz, yaw_rate = self._target_ned(now_s)
        b = self.body
        k = min(1.0, STEP_S / VELOCITY_LAG_S)
        b.vx += k * (vx - b.vx)
        b.vy += k * (vy - b.vy)
        b.vz += k * (vz - b.vz)
        b.yaw = math.remainder(b.yaw + yaw_rate * STEP_S, math.tau)
        b.x, b.y, b.z = b.x + b.vx * STEP_S, b.y + b.vy * STEP_S, min(0.0, b.z + b.vz * STEP_S)
        if b.z >= 0.0:
            b.vz = min(b.vz, 0.0)
            if self.control == "land":
                self._disarm("landed and disarmed")

    def _failsafes(self, now_s: float) -> None:
        """Ground-station loss in the air: hold, then land (like FS_GCS_ENABLE / COM_OBL_RC_ACT)."""
        airborne = self.body.height_m > 0.05 and self.control != "land"
        gcs_lost = math.isfinite(self.last_gcs_heartbeat_s) and now_s - self.last_gcs_heartbeat_s > self.gcs_loss_s
        if airborne and self.failsafe_since_s is None and gcs_lost:  # armed once a ground station was heard
            self.failsafe_since_s = now_s
            self.control = "hold"
            self._event("ground station lost: holding")
        if self.failsafe_since_s is not None and now_s - self.failsafe_since_s > self.failsafe_hold_s and self.control != "land":
            self._land("ground station lost")
        if self.control == "velocity":
            timeout_s = PX4_OFFBOARD_LOSS_S if self.px4 else ARDUPILOT_SETPOINT_TIMEOUT_S
            if now_s - self.last_setpoint_s > timeout_s:
                self.control = "hold"
                self._event("setpoints stopped: holding")

    def _target_ned(self, now_s: float) -> tuple[float, float, float, float]:
        """The velocity (NED) and yaw rate the vehicle's controller is after."""
        if not self.armed:
            return 0.0, 0.0, 0.0, 0.0
        if self.control == "takeoff":
            if self.body.height_m >= self.takeoff_target_m:
                self.control = "hold"
                return 0.0, 0.0, 0.0, 0.0
            return 0.0, 0.0, -self.climb_m_s, 0.0
        if self.control == "land":
            return 0.0, 0.0, self.land_m_s, 0.0
        if self.control == "velocity":
            forward, right, down, yaw_rate = self.target_body
            c, s = math.cos(self.body.yaw), math.sin(self.body.yaw)
            return forward * c - right * s, forward * s + right * c, down, yaw_rate
        return 0.0, 0.0, 0.0, 0.0

    # ------------------------------------------------------------------------------------- telemetry

    def _due(self, name: str, now_s: float) -> bool:
        period_s = self.periods_s.get(name)
        if period_s is None or now_s < self._next_send_s.get(name, 0.0):
            return False
        self._next_send_s[name] = now_s + period_s
        return True

    def _stream(self, now_s: float) -> None:
        """Send each message whose period is due (ArduPilot sends no LOCAL_POSITION_NED before its EKF has a position)."""
        mav, b = self.conn.mav, self.body
        boot_ms = int(1000 * (now_s - self._start_s))
        if self._due("HEARTBEAT", now_s):
            mav.heartbeat_send(*self._heartbeat_fields())
            self.record.heartbeats_sent.append(now_s)
        if self._due("ATTITUDE", now_s):
            mav.attitude_send(boot_ms, 0.0, 0.0, b.yaw, 0.0, 0.0, 0.0)
        if self._due("LOCAL_POSITION_NED", now_s) and (self.ekf_ready or self.px4):
            mav.local_position_ned_send(boot_ms, b.x, b.y, b.z, b.vx, b.vy, b.vz)
        if self._due("DISTANCE_SENSOR", now_s):
            distance_cm = int(round(100 * (b.height_m + RANGE_OFFSET_M)))
            mav.distance_sensor_send(boot_ms, 2, 800, distance_cm, 0, 0, mavlink.MAV_SENSOR_ROTATION_PITCH_270, 0)
        remaining = int(round(self.battery_pct)) if self.battery_known else -1
        if self._due("SYS_STATUS", now_s):
            mav.sys_status_send(0, 0, 0, 0, 11100 + 30 * remaining, 1000, remaining, 0, 0, 0, 0, 0, 0)
        if self._due("EXTENDED_SYS_STATE", now_s):
            mav.extended_sys_state_send(0, self._landed_state())
        if self._due("BATTERY_STATUS", now_s):
            mav.battery_status_send(0, 0, 0, 2500, [3900] * 3 + [65535] * 7, 1000, -1, -1, remaining)

    def _heartbeat_fields(self) -> tuple[int, int, int, int, int]:
        base_mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        modes = PX4_MODES if self.px4 else ARDUPILOT_MODES
        autopilot = mavlink.MAV_AUTOPILOT_PX4 if self.px4 else mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        state = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        return mavlink.MAV_TYPE_QUADROTOR, autopilot, base_mode, modes[self.mode], state

    def _landed_state(self) -> int:
        if self.control == "takeoff":
            return mavlink.MAV_LANDED_STATE_TAKEOFF
        if not self.armed or (self.body.height_m < 0.02 and self.body.vz > -0.05):
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        if self.control == "land":
            return mavlink.MAV_LANDED_STATE_LANDING
        return mavlink.MAV_LANDED_STATE_IN_AIR
