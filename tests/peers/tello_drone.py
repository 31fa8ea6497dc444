"""A Tello on loopback speaking the UDP SDK 2.0 text protocol, for testing the "tello" backend.

It answers "command", "takeoff", "land", "emergency", "streamon"/"streamoff" with "ok" (take-off and land
once the manoeuvre is over, as the real one does), flies "rc a b c d" (no answer) at ``full_stick_m_s``
per 100, sends its state string to ``state_port`` at 10 Hz, drains its battery, lands by itself when it
hears no command for ``auto_land_s`` (15 s on the real one), and can cut its link for a while. Its
thread runs at 100 Hz and stops by itself after ``max_life_s``.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from dataclasses import dataclass, field

STEP_S = 0.01
STATE_PERIOD_S = 0.1
TAKEOFF_HEIGHT_CM = 80.0
TOF_ON_GROUND_CM = 10.0


@dataclass
class TelloRecord:
    """What the Tello heard: every command with its arrival time, and its own events."""

    commands: list[tuple[float, str]] = field(default_factory=list)
    events: list[tuple[float, str]] = field(default_factory=list)
    dropped: int = 0

    def texts(self, prefix: str = "") -> list[tuple[float, str]]:
        """The commands that start with ``prefix``."""
        return [(t, text) for t, text in list(self.commands) if text.startswith(prefix)]


class LoopbackTello:
    """The Tello; it listens on 127.0.0.1:``command_port`` and answers whoever spoke last."""

    def __init__(self, command_port: int, state_port: int, battery_pct: float = 90.0, auto_land_s: float = 15.0,
                 climb_cm_s: float = 300.0, full_stick_m_s: float = 1.0, max_life_s: float = 30.0) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", command_port))
        self.sock.setblocking(False)
        self.state_port = state_port
        self.battery_pct = battery_pct
        self.auto_land_s = auto_land_s
        self.climb_cm_s = climb_cm_s
        self.full_stick_m_s = full_stick_m_s
        self.max_life_s = max_life_s
        self.record = TelloRecord()
        self.client: tuple[str, int] | None = None
        self.sdk_mode = False
        self.height_cm = 0.0
        self.flying = False
        self.manoeuvre: str | None = None  # "takeoff" | "land" while one is under way
        self.sticks = (0, 0, 0, 0)
        self.last_command_s = time.monotonic()
        self.cut_until_s = -math.inf
        self._start_s = time.monotonic()
        self._next_state_s = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="loopback-tello", daemon=True)

    def start(self) -> "LoopbackTello":
        """Start answering."""
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the thread and close the socket."""
        self._stop.set()
        self._thread.join(2.0)
        self.sock.close()

    def cut_link(self, seconds: float) -> None:
        """Go silent both ways for ``seconds``."""
        self.cut_until_s = time.monotonic() + seconds
        self._event(f"link cut for {seconds:g} s")

    def link_cut(self) -> bool:
        """True while the link is cut."""
        return time.monotonic() < self.cut_until_s

    def events(self) -> list[str]:
        """The Tello's events in order, without their times."""
        return [what for _t, what in list(self.record.events)]

    def _event(self, what: str) -> None:
        self.record.events.append((time.monotonic(), what))

    # ------------------------------------------------------------------------------------------ loop

    def _run(self) -> None:
        next_s = time.monotonic()
        while not self._stop.is_set() and time.monotonic() - self._start_s < self.max_life_s:
            now_s = time.monotonic()
            self._receive_all(now_s)
            self._step(now_s)
            if now_s >= self._next_state_s and not self.link_cut():
                self._send_state()
                self._next_state_s = now_s + STATE_PERIOD_S
            next_s += STEP_S
            self._stop.wait(max(0.0, next_s - time.monotonic()))

    def _receive_all(self, now_s: float) -> None:
        while True:
            try:
                data, sender = self.sock.recvfrom(2048)
            except BlockingIOError:
                return
            if self.link_cut():
                self.record.dropped += 1
                continue
            self.client = sender
            self._handle(data.decode().strip(), now_s)

    def _answer(self, text: str) -> None:
        if self.client is not None and not self.link_cut():
            self.sock.sendto(text.encode(), self.client)

    def _handle(self, text: str, now_s: float) -> None:
        self.record.commands.append((now_s, text))
        self.last_command_s = now_s
        if text == "command":
            self.sdk_mode = True
            self._answer("ok")
        elif not self.sdk_mode:
            return  # not in SDK mode yet: the real one ignores it
        elif text.startswith("rc "):
            self.sticks = tuple(int(v) for v in text.split()[1:5])  # type: ignore[assignment]
        elif text == "takeoff":
            self._start("takeoff") if not self.flying else self._answer("error")
        elif text == "land":
            self._start("land") if self.flying else self._answer("error")
        elif text == "emergency":
            self.flying, self.manoeuvre, self.height_cm = False, None, 0.0
            self._event("emergency: motors off")
            self._answer("ok")
        elif text in ("streamon", "streamoff"):
            self._answer("ok")
        else:
            self._answer(f"unknown command: {text}")

    def _start(self, manoeuvre: str) -> None:
        self.manoeuvre = manoeuvre
        self.flying = True
        self._event(manoeuvre)

    # --------------------------------------------------------------------------------------- physics

    def _step(self, now_s: float) -> None:
        if self.flying:
            self.battery_pct = max(0.0, self.battery_pct - 0.05 * STEP_S)
            if now_s - self.last_command_s > self.auto_land_s and self.manoeuvre != "land":
                self._event("auto-land: no command")
                self.manoeuvre = "land"
        if self.manoeuvre == "takeoff":
            self.height_cm = min(TAKEOFF_HEIGHT_CM, self.height_cm + self.climb_cm_s * STEP_S)
            if self.height_cm >= TAKEOFF_HEIGHT_CM:
                self.manoeuvre = None
                self._answer("ok")
        elif self.manoeuvre == "land":
            self.height_cm = max(0.0, self.height_cm - self.climb_cm_s * STEP_S)
            if self.height_cm <= 0.0:
                self.flying, self.manoeuvre = False, None
                self._event("landed")
                self._answer("ok")
        elif self.flying:
            up_cm_s = 100 * self.full_stick_m_s * self.sticks[2] / 100
            self.height_cm = max(0.0, self.height_cm + up_cm_s * STEP_S)

    def _send_state(self) -> None:
        if self.client is None:
            return
        a, b, c, _d = self.sticks if self.flying and self.manoeuvre is None else (0, 0, 0, 0)
        dm_s = 10 * self.full_stick_m_s / 100  # decimetres per second per stick step
        height = round(self.height_cm)
        state = (f"pitch:0;roll:0;yaw:0;vgx:{round(b * dm_s)};vgy:{round(a * dm_s)};vgz:{round(-c * dm_s)};"
                 f"templ:60;temph:62;tof:{height + round(TOF_ON_GROUND_CM)};h:{height};bat:{round(self.battery_pct)};"
                 f"baro:12.34;time:0;agx:0.00;agy:0.00;agz:-1000.00;\r\n")
        self.sock.sendto(state.encode(), (self.client[0], self.state_port))
