"""An AR.Drone 2.0 on loopback, for testing the "ardrone" backend: AT commands in, navdata and video out.

It parses the AT command stream on its AT port (every command with its sequence number; AT*PCMD's
floats decoded from their int32 bit patterns), sends bootstrap navdata to whoever writes to its
navdata port and demo navdata (with checksum) at 15 Hz once asked for it (AT*CONFIG navdata_demo),
takes off and lands on AT*REF, flies the sticks, enters emergency on the emergency bit, hovers when
it hears no AT command for ``com_timeout_s`` (setting the com-watchdog bit), and can cut its link. With
``video_frames`` it also serves PaVE packets over TCP whose payload is a raw RGB image (what a test's
stand-in for the H.264 decoder turns back into pixels). Its threads stop by themselves after ``max_life_s``.
"""

from __future__ import annotations

import contextlib
import math
import socket
import struct
import threading
import time
from dataclasses import dataclass, field

STEP_S = 0.01
NAVDATA_PERIOD_S = 1 / 15
TAKEOFF_HEIGHT_MM = 800
HEADER = 0x55667788
FLYING, BOOTSTRAP, DEMO, COM_WATCHDOG, EMERGENCY = 1 << 0, 1 << 11, 1 << 10, 1 << 30, 1 << 31
LANDED, FLYING_STATE, HOVERING, TAKING_OFF, LANDING = 2, 3, 4, 6, 8


def float_from_bits(bits: int) -> float:
    """The float32 whose bits AT*PCMD sent as an int32."""
    return struct.unpack("<f", struct.pack("<i", bits))[0]


@dataclass(frozen=True)
class ATCommand:
    """One AT command as received."""

    time_s: float
    name: str
    seq: int
    args: tuple[str, ...]

    def pcmd(self) -> tuple[int, float, float, float, float]:
        """AT*PCMD's flag and its roll, pitch, gaz, yaw as floats."""
        flag, *sticks = (int(a) for a in self.args)
        return (flag, *(float_from_bits(s) for s in sticks))  # type: ignore[return-value]


@dataclass
class DroneRecord:
    """What the drone heard: every AT command, its own events, and what a cut link dropped."""

    commands: list[ATCommand] = field(default_factory=list)
    events: list[str] = field(default_factory=list)
    dropped: int = 0

    def named(self, name: str) -> list[ATCommand]:
        """The commands called ``name`` (``REF``, ``PCMD``...), in order."""
        return [c for c in list(self.commands) if c.name == name]


def pave_packet(frame_number: int, width: int, height: int, payload: bytes) -> bytes:
    """A 64-byte PaVE header (signature, version, codec, sizes, frame number...) and the payload."""
    header = struct.pack("<4sBBHIHHHHII", b"PaVE", 3, 4, 64, len(payload), width, height, width, height, frame_number, 0)
    return header + bytes(64 - len(header)) + payload


def navdata_packet(state: int, sequence: int, demo: tuple | None) -> bytes:
    """A navdata packet: header, the demo option if any (148 bytes), and the checksum option."""
    packet = struct.pack("<IIII", HEADER, state, sequence, 0)
    if demo is not None:
        body = struct.pack("<IIfffifffI", *demo)
        packet += struct.pack("<HH", 0, 4 + 144) + body + bytes(144 - len(body))
    return packet + struct.pack("<HHI", 0xFFFF, 8, sum(packet) & 0xFFFFFFFF)


class LoopbackARDrone:
    """The drone on 127.0.0.1 (AT, navdata and optional video ports chosen by the test)."""

    def __init__(self, at_port: int, navdata_port: int, video_port: int | None = None, video_frames: int = 0,
                 battery_pct: int = 80, com_timeout_s: float = 0.5, max_life_s: float = 30.0) -> None:
        self.at_sock = self._udp(at_port)
        self.nav_sock = self._udp(navdata_port)
        self.video_port, self.video_frames = video_port, video_frames
        self.battery_pct = battery_pct
        self.com_timeout_s = com_timeout_s
        self.max_life_s = max_life_s
        self.record = DroneRecord()
        self.client: tuple[str, int] | None = None
        self.demo = False
        self.state = 0
        self.ctrl = LANDED
        self.altitude_mm = 0.0
        self.sticks = (0.0, 0.0, 0.0, 0.0)
        self.last_command_s = time.monotonic()
        self.last_emergency_bit = False
        self.cut_until_s = -math.inf
        self._start_s = time.monotonic()
        self._next_navdata_s = 0.0
        self._sequence = 0
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._run, name="loopback-ardrone", daemon=True)]
        if video_port is not None:
            self._threads.append(threading.Thread(target=self._serve_video, name="loopback-ardrone-video", daemon=True))

    @staticmethod
    def _udp(port: int) -> socket.socket:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", port))
        sock.setblocking(False)
        return sock

    def start(self) -> "LoopbackARDrone":
        """Start answering (and serving video)."""
        for thread in self._threads:
            thread.start()
        return self

    def close(self) -> None:
        """Stop the threads and close the sockets."""
        self._stop.set()
        for thread in self._threads:
            thread.join(2.0)
        self.at_sock.close()
        self.nav_sock.close()

    def cut_link(self, seconds: float) -> None:
        """Go silent both ways for ``seconds``."""
        self.cut_until_s = time.monotonic() + seconds
        self.record.events.append(f"link cut for {seconds:g} s")

    def link_cut(self) -> bool:
        """True while the link is cut."""
        return time.monotonic() < self.cut_until_s

    @property
    def flying(self) -> bool:
        """The navdata's fly bit."""
        return bool(self.state & FLYING)

    # ------------------------------------------------------------------------------------------ loop

    def _run(self) -> None:
        next_s = time.monotonic()
        while not self._stop.is_set() and time.monotonic() - self._start_s < self.max_life_s:
            now_s = time.monotonic()
            self._receive(now_s)
            self._step(now_s)
            if self.client is not None and now_s >= self._next_navdata_s and not self.link_cut():
                self._send_navdata()
                self._next_navdata_s = now_s + NAVDATA_PERIOD_S
            next_s += STEP_S
            self._stop.wait(max(0.0, next_s - time.monotonic()))

    def _receive(self, now_s: float) -> None:
        for sock in (self.nav_sock, self.at_sock):
            while True:
                try:
                    data, sender = sock.recvfrom(4096)
                except BlockingIOError:
                    break
                if self.link_cut():
                    self.record.dropped += 1
                elif sock is self.nav_sock:
                    self.client = sender
                else:
                    self._take_at(data.decode(), now_s)

    def _take_at(self, text: str, now_s: float) -> None:
        self.last_command_s = now_s
        for line in filter(None, text.split("\r")):
            head, _, rest = line.partition("=")
            seq, *args = rest.split(",")
            command = ATCommand(now_s, head.removeprefix("AT*"), int(seq), tuple(args))
            self.record.commands.append(command)
            self._obey(command)

    def _obey(self, command: ATCommand) -> None:
        if command.name == "CONFIG" and command.args == ('"general:navdata_demo"', '"TRUE"'):
            self.demo = True
        elif command.name == "REF":
            self._ref(int(command.args[0]))
        elif command.name == "PCMD":
            flag, roll, pitch, gaz, yaw = command.pcmd()
            self.sticks = (roll, pitch, gaz, yaw) if flag else (0.0, 0.0, 0.0, 0.0)

    def _ref(self, bits: int) -> None:
        emergency_bit = bool(bits & (1 << 8))
        if emergency_bit and not self.last_emergency_bit:
            self.state ^= EMERGENCY  # a rising emergency bit toggles the emergency state
            if self.state & EMERGENCY:
                self.state &= ~FLYING
                self.ctrl, self.altitude_mm = LANDED, 0.0
                self.record.events.append("emergency: motors off")
        self.last_emergency_bit = emergency_bit
        if self.state & EMERGENCY:
            return
        if bits & (1 << 9) and self.ctrl == LANDED:
            self.ctrl = TAKING_OFF
            self.state |= FLYING
            self.record.events.append("take-off")
        elif not bits & (1 << 9) and self.ctrl in (FLYING_STATE, HOVERING, TAKING_OFF):
            self.ctrl = LANDING
            self.record.events.append("landing")

    def _step(self, now_s: float) -> None:
        if now_s - self.last_command_s > self.com_timeout_s and self.flying:
            self.state |= COM_WATCHDOG
            self.sticks = (0.0, 0.0, 0.0, 0.0)
        else:
            self.state &= ~COM_WATCHDOG
        if self.ctrl == TAKING_OFF:
            self.altitude_mm = min(TAKEOFF_HEIGHT_MM, self.altitude_mm + 3000 * STEP_S)
            self.ctrl = HOVERING if self.altitude_mm >= TAKEOFF_HEIGHT_MM else TAKING_OFF
        elif self.ctrl == LANDING:
            self.altitude_mm = max(0.0, self.altitude_mm - 3000 * STEP_S)
            if self.altitude_mm <= 0:
                self.ctrl = LANDED
                self.state &= ~FLYING
                self.record.events.append("landed")
        elif self.ctrl in (FLYING_STATE, HOVERING):
            self.altitude_mm = max(0.0, self.altitude_mm + 700 * self.sticks[2] * STEP_S)
            self.ctrl = FLYING_STATE if any(self.sticks) else HOVERING

    def _send_navdata(self) -> None:
        self._sequence += 1
        roll, pitch, gaz, _yaw = self.sticks
        demo = (self.ctrl << 16, self.battery_pct, 12000.0 * pitch, 12000.0 * roll, 90000.0, int(self.altitude_mm),
                -1000.0 * pitch, 1000.0 * roll, 700.0 * gaz, 0) if self.demo else None
        state = self.state | (DEMO if self.demo else BOOTSTRAP)
        assert self.client is not None
        self.nav_sock.sendto(navdata_packet(state, self._sequence, demo), self.client)

    # ------------------------------------------------------------------------------------------ video

    def _serve_video(self) -> None:
        """Serve ``video_frames`` PaVE packets (2x2 RGB images, red rising) to the first client."""
        assert self.video_port is not None
        with socket.create_server(("127.0.0.1", self.video_port)) as server:
            server.settimeout(0.2)
            while not self._stop.is_set() and time.monotonic() - self._start_s < self.max_life_s:
                try:
                    conn, _ = server.accept()
                except TimeoutError:
                    continue
                with conn, contextlib.suppress(OSError):  # the client may leave first
                    for n in range(self.video_frames):
                        conn.sendall(pave_packet(n, 2, 2, bytes([min(255, 10 * n), 0, 0] * 4)))
                        time.sleep(0.02)
                    self._stop.wait(1.0)
                return
