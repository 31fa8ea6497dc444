"""MavlinkDrone: a PX4 or ArduPilot multicopter over MAVLink (pymavlink) behind ``mission.drone.Drone``.

Two named threads own the link once ``connect()`` has found the vehicle: ``mavlink-rx`` reads every
message into ``VehicleState``; ``mavlink-tx`` sends the ground-station heartbeat (1 Hz), asks again for
any stream that does not come, advances the current command procedure, and, while the adapter has the
vehicle (from the end of its take-off to the landing, in the mode it set), re-sends the body-velocity
setpoint at ``SETPOINT_RATE_HZ`` (the executive's latest, or zero velocity once the executive has been
silent for ``SETPOINT_TIMEOUT_S``). The executive's calls only swap shared state under a lock, so they
never wait for the radio: with the link gone the adapter keeps sending hold setpoints,
``telemetry().link_age_s`` grows, nothing blocks.

What the vehicle says (its warnings, its refusals, a mode change nobody here asked for) is queued for
the executive in the vehicle's own words (``messages()``).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Mapping
from typing import Any

from mission.api import CameraFactory, Clock, Command, Frame, Mission, Refusal, Takeover, Telemetry, VehiclePose
from plugins.mavlink.protocol import (
    AUTOPILOTS,
    FORCE_DISARM_MAGIC,
    GCS_COMPONENT_ID,
    GCS_SYSTEM_ID,
    MAV_AUTOPILOT_INVALID,
    MAV_CMD_COMPONENT_ARM_DISARM,
    MAV_CMD_DO_SET_MODE,
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_SET_MESSAGE_INTERVAL,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_SEVERITY_WARNING,
    MAV_STATE_ACTIVE,
    MAV_TYPE_GCS,
    MESSAGE_IDS,
    TELEMETRY_RATES_HZ,
    VELOCITY_YAW_RATE_TYPE_MASK,
    Autopilot,
)
from plugins.mavlink.state import Ack, VehicleState
from plugins.mavlink.steps import DONE, WAITING, CommandStep, Step, StreamMode, WaitStep
from plugins.real_drone import (
    HOLD,
    LinkThreads,
    MessageQueue,
    SetpointWatchdog,
    ThreadedCamera,
    Worker,
    float_option,
    import_extra,
    open_camera,
    parse_uri,
)

log = logging.getLogger("ropescout.drones.mavlink")

DEFAULT_ADDRESS = "udpin:0.0.0.0:14550"
DEFAULT_OPTIONS = {"camera": "", "takeoff_m": "1.0", "heartbeat_timeout_s": "10", "baud": "57600"}
SETPOINT_RATE_HZ = 20.0
GCS_HEARTBEAT_PERIOD_S = 1.0
RECEIVE_TIMEOUT_S = 0.05
STREAM_REQUEST_PERIOD_S = 1.0
"""How often a stream that does not come is asked for again (while connecting, and in flight after a reboot)."""
PX4_STREAM_BEFORE_OFFBOARD_S = 1.0
"""PX4 accepts OFFBOARD only after setpoints have streamed for more than a second."""
TAKEOFF_TIMEOUT_S = 30.0
TAKEOVER_REASON_WINDOW_S = 2.0
"""A warning the vehicle sent this long before it changed mode by itself is taken as its reason."""
TAKEOVER_REASON_WAIT_S = 0.5
"""ArduPilot sends its reason ("Battery Failsafe") with or just after the heartbeat that shows the new mode."""


def split_address(address: str, baud: int) -> tuple[str, int]:
    """pymavlink's device and baud rate for ``serial:/dev/ttyACM0:57600`` (or any pymavlink address)."""
    if address.startswith("serial:"):
        device, sep, rate = address[len("serial:"):].rpartition(":")
        if sep and rate.isdigit():
            return device, int(rate)
        return address[len("serial:"):], baud
    return address, baud


class MavlinkDrone:
    """A PX4 or ArduPilot vehicle flown in GUIDED / OFFBOARD with body-velocity setpoints."""

    def __init__(self, mission: Mission, clock: Clock, cameras: Mapping[str, CameraFactory] | None = None) -> None:
        self._mavutil: Any = import_extra("pymavlink.mavutil", "mavlink", "mavlink")
        uri = mission.drone.uri
        address, options = parse_uri(uri, "mavlink", DEFAULT_ADDRESS, DEFAULT_OPTIONS)
        self._device, self._baud = split_address(address, int(float_option(options, "baud", 1200, 4_000_000, uri)))
        self._takeoff_m = float_option(options, "takeoff_m", 0.3, 10.0, uri)
        self._heartbeat_timeout_s = float_option(options, "heartbeat_timeout_s", 0.1, 120.0, uri)
        self._mission = mission
        self._clock = clock
        self._camera: ThreadedCamera | None = (
            open_camera(options["camera"], mission, clock, "mavlink-camera", cameras or {}, self._vehicle_pose)
            if options["camera"] else None
        )
        self._lock = threading.Lock()
        self._state = VehicleState()
        self._messages = MessageQueue(clock)
        self._setpoint = SetpointWatchdog(clock)
        self._procedure: deque[Step] = deque()
        self._procedure_name = ""
        self._landing = False
        self._in_control = False
        """From the end of the adapter's take-off until disarmed: a mode it did not set is a takeover."""
        self._stream_on = False
        """From the end of the take-off until a landing is accepted: the setpoint stream runs."""
        self._foreign_mode: int | None = None
        """The mode of a takeover as soon as a heartbeat shows it: the setpoints stop at once."""
        self._foreign_since_s = -math.inf
        self._takeover: Takeover | None = None
        """The takeover told to the executive, once the vehicle has had ``TAKEOVER_REASON_WAIT_S`` to say why."""
        self._refusal: Refusal | None = None
        """Why the last take-off failed for good, in the vehicle's words."""
        self._streaming_since_s: float | None = None
        self._streams_asked_s = -math.inf
        self._conn: Any = None
        self._autopilot: Autopilot | None = None
        self._target = (1, 1)
        self._boot_s = clock.now()
        self._last_heartbeat_s = -math.inf
        self._threads = LinkThreads(
            Worker("mavlink-rx", 0.0, self._receive), Worker("mavlink-tx", 1.0 / SETPOINT_RATE_HZ, self._transmit), self._camera
        )

    # ------------------------------------------------------------------------------- Drone interface

    def connect(self) -> None:
        """Open the link, wait for the autopilot's heartbeat and a battery reading, start the threads."""
        try:
            self._conn = self._mavutil.mavlink_connection(
                self._device, baud=self._baud, source_system=GCS_SYSTEM_ID, source_component=GCS_COMPONENT_ID,
            )
        except Exception as exc:
            raise ConnectionError(f"cannot open the MAVLink link {self._device!r}: {exc}") from exc
        try:
            self._wait_for_vehicle()
        except ConnectionError:
            self._conn.close()
            raise
        self._threads.start()

    def close(self) -> None:
        """Stop the threads and close the link (the autopilot's own failsafe takes over if still flying)."""
        self._threads.stop()
        if self._conn is not None:
            self._conn.close()

    def takeoff(self) -> None:
        """Start the autopilot's take-off procedure (mode, arming, climb to ``takeoff_m``); returns at once."""
        with self._lock:
            if self._procedure_name == "take-off" or self._state.flying() or self._autopilot is None:
                return
            self._refusal = None
            self._landing = False
            self._foreign_mode, self._takeover = None, None
            self._state.mark_ground()
            self._start_procedure("take-off", self._takeoff_steps(self._autopilot))

    def land(self) -> None:
        """Send MAV_CMD_NAV_LAND until the vehicle accepts it or is down; hold meanwhile; returns at once."""
        with self._lock:
            if self._landing:
                return
            self._landing = True
            self._start_procedure("land", [CommandStep(
                "land", MAV_CMD_NAV_LAND, (0.0,) * 7, attempts=None, done_when=lambda: not self._state.flying(),
            )])

    def hold(self) -> None:
        """Zero velocity setpoint (refreshes the setpoint watchdog)."""
        self.set_velocity(0.0, 0.0, 0.0, 0.0)

    def emergency_stop(self) -> None:
        """Force-disarm (motors stop, in the air too), re-sent until the vehicle reports disarmed."""
        with self._lock:
            self._in_control = self._stream_on = False
            self._landing = True
            self._start_procedure("emergency stop", [CommandStep(
                "emergency stop", MAV_CMD_COMPONENT_ARM_DISARM, (0.0, float(FORCE_DISARM_MAGIC), 0, 0, 0, 0, 0),
                attempts=None, ack_timeout_s=0.2, done_when=lambda: not self._state.armed, stream="quiet",
            )])

    def set_velocity(self, forward_m_s: float, right_m_s: float, down_m_s: float, yaw_rate_rad_s: float) -> None:
        """Body-frame velocity setpoint within the mission's limits; latest wins (ignored once landing)."""
        if self._landing:
            return
        self._setpoint.set(Command(forward_m_s, right_m_s, down_m_s, yaw_rate_rad_s))

    def telemetry(self) -> Telemetry:
        """The latest telemetry; ``link_age_s`` is the time since the vehicle's last message; a takeover and a
        refused take-off (for good, or while the vehicle says it is not ready) as the vehicle said them."""
        with self._lock:
            return self._state.telemetry(self._clock.now(), takeover=self._takeover, refusal=self._current_refusal())

    def frame(self) -> Frame | None:
        """The latest frame of the optional camera (``;camera=SOURCE`` in the URI), or None."""
        return self._camera.latest() if self._camera is not None else None

    def messages(self) -> list[str]:
        """What the vehicle said since the last call, in its own words (each text once a minute at most)."""
        return self._messages.take()

    # --------------------------------------------------------------------------------- extra state

    @property
    def autopilot(self) -> Autopilot | None:
        """The autopilot found on connect."""
        return self._autopilot

    @property
    def takeoff_refusal(self) -> str | None:
        """Why the last take-off was refused or failed (arming denied, mode refused...), or None."""
        with self._lock:
            return self._refusal.reason if self._refusal is not None else None

    @property
    def takeover(self) -> Takeover | None:
        """Who has the vehicle when it is in a mode the adapter did not set (its failsafe, a pilot), or None."""
        with self._lock:
            return self._takeover

    # ------------------------------------------------------------------------------------ connecting

    def _wait_for_vehicle(self) -> None:
        """Read until an autopilot heartbeat and a battery reading have arrived, asking for the streams from
        the first heartbeat on (ArduPilot sends nothing else until asked) and heartbeating meanwhile."""
        deadline_s = time.monotonic() + self._heartbeat_timeout_s
        while time.monotonic() < deadline_s:
            if self._clock.now() - self._last_heartbeat_s >= GCS_HEARTBEAT_PERIOD_S:
                self._send_heartbeat()  # over udpout/tcp the vehicle only learns of us this way
            if self._autopilot is not None:
                self._request_missing_streams(self._clock.now())
            msg = self._conn.recv_match(blocking=True, timeout=0.1)
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            if self._autopilot is None:
                self._identify(msg)
            elif msg.get_srcSystem() == self._target[0]:
                self._state.handle(msg, self._clock.now(), self._target[1])
                if self._state.battery_fraction is not None:
                    return
        raise ConnectionError(self._no_vehicle_reason())

    def _no_vehicle_reason(self) -> str:
        """Why ``connect()`` gave up, as precisely as the messages that did (not) come tell."""
        if self._autopilot is None:
            return (f"no autopilot heartbeat on {self._device!r} within {self._heartbeat_timeout_s:g} s: "
                    "is the vehicle on, and the URI right (e.g. udpin:0.0.0.0:14550, tcp:HOST:5760, serial:/dev/ttyACM0:57600)?")
        vehicle = f"the {self._autopilot.name} vehicle on {self._device!r}"
        if self._state.battery_unknown:
            return (f"{vehicle} reports no battery charge (battery_remaining -1 in SYS_STATUS/BATTERY_STATUS): "
                    "configure its battery monitor and capacity; ropescout will not fly without one")
        seen = sorted(set(self._state.last_seen_s) - {"HEARTBEAT"})
        if not seen:
            return (f"{vehicle} sent only heartbeats in {self._heartbeat_timeout_s:g} s although asked for its telemetry "
                    "(MAV_CMD_SET_MESSAGE_INTERVAL): is the link one-way, or its stream rates locked?")
        return (f"{vehicle} sent no SYS_STATUS or BATTERY_STATUS in {self._heartbeat_timeout_s:g} s although asked "
                f"(it sent {', '.join(seen)}): configure its battery monitor; ropescout will not fly without one")

    def _identify(self, msg: Any) -> None:
        """Take the first autopilot heartbeat as the vehicle to fly; refuse autopilots we do not know."""
        if msg.get_type() != "HEARTBEAT" or msg.type == MAV_TYPE_GCS or msg.autopilot == MAV_AUTOPILOT_INVALID:
            return
        autopilot = AUTOPILOTS.get(msg.autopilot)
        if autopilot is None:
            raise ConnectionError(f"unsupported autopilot (MAV_AUTOPILOT {msg.autopilot}) on {self._device!r}; "
                                  "ropescout flies ArduPilot and PX4")
        self._autopilot = autopilot
        self._target = (msg.get_srcSystem(), msg.get_srcComponent())
        if self._device.startswith("udpin:"):
            self._last_heartbeat_s = -math.inf  # beat again now: the ones before had nowhere to go
        self._state.handle(msg, self._clock.now(), self._target[1])
        log.info("connected to %s system %d on %s", autopilot.name, self._target[0], self._device)

    def _request_missing_streams(self, now_s: float) -> None:
        """Ask for every stream the first time, then again for each that has not come within the request period."""
        if now_s - self._streams_asked_s < STREAM_REQUEST_PERIOD_S:
            return
        first = not math.isfinite(self._streams_asked_s)
        self._streams_asked_s = now_s
        for name, rate_hz in TELEMETRY_RATES_HZ.items():
            if first or now_s - self._state.last_seen_s.get(name, -math.inf) > max(STREAM_REQUEST_PERIOD_S, 2.0 / rate_hz):
                self.send_command(MAV_CMD_SET_MESSAGE_INTERVAL, (MESSAGE_IDS[name], 1e6 / rate_hz, 0, 0, 0, 0, 0), 0)

    # ----------------------------------------------------------------------------- link threads

    def _receive(self) -> None:
        """One read: a message from our vehicle goes into the state; its warnings and mode changes to the executive."""
        msg = self._conn.recv_match(blocking=True, timeout=RECEIVE_TIMEOUT_S)
        if msg is None or msg.get_type() == "BAD_DATA" or msg.get_srcSystem() != self._target[0]:
            return
        kind = msg.get_type()
        with self._lock:
            self._state.handle(msg, self._clock.now(), self._target[1])
            if kind == "STATUSTEXT" and self._state.status_texts and msg.severity <= MAV_SEVERITY_WARNING:
                self._messages.put(f"vehicle: {self._state.status_texts[-1].text}")
            elif kind == "HEARTBEAT" and msg.get_srcComponent() == self._target[1]:
                self._watch_mode()

    def _watch_mode(self) -> None:
        """Notice a mode the adapter did not set while it has the vehicle (call with the lock held)."""
        assert self._autopilot is not None
        mode, autopilot = self._state.custom_mode, self._autopilot
        if not self._in_control or mode is None:
            return
        if not self._state.armed:
            self._in_control = self._stream_on = False  # down and disarmed: nothing to take over any more
            return
        if mode == autopilot.control_custom_mode:
            if self._takeover is not None:
                self._messages.put(f"the vehicle is back in {autopilot.mode_name(mode)}: ropescout has control again")
            self._foreign_mode, self._takeover = None, None
        elif self._landing and mode in autopilot.land_custom_modes:
            self._foreign_mode, self._takeover = None, None  # the landing ropescout asked for (of a vehicle taken over, too)
        elif mode != self._foreign_mode:
            self._foreign_mode, self._foreign_since_s, self._takeover = mode, self._clock.now(), None
            log.warning("vehicle switched to %s", autopilot.mode_name(mode))
        self._settle_takeover(self._clock.now())

    def _settle_takeover(self, now_s: float) -> None:
        """Tell the executive of a takeover once the vehicle has had time to say why (call with the lock held)."""
        if self._foreign_mode is None or self._takeover is not None or now_s - self._foreign_since_s < TAKEOVER_REASON_WAIT_S:
            return
        assert self._autopilot is not None
        said = self._state.warnings_since(self._foreign_since_s - TAKEOVER_REASON_WINDOW_S)
        by = f"the vehicle said: {said}" if said else "the vehicle gave no reason: a pilot or another ground station"
        name = self._autopilot.mode_name(self._foreign_mode)
        self._takeover = Takeover(name, self._foreign_mode in self._autopilot.self_landing_modes, by)
        self._messages.put(f"the vehicle switched to {name} by itself, not asked by ropescout ({by})")

    def _transmit(self) -> None:
        """One tick of the sender: heartbeat when due, missing streams, the current procedure step, the setpoint."""
        now_s = self._clock.now()
        if now_s - self._last_heartbeat_s >= GCS_HEARTBEAT_PERIOD_S - 0.5 / SETPOINT_RATE_HZ:  # 1 Hz on average
            self._send_heartbeat()
        if now_s - self._state.last_message_s < STREAM_REQUEST_PERIOD_S:  # only to a vehicle that is there
            self._request_missing_streams(now_s)
        with self._lock:
            self._settle_takeover(now_s)
        stream = self._advance_procedure(now_s)
        command = self._stream_command(stream)
        if command is None:
            self._streaming_since_s = None
            return
        self._streaming_since_s = now_s if self._streaming_since_s is None else self._streaming_since_s
        self._send_setpoint(command, now_s)

    def _advance_procedure(self, now_s: float) -> StreamMode | None:
        """Run the current step; pop it when done, drop the procedure with its reason when it fails.

        Returns the step's stream mode, or None when no procedure runs."""
        with self._lock:
            step = self._procedure[0] if self._procedure else None
            name = self._procedure_name
        if step is None:
            return None
        outcome = step.run(self, now_s)
        with self._lock:
            if not self._procedure or self._procedure[0] is not step:
                return None  # replaced meanwhile (land during take-off)
            if outcome == DONE:
                self._procedure.popleft()
                if not self._procedure:
                    self._finish_procedure(name)
            elif outcome != WAITING:
                self._refusal = Refusal(name, f"{name} failed: {outcome}", final=True)
                self._procedure.clear()
                self._procedure_name = ""
                self._messages.put(self._refusal.reason)
                log.warning("%s", self._refusal.reason)
            return step.stream

    def _stream_command(self, stream: StreamMode | None) -> Command | None:
        """The setpoint to send this tick, or None to send none.

        Setpoints go from the end of the take-off until a landing is accepted, and never in a mode the adapter
        did not set; during the take-off as its step says (PX4 wants them before OFFBOARD; ArduPilot gets none)."""
        with self._lock:
            if self._foreign_mode is not None or stream == "quiet":
                return None
            if self._procedure_name != "take-off" and not self._stream_on:
                return None
            landing = self._procedure_name == "land"
        if landing:
            return HOLD  # until the vehicle has accepted the land command
        if stream == "climb" and not self._setpoint.fresh():
            return Command(down_m_s=-self._mission.drone.max_climb_m_s)
        return self._setpoint.current()

    # ------------------------------------------------------------------------------- procedures

    def _start_procedure(self, name: str, steps: list[Step]) -> None:
        """Replace whatever procedure runs (call with the lock held)."""
        self._procedure = deque(steps)
        self._procedure_name = name

    def _finish_procedure(self, name: str) -> None:
        """A procedure completed (lock held): the take-off hands the vehicle to the setpoints, a landing ends them."""
        self._procedure_name = ""
        self._stream_on = name == "take-off"
        self._in_control = self._in_control or self._stream_on
        log.info("%s done", name)

    def _takeoff_steps(self, autopilot: Autopilot) -> list[Step]:
        """Mode, arming and climb, in the order the autopilot wants them; refusals for want of readiness are retried."""
        mode_params = (float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), *autopilot.control_mode, 0, 0, 0, 0)
        px4 = not autopilot.takeoff_by_command
        stream: StreamMode = "setpoints" if px4 else "quiet"
        set_mode = CommandStep(f"{autopilot.control_mode_name} mode", MAV_CMD_DO_SET_MODE, mode_params,
                               stream=stream, retry_not_ready=True)
        arm = CommandStep("arming", MAV_CMD_COMPONENT_ARM_DISARM, (1.0, 0, 0, 0, 0, 0, 0), stream=stream, retry_not_ready=True)
        mode_and_arm: list[Step] = [arm, set_mode] if autopilot.arm_before_mode else [set_mode, arm]
        climb = f"climb to {self._takeoff_m:g} m"
        reached = lambda: self._state.height_m(self._clock.now()) >= 0.9 * self._takeoff_m  # noqa: E731
        if not px4:
            takeoff = (0, 0, 0, math.nan, 0, 0, self._takeoff_m)
            return [
                *mode_and_arm,
                CommandStep("take-off command", MAV_CMD_NAV_TAKEOFF, takeoff, stream="quiet"),
                WaitStep(climb, reached, TAKEOFF_TIMEOUT_S, stream="quiet"),
            ]
        streamed = lambda: self._streamed_s() > PX4_STREAM_BEFORE_OFFBOARD_S  # noqa: E731
        return [
            WaitStep("setpoint stream before OFFBOARD", streamed, 3 * PX4_STREAM_BEFORE_OFFBOARD_S),
            *mode_and_arm,
            WaitStep(climb, reached, TAKEOFF_TIMEOUT_S, stream="climb"),
        ]

    def _current_refusal(self) -> Refusal | None:
        """A take-off refused for good, or the vehicle's reason while its take-off waits for it to be ready (lock held)."""
        if self._refusal is not None:
            return self._refusal
        step = self._procedure[0] if self._procedure_name == "take-off" and self._procedure else None
        reason = step.not_ready_reason if isinstance(step, CommandStep) else None
        return Refusal("take-off", reason, final=False) if reason else None

    def _vehicle_pose(self) -> VehiclePose | None:
        """Where the vehicle's estimator says it is (for a camera source that renders from it), or None before it knows."""
        with self._lock:
            state = self._state
            if state.ned_position_m is None:
                return None
            north_m, east_m, down_m = state.ned_position_m
            return VehiclePose(state.position_s, north_m, east_m, down_m, state.roll_rad, state.pitch_rad, state.yaw_rad,
                               state.flying())

    def _streamed_s(self) -> float:
        since_s = self._streaming_since_s
        return 0.0 if since_s is None else self._clock.now() - since_s

    # ----------------------------------------------------------------------- StepLink and sending

    def ack_since(self, command: int, since_s: float) -> Ack | None:
        """The vehicle's answer to ``command`` if it came at or after ``since_s``."""
        with self._lock:
            ack = self._state.acks.get(command)
        return ack if ack is not None and ack.time_s >= since_s else None

    def warnings_since(self, since_s: float) -> str:
        """The vehicle's warnings since ``since_s`` (its reason for refusing, usually)."""
        with self._lock:
            return self._state.warnings_since(since_s)

    def notice(self, text: str) -> None:
        """Queue a message for the executive."""
        self._messages.put(text)

    def send_command(self, command: int, params: tuple[float, ...], confirmation: int) -> None:
        """COMMAND_LONG to the autopilot."""
        system, component = self._target
        self._conn.mav.command_long_send(system, component, command, confirmation, *params)

    def _send_heartbeat(self) -> None:
        self._conn.mav.heartbeat_send(MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, 0, 0, MAV_STATE_ACTIVE)
        self._last_heartbeat_s = self._clock.now()

    def _send_setpoint(self, command: Command, now_s: float) -> None:
        """SET_POSITION_TARGET_LOCAL_NED: body velocity and yaw rate in the autopilot's body frame."""
        assert self._autopilot is not None
        system, component = self._target
        time_boot_ms = int(1000 * (now_s - self._boot_s)) & 0xFFFFFFFF
        self._conn.mav.set_position_target_local_ned_send(
            time_boot_ms, system, component, self._autopilot.velocity_frame, VELOCITY_YAW_RATE_TYPE_MASK,
            0.0, 0.0, 0.0, command.forward_m_s, command.right_m_s, command.down_m_s, 0.0, 0.0, 0.0,
            0.0, command.yaw_rate_rad_s,
        )
