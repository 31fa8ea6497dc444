"""The "ardrone" drone backend: a Parrot AR.Drone 2.0 (the paper's drone) through its AT commands and navdata.

AT commands go as text over UDP to the drone's port 5556, several to a datagram, each with a rising
sequence number: ``AT*REF`` (take off, land, emergency), ``AT*PCMD`` (the sticks: roll, pitch, gaz, yaw
in [-1, 1], sent as the int32 bit patterns of their float32 values), ``AT*COMWDG`` (the keep-alive),
``AT*FTRIM`` and ``AT*CONFIG``. Navdata comes over UDP from port 5554 once we send it a datagram; the
adapter asks for the 15 Hz "demo" navdata (state word, battery, attitude, altitude, velocities).
Video (H.264 in PaVE frames over TCP 5555) needs ardrone-sdk's decoder (``ropescout[ardrone]``).

The forward sign: on the AR.Drone a *negative* pitch stick tilts the nose down and flies forward.
``set_stick`` takes the sticks as the drone does (pitch < 0 forward); ``set_velocity`` maps m/s onto
them (pitch = -forward / full stick), open loop: the stick sets a tilt, not a speed.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import select
import socket
import struct
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from mission import hookimpl
from mission.api import Clock, Command, DroneBackend, Frame, Mission, Refusal, Telemetry
from plugins.real_drone import (
    LinkThreads,
    SetpointWatchdog,
    ThreadedCamera,
    Worker,
    float_option,
    import_extra,
    parse_uri,
    rgb_to_bgr,
)

log = logging.getLogger("ropescout.drones.ardrone")

DEFAULT_ADDRESS = "192.168.1.1"
DEFAULT_OPTIONS = {
    "at_port": "5556", "navdata_port": "5554", "video_port": "5555", "video": "on", "connect_timeout_s": "5",
    "full_stick_vertical_m_s": "0.7", "full_stick_yaw_rad_s": "1.75",
}
"""Full-stick gaz and yaw are the AR.Drone 2.0's defaults (control:control_vz_max 700 mm/s, control:control_yaw)."""
COMMAND_RATE_HZ = 30.0
"""The paper's control loop rate; the SDK asks for a command at least every 30 ms to 2 s."""
COMWDG_PERIOD_S = 0.5
NAVDATA_SILENCE_S = 1.0
"""Navdata quiet this long: send the navdata port a datagram again (after a link loss the drone stops)."""
REF_BASE = 0x11540000
"""Bits 18, 20, 22, 24 and 28 of AT*REF are always set."""
REF_TAKEOFF = 1 << 9
REF_EMERGENCY = 1 << 8
NAVDATA_HEADER = 0x55667788
NAVDATA_DEMO_TAG = 0
NAVDATA_CHECKSUM_TAG = 0xFFFF
STATE_FLYING = 1 << 0
STATE_COMMAND_ACK = 1 << 6
STATE_COM_WATCHDOG = 1 << 30
STATE_ANGLES_OUT_OF_RANGE = 1 << 19
STATE_CUTOUT = 1 << 22
STATE_EMERGENCY = 1 << 31
TAKEOFF_TIMEOUT_S = 10.0
ACK_CONTROL_MODE = 5


def float_bits(value: float) -> int:
    """The int32 whose bits are the float32 ``value`` (how AT*PCMD carries its floats)."""
    return struct.unpack("<i", struct.pack("<f", value))[0]


def at(name: str, seq: int, *args: int | float | str) -> str:
    """One AT command: ``AT*NAME=seq,arg,...`` with floats as their bit patterns and strings quoted."""
    def encode(arg: int | float | str) -> str:
        if isinstance(arg, str):
            return f'"{arg}"'
        if isinstance(arg, float):
            return str(float_bits(arg))
        return str(arg)

    return f"AT*{name}=" + ",".join([str(seq), *map(encode, args)]) + "\r"


@dataclass(frozen=True)
class Sticks:
    """AT*PCMD's sticks in [-1, 1]: roll (> 0 right), pitch (< 0 forward), gaz (> 0 up), yaw (> 0 clockwise)."""

    roll: float = 0.0
    pitch: float = 0.0
    gaz: float = 0.0
    yaw: float = 0.0

    def clipped(self) -> "Sticks":
        """Each stick within [-1, 1]."""
        def clip(value: float) -> float:
            return max(-1.0, min(1.0, value))

        return Sticks(clip(self.roll), clip(self.pitch), clip(self.gaz), clip(self.yaw))

    def pcmd_args(self) -> tuple[int, float, float, float, float]:
        """AT*PCMD's arguments: flag 0 (the drone's own hover) for centred sticks, else 1 and the sticks."""
        if self == Sticks():
            return 0, 0.0, 0.0, 0.0, 0.0
        return 1, float(self.roll), float(self.pitch), float(self.gaz), float(self.yaw)


def sticks_for(command: Command, full_m_s: float, full_vertical_m_s: float, full_yaw_rad_s: float) -> Sticks:
    """The sticks for a body-velocity setpoint (forward flight is a negative pitch)."""
    return Sticks(
        roll=command.right_m_s / full_m_s,
        pitch=-command.forward_m_s / full_m_s,
        gaz=-command.down_m_s / full_vertical_m_s,
        yaw=command.yaw_rate_rad_s / full_yaw_rad_s,
    ).clipped()


@dataclass(frozen=True)
class Navdata:
    """One navdata packet: the state word and, in demo mode, the demo option (SDK units)."""

    state: int
    sequence: int
    ctrl_state: int | None = None
    battery_pct: float = 0.0
    theta_mdeg: float = 0.0
    phi_mdeg: float = 0.0
    psi_mdeg: float = 0.0
    altitude_mm: int = 0
    vx_mm_s: float = 0.0
    vy_mm_s: float = 0.0
    vz_mm_s: float = 0.0


def parse_navdata(packet: bytes) -> Navdata | None:
    """A navdata packet (header, options, checksum), or None if it is not one or its checksum is wrong."""
    if len(packet) < 16:
        return None
    header, state, sequence, _vision = struct.unpack_from("<IIII", packet)
    if header != NAVDATA_HEADER:
        return None
    demo: tuple[Any, ...] | None = None
    offset = 16
    while offset + 4 <= len(packet):
        tag, size = struct.unpack_from("<HH", packet, offset)
        if size < 4 or offset + size > len(packet):
            return None
        if tag == NAVDATA_CHECKSUM_TAG:
            if struct.unpack_from("<I", packet, offset + 4)[0] != sum(packet[:offset]) & 0xFFFFFFFF:
                return None
            break
        if tag == NAVDATA_DEMO_TAG and size >= 4 + 40:
            demo = struct.unpack_from("<IIfffifffI", packet, offset + 4)
        offset += size
    if demo is None:
        return Navdata(state, sequence)
    ctrl_state, battery, theta, phi, psi, altitude, vx, vy, vz, _frames = demo
    return Navdata(state, sequence, ctrl_state, float(battery), theta, phi, psi, altitude, vx, vy, vz)


def telemetry_from(navdata: Navdata | None, heard_s: float, now_s: float) -> Telemetry:
    """Telemetry from the latest navdata (angles millidegrees, altitude mm, velocities mm/s, as the SDK sends)."""
    n = navdata or Navdata(0, 0)
    flying = bool(n.state & STATE_FLYING)
    return Telemetry(
        time_s=heard_s if math.isfinite(heard_s) else now_s,
        armed=flying,
        flying=flying,
        roll_rad=math.radians(n.phi_mdeg / 1000),
        pitch_rad=math.radians(n.theta_mdeg / 1000),
        yaw_rad=math.radians(n.psi_mdeg / 1000),
        velocity_forward_m_s=n.vx_mm_s / 1000,
        velocity_right_m_s=n.vy_mm_s / 1000,
        velocity_down_m_s=-n.vz_mm_s / 1000,
        height_m=n.altitude_mm / 1000,
        battery_fraction=n.battery_pct / 100,
        link_age_s=max(0.0, now_s - heard_s),
        crashed=bool(n.state & STATE_EMERGENCY) and bool(n.state & (STATE_CUTOUT | STATE_ANGLES_OUT_OF_RANGE)),
    )


class PaVEReader:
    """The AR.Drone 2.0's video: PaVE-framed H.264 over TCP, decoded by ardrone-sdk (RGB, converted to BGR)."""

    def __init__(self, address: str, port: int, decoder: Any = None) -> None:
        if decoder is None:
            decoder = import_extra("ardrone.video", "ardrone", "ardrone").Decoder()
        self._decoder = decoder
        self._sock = socket.create_connection((address, port), timeout=2.0)
        self._sock.settimeout(1.0)

    def read(self) -> np.ndarray | None:
        """The next decoded frame, or None (a frame that does not decode yet, or a read timeout)."""
        try:
            packet = self._read_packet()
        except (TimeoutError, ConnectionError) as exc:
            log.debug("video: %s", exc)
            return None
        try:
            width, height, rgb = self._decoder.decode(packet)
        except Exception:  # a P-frame before the first I-frame, a damaged frame: wait for the next
            return None
        return rgb_to_bgr(np.frombuffer(rgb, np.uint8).reshape(height, width, 3))

    def _read_packet(self) -> bytes:
        """One PaVE packet: 'PaVE', version, codec, header size (u16), payload size (u32), ..., payload."""
        head = self._read_exactly(12)
        if head[:4] != b"PaVE":
            raise ConnectionError("video stream out of step (no PaVE signature)")
        header_size, payload_size = struct.unpack_from("<HI", head, 6)
        return head + self._read_exactly(header_size - 12 + payload_size)

    def _read_exactly(self, count: int) -> bytes:
        data = bytearray()
        while len(data) < count:
            chunk = self._sock.recv(count - len(data))
            if not chunk:
                raise ConnectionError("video connection closed")
            data += chunk
        return bytes(data)

    def close(self) -> None:
        """Close the video connection."""
        self._sock.close()


class ARDroneDrone:
    """An AR.Drone 2.0 behind ``mission.drone.Drone``, plus ``set_stick`` (its own command)."""

    def __init__(self, mission: Mission, clock: Clock, video_decoder: Any = None) -> None:
        uri = mission.drone.uri
        self._address, options = parse_uri(uri, "ardrone", DEFAULT_ADDRESS, DEFAULT_OPTIONS | {
            "full_stick_m_s": str(mission.drone.max_horizontal_m_s)})
        self._local_host = "127.0.0.1" if self._address.startswith("127.") else "0.0.0.0"
        self._at_port = int(float_option(options, "at_port", 1, 65535, uri))
        self._navdata_port = int(float_option(options, "navdata_port", 1, 65535, uri))
        video_port = int(float_option(options, "video_port", 1, 65535, uri))
        self._connect_timeout_s = float_option(options, "connect_timeout_s", 0.1, 60.0, uri)
        self._full_m_s = float_option(options, "full_stick_m_s", 0.05, 10.0, uri)
        self._full_vertical_m_s = float_option(options, "full_stick_vertical_m_s", 0.05, 2.0, uri)
        self._full_yaw_rad_s = float_option(options, "full_stick_yaw_rad_s", 0.1, 6.11, uri)
        if options["video"] not in ("on", "off"):
            raise ConnectionError(f"drone.uri {uri!r}: video must be on or off")
        self._mission = mission
        self._clock = clock
        self._camera = ThreadedCamera(
            "ardrone-video", lambda: PaVEReader(self._address, video_port, video_decoder), mission, clock,
        ) if options["video"] == "on" else None
        self._lock = threading.Lock()
        self._seq = 0
        self._navdata: Navdata | None = None
        self._heard_s = -math.inf
        self._setpoint = SetpointWatchdog(clock)
        self._ref: int | None = None  # the AT*REF being repeated, if any
        self._ref_until: str | None = None  # "flying" | "landed" | "emergency": when to stop repeating it
        self._ref_deadline_s = math.inf
        self._refusal: str | None = None
        self._stopped = False
        self._config_due = False
        self._ftrim_due = False
        self._next_comwdg_s = -math.inf
        self._at_sock: socket.socket | None = None
        self._nav_sock: socket.socket | None = None
        self._threads = LinkThreads(
            Worker("ardrone-rx", 0.0, self._receive), Worker("ardrone-tx", 1.0 / COMMAND_RATE_HZ, self._transmit), self._camera
        )

    # ------------------------------------------------------------------------------- Drone interface

    def connect(self) -> None:
        """Ask for demo navdata and wait for it (the battery level), then start the threads."""
        try:
            self._at_sock = self._bind()
            self._nav_sock = self._bind()
        except OSError as exc:
            self.close()
            raise ConnectionError(f"cannot open sockets on {self._local_host}: {exc}") from exc
        deadline_s = time.monotonic() + self._connect_timeout_s
        while time.monotonic() < deadline_s and (self._navdata is None or self._navdata.ctrl_state is None):
            self._wake_navdata()
            self._send_now(self._navdata_config())  # no thread sends yet
            self._read_navdata(0.25)
        if self._navdata is None or self._navdata.ctrl_state is None:
            self.close()
            raise ConnectionError(f"no navdata from the AR.Drone at {self._address}:{self._navdata_port} within "
                                  f"{self._connect_timeout_s:g} s: joined its Wi-Fi (ardrone2_xxxxxx)?")
        self._threads.start()

    def close(self) -> None:
        """Stop the threads and close the sockets (the drone hovers, then lands, on its own)."""
        self._threads.stop()
        for sock in (self._at_sock, self._nav_sock):
            if sock is not None:
                sock.close()

    def takeoff(self) -> None:
        """Flat-trim, then repeat AT*REF take-off until the navdata says flying; returns at once."""
        with self._lock:
            state = self._navdata.state if self._navdata else 0
            if state & STATE_EMERGENCY:
                self._refusal = "take-off refused: the AR.Drone is in emergency mode (check it, then reset it)"
                log.warning("%s", self._refusal)
                return
            if state & STATE_FLYING or self._ref_until == "flying":
                return
            self._refusal = None
            self._stopped = False
            self._ftrim_due = True
            self._repeat_ref(REF_BASE | REF_TAKEOFF, "flying", TAKEOFF_TIMEOUT_S)

    def land(self) -> None:
        """Repeat AT*REF land until the navdata says landed; returns at once."""
        with self._lock:
            if self._ref_until != "landed" and not self._stopped:
                self._repeat_ref(REF_BASE, "landed", math.inf)

    def hold(self) -> None:
        """Centred sticks: the drone's own hover (refreshes the setpoint watchdog)."""
        self.set_velocity(0.0, 0.0, 0.0, 0.0)

    def emergency_stop(self) -> None:
        """AT*REF with the emergency bit (motors stop) until the navdata shows the emergency state; no sticks after."""
        with self._lock:
            self._stopped = True
            self._repeat_ref(REF_BASE | REF_EMERGENCY, "emergency", 2.0)

    def set_velocity(self, forward_m_s: float, right_m_s: float, down_m_s: float, yaw_rate_rad_s: float) -> None:
        """Body-frame velocity setpoint within the mission's limits, mapped onto the sticks (forward = negative
        pitch); latest wins."""
        self._setpoint.set(Command(forward_m_s, right_m_s, down_m_s, yaw_rate_rad_s))

    def set_stick(self, roll: float, pitch: float, vz: float, yaw_rate: float) -> None:
        """The AR.Drone's own command: sticks in [-1, 1], pitch < 0 forward, vz > 0 up, yaw_rate > 0 clockwise."""
        full = Command(right_m_s=roll * self._full_m_s, forward_m_s=-pitch * self._full_m_s,
                       down_m_s=-vz * self._full_vertical_m_s, yaw_rate_rad_s=yaw_rate * self._full_yaw_rad_s)
        self._setpoint.set(full)

    def telemetry(self) -> Telemetry:
        """The latest navdata as telemetry; ``link_age_s`` is the time since the last packet; a refused take-off."""
        with self._lock:
            refusal = Refusal("take-off", self._refusal, final=True) if self._refusal else None
            return dataclasses.replace(telemetry_from(self._navdata, self._heard_s, self._clock.now()), refusal=refusal)

    def messages(self) -> list[str]:
        """Nothing: this backend passes on no messages of the vehicle's own."""
        return []

    def frame(self) -> Frame | None:
        """The latest video frame (BGR, resized to the mission's camera), or None."""
        return self._camera.latest() if self._camera is not None else None

    @property
    def takeoff_refusal(self) -> str | None:
        """Why the last take-off did not happen, or None."""
        with self._lock:
            return self._refusal

    # ------------------------------------------------------------------------------------ the link

    def _bind(self) -> socket.socket:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind((self._local_host, 0))
        sock.setblocking(False)
        return sock

    def _next_seq(self) -> int:
        self._seq += 1
        return self._seq

    def _send_now(self, commands: str) -> None:
        assert self._at_sock is not None
        try:
            self._at_sock.sendto(commands.encode(), (self._address, self._at_port))
        except OSError as exc:  # no route while the Wi-Fi is down: the link age tells the executive
            log.debug("AT send failed: %s", exc)

    def _wake_navdata(self) -> None:
        """A datagram to the navdata port: the drone (re)starts sending navdata to where it came from."""
        assert self._nav_sock is not None
        try:
            self._nav_sock.sendto(b"\x01\x00\x00\x00", (self._address, self._navdata_port))
        except OSError as exc:
            log.debug("navdata wake-up failed: %s", exc)

    def _navdata_config(self) -> str:
        """Ask for demo navdata and acknowledge the configuration (AT*CTRL)."""
        return at("CONFIG", self._next_seq(), "general:navdata_demo", "TRUE") + at("CTRL", self._next_seq(), ACK_CONTROL_MODE, 0)

    def _read_navdata(self, timeout_s: float) -> None:
        assert self._nav_sock is not None
        ready, _, _ = select.select([self._nav_sock], [], [], timeout_s)
        while ready:
            try:
                packet = self._nav_sock.recv(4096)
            except (BlockingIOError, OSError):
                return
            navdata = parse_navdata(packet)
            if navdata is not None:
                with self._lock:
                    self._navdata, self._heard_s = navdata, self._clock.now()

    def _receive(self) -> None:
        """One wait for navdata; wake the port again when it has been quiet."""
        self._read_navdata(0.05)
        if self._clock.now() - self._heard_s > NAVDATA_SILENCE_S:
            self._wake_navdata()
            with self._lock:
                self._config_due = True

    def _transmit(self) -> None:
        """One tick: configuration and flat trim when due, the repeated AT*REF, the sticks and the keep-alive,
        in one datagram. Only this thread sends AT commands, so their sequence numbers arrive in order."""
        now_s = self._clock.now()
        with self._lock:
            self._settle_ref(now_s)
            commands = self._navdata_config() if self._config_due else ""
            commands += at("FTRIM", self._next_seq()) if self._ftrim_due else ""
            self._config_due = self._ftrim_due = False
            commands += at("REF", self._next_seq(), self._ref) if self._ref is not None else ""
            if not self._stopped:
                sticks = sticks_for(self._setpoint.current(), self._full_m_s, self._full_vertical_m_s, self._full_yaw_rad_s)
                commands += at("PCMD", self._next_seq(), *sticks.pcmd_args())
            state = self._navdata.state if self._navdata else 0
            if now_s >= self._next_comwdg_s or state & STATE_COM_WATCHDOG:
                commands += at("COMWDG", self._next_seq())
                self._next_comwdg_s = now_s + COMWDG_PERIOD_S
        if commands:
            self._send_now(commands)

    def _repeat_ref(self, bits: int, until: str, timeout_s: float) -> None:
        """Repeat AT*REF ``bits`` every tick until the navdata shows ``until`` (lock held)."""
        self._ref, self._ref_until = bits, until
        self._ref_deadline_s = self._clock.now() + timeout_s

    def _settle_ref(self, now_s: float) -> None:
        """Stop repeating AT*REF once the drone shows its effect, or give up at the deadline (lock held)."""
        if self._ref is None or self._navdata is None:
            return
        state = self._navdata.state
        done = {"flying": bool(state & STATE_FLYING), "landed": not state & STATE_FLYING,
                "emergency": bool(state & STATE_EMERGENCY)}[self._ref_until or "landed"]
        if done or now_s > self._ref_deadline_s:
            if not done and self._ref_until == "flying":
                self._refusal = "take-off: the AR.Drone did not take off (battery low? check its state)"
                log.warning("%s", self._refusal)
            self._ref, self._ref_until = None, None


@hookimpl
def ropescout_drone_backends() -> dict[str, DroneBackend]:
    """The "ardrone" backend, on the wall clock."""
    return {"ardrone": DroneBackend(make=ARDroneDrone, simulated=False)}
