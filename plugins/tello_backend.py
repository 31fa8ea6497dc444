"""The "tello" drone backend: a DJI (Ryze) Tello through its UDP SDK text protocol.

Commands go as text to the drone's port 8889 ("command" to enter SDK mode, "takeoff", "land",
"emergency", "rc a b c d"); it answers "ok" or "error ..." to the sender (``rc`` gets no answer). Its
state comes as ``key:value;`` text to our port 8890 about ten times a second; after "streamon" its
H.264 video comes to our port 11111. The Tello lands by itself if it hears no command for 15 s, so
the adapter streams ``rc`` at ``RC_RATE_HZ`` in the air and a "command" keep-alive every
``keepalive_s`` (4 s) whatever it is doing.

djitellopy is not needed (it depends on opencv-python, which clashes with opencv-python-headless): the
protocol is spoken here, and the video is decoded by OpenCV's FFmpeg, or by djitellopy's PyAV decoder
when djitellopy is installed (its RGB frames are converted to BGR).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import select
import socket
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mission import hookimpl
from mission.api import Clock, Command, DroneBackend, Frame, Mission, Refusal, Telemetry
from plugins.real_drone import (
    LinkThreads,
    OpenCVReader,
    SetpointWatchdog,
    ThreadedCamera,
    Worker,
    float_option,
    parse_uri,
    rgb_to_bgr,
)

log = logging.getLogger("ropescout.drones.tello")

DEFAULT_ADDRESS = "192.168.10.1"
DEFAULT_OPTIONS = {
    "command_port": "8889", "state_port": "8890", "video": "on", "video_port": "11111", "keepalive_s": "4",
    "connect_timeout_s": "5", "full_stick_yaw_deg_s": "100",
}
RC_RATE_HZ = 20.0
RECEIVE_TIMEOUT_S = 0.05
TOF_VALID_MAX_CM = 800
"""The ToF sensor reads 6553 when it sees nothing; anything above this is out of range."""
LANDED_AFTER_S = 1.0
"""At height 0 this long after take-off, the Tello has landed by itself (auto-land, low battery)."""


@dataclass
class Request:
    """One command waiting for its answer; ``retries`` None re-sends until answered (land)."""

    text: str
    timeout_s: float
    retries: int | None = 0
    sent_s: float | None = None
    tries: int = 0


def default_options(mission: Mission) -> dict[str, str]:
    """The URI options' defaults: full stick at the mission's speed limits unless the URI says otherwise."""
    drone = mission.drone
    return DEFAULT_OPTIONS | {
        "full_stick_m_s": str(drone.max_horizontal_m_s),
        "full_stick_vertical_m_s": str(max(drone.max_climb_m_s, drone.max_descent_m_s)),
    }


def parse_state(text: str) -> dict[str, float]:
    """The Tello's state string (``pitch:0;roll:0;...;bat:87;...;``) as numbers by key."""
    state: dict[str, float] = {}
    for item in text.strip().split(";"):
        key, sep, value = item.partition(":")
        if sep:
            try:
                state[key.strip()] = float(value)
            except ValueError:
                continue
    return state


def rc_command(command: Command, full_m_s: float, full_vertical_m_s: float, full_yaw_deg_s: float) -> str:
    """``rc a b c d`` for a body-velocity setpoint: each stick -100..100 at its full-stick speed.

    a is right, b forward, c up (the setpoint's down, negated), d yaw clockwise.
    """
    def stick(value: float, full: float) -> int:
        return int(max(-100, min(100, round(100 * value / full))))

    return (f"rc {stick(command.right_m_s, full_m_s)} {stick(command.forward_m_s, full_m_s)} "
            f"{stick(-command.down_m_s, full_vertical_m_s)} {stick(math.degrees(command.yaw_rate_rad_s), full_yaw_deg_s)}")


@dataclass
class TelloState:
    """What the Tello last reported, and what the adapter concluded from its answers."""

    values: dict[str, float] = field(default_factory=dict)
    last_heard_s: float = -math.inf
    airborne: bool = False
    takeoff_s: float = -math.inf
    ground_tof_cm: float | None = None
    zero_height_since_s: float | None = None

    def height_m(self) -> float:
        """Above the take-off point: ToF minus its reading at take-off when in range, else ``h``."""
        tof = self.values.get("tof")
        if tof is not None and tof <= TOF_VALID_MAX_CM and self.ground_tof_cm is not None:
            return max(0.0, tof - self.ground_tof_cm) / 100.0
        return self.values.get("h", 0.0) / 100.0

    def take_state(self, values: dict[str, float], now_s: float) -> None:
        """A state packet: remember it, and notice a landing the Tello did by itself."""
        self.values, self.last_heard_s = values, now_s
        if not self.airborne or now_s - self.takeoff_s < LANDED_AFTER_S or values.get("h", 1.0) > 0:
            self.zero_height_since_s = None
            return
        self.zero_height_since_s = self.zero_height_since_s if self.zero_height_since_s is not None else now_s
        if now_s - self.zero_height_since_s >= LANDED_AFTER_S:
            self.airborne = False
            log.warning("the Tello reports height 0: it has landed by itself")

    def telemetry(self, now_s: float) -> Telemetry:
        """A snapshot at the last state packet (velocities dm/s, angles degrees, as the SDK reports them)."""
        v = self.values
        return Telemetry(
            time_s=self.last_heard_s if math.isfinite(self.last_heard_s) else now_s,
            armed=self.airborne,
            flying=self.airborne,
            roll_rad=math.radians(v.get("roll", 0.0)),
            pitch_rad=math.radians(v.get("pitch", 0.0)),
            yaw_rad=math.radians(v.get("yaw", 0.0)),
            velocity_forward_m_s=v.get("vgx", 0.0) / 10.0,
            velocity_right_m_s=v.get("vgy", 0.0) / 10.0,
            velocity_down_m_s=v.get("vgz", 0.0) / 10.0,
            height_m=self.height_m(),
            battery_fraction=v.get("bat", 0.0) / 100.0,
            link_age_s=max(0.0, now_s - self.last_heard_s),
        )


class DjiTelloReader:
    """djitellopy's PyAV decoder (``BackgroundFrameRead``) on the Tello's video port; RGB converted to BGR."""

    def __init__(self, address: str) -> None:
        from djitellopy.tello import BackgroundFrameRead

        self._background = BackgroundFrameRead(None, address)
        self._last: Any = self._background.frame  # its placeholder until a frame is decoded
        self._background.start()

    def read(self) -> np.ndarray | None:
        """The newest decoded frame if it is new, else None."""
        image = self._background.frame
        if image is None or image is self._last:
            return None
        self._last = image
        return rgb_to_bgr(image)

    def close(self) -> None:
        """Stop the decoder thread."""
        self._background.stop()


def video_reader(local_host: str, port: int) -> DjiTelloReader | OpenCVReader:
    """djitellopy's decoder if djitellopy is installed, else OpenCV's FFmpeg, on the H.264 stream."""
    try:
        import djitellopy  # noqa: F401
    except ImportError:
        return OpenCVReader(f"udp://@{local_host}:{port}")
    return DjiTelloReader(f"udp://@{local_host}:{port}")


class TelloDrone:
    """A Tello behind ``mission.drone.Drone``: rc sticks from velocity setpoints, answers read off the link."""

    def __init__(self, mission: Mission, clock: Clock) -> None:
        uri = mission.drone.uri
        self._address, options = parse_uri(uri, "tello", DEFAULT_ADDRESS, default_options(mission))
        self._local_host = "127.0.0.1" if self._address.startswith("127.") else "0.0.0.0"
        self._command_port = int(float_option(options, "command_port", 1, 65535, uri))
        self._state_port = int(float_option(options, "state_port", 1, 65535, uri))
        self._video_port = int(float_option(options, "video_port", 1, 65535, uri))
        self._keepalive_s = float_option(options, "keepalive_s", 0.1, 5.0, uri)
        self._connect_timeout_s = float_option(options, "connect_timeout_s", 0.1, 60.0, uri)
        self._full_m_s = float_option(options, "full_stick_m_s", 0.05, 10.0, uri)
        self._full_vertical_m_s = float_option(options, "full_stick_vertical_m_s", 0.05, 10.0, uri)
        self._full_yaw_deg_s = float_option(options, "full_stick_yaw_deg_s", 5.0, 360.0, uri)
        if options["video"] not in ("on", "off"):
            raise ConnectionError(f"drone.uri {uri!r}: video must be on or off")
        self._mission = mission
        self._clock = clock
        self._camera = ThreadedCamera(
            "tello-video", lambda: video_reader(self._local_host, self._video_port), mission, clock,
        ) if options["video"] == "on" else None
        self._lock = threading.Lock()
        self._state = TelloState()
        self._setpoint = SetpointWatchdog(clock)
        self._queue: deque[Request] = deque()
        self._pending: Request | None = None
        self._answer: tuple[str, float] | None = None
        self._refusal: str | None = None
        self._landing = False
        self._last_command_s = -math.inf
        self._command_sock: socket.socket | None = None
        self._state_sock: socket.socket | None = None
        self._threads = LinkThreads(
            Worker("tello-rx", 0.0, self._receive), Worker("tello-tx", 1.0 / RC_RATE_HZ, self._transmit), self._camera
        )

    # ------------------------------------------------------------------------------- Drone interface

    def connect(self) -> None:
        """Bind the ports, enter SDK mode ("command" -> "ok"), wait for a state packet, start the threads."""
        try:
            self._command_sock = self._bind(0)
            self._state_sock = self._bind(self._state_port)
        except OSError as exc:
            self.close()
            raise ConnectionError(f"cannot open the Tello's ports on {self._local_host}: {exc}") from exc
        try:
            self._enter_sdk_mode()
        except ConnectionError:
            self.close()
            raise
        if self._camera is not None:
            self._enqueue(Request("streamon", 3.0, retries=2))
        self._threads.start()

    def close(self) -> None:
        """Stop the threads and close the sockets (a flying Tello lands by itself 15 s later)."""
        self._threads.stop()
        for sock in (self._command_sock, self._state_sock):
            if sock is not None:
                sock.close()

    def takeoff(self) -> None:
        """Queue "takeoff" (the Tello answers once it hovers, ~1 m up); returns at once."""
        with self._lock:
            if self._state.airborne or any(r.text == "takeoff" for r in self._pending_and_queued()):
                return
            self._refusal = None
            self._landing = False
            self._enqueue(Request("takeoff", 20.0))

    def land(self) -> None:
        """Send "land" ahead of anything queued, re-sent until answered; returns at once."""
        with self._lock:
            if self._landing:
                return
            self._landing = True
            self._queue.clear()
            self._queue.appendleft(Request("land", 8.0, retries=None))
            self._pending = None  # do not wait for the answer to anything older

    def hold(self) -> None:
        """Zero velocity setpoint (refreshes the setpoint watchdog)."""
        self.set_velocity(0.0, 0.0, 0.0, 0.0)

    def emergency_stop(self) -> None:
        """Send "emergency" (motors stop) ahead of everything, re-sent until answered."""
        with self._lock:
            self._landing = True
            self._queue.clear()
            self._queue.appendleft(Request("emergency", 0.3, retries=None))
            self._pending = None

    def set_velocity(self, forward_m_s: float, right_m_s: float, down_m_s: float, yaw_rate_rad_s: float) -> None:
        """Body-frame velocity setpoint within the mission's limits; latest wins (ignored once landing)."""
        if not self._landing:
            self._setpoint.set(Command(forward_m_s, right_m_s, down_m_s, yaw_rate_rad_s))

    def telemetry(self) -> Telemetry:
        """The latest state; ``link_age_s`` is the time since the Tello was last heard; a refused take-off in its words."""
        with self._lock:
            refusal = Refusal("take-off", self._refusal, final=True) if self._refusal else None
            return dataclasses.replace(self._state.telemetry(self._clock.now()), refusal=refusal)

    def messages(self) -> list[str]:
        """Nothing: this backend passes on no messages of the vehicle's own."""
        return []

    def frame(self) -> Frame | None:
        """The latest video frame (BGR, resized to the mission's camera), or None."""
        return self._camera.latest() if self._camera is not None else None

    @property
    def takeoff_refusal(self) -> str | None:
        """The Tello's answer if it refused to take off ("error ..."), or None."""
        with self._lock:
            return self._refusal

    # ------------------------------------------------------------------------------------ the link

    def _bind(self, port: int) -> socket.socket:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((self._local_host, port))
        sock.setblocking(False)
        return sock

    def _send(self, text: str) -> None:
        assert self._command_sock is not None
        try:
            self._command_sock.sendto(text.encode(), (self._address, self._command_port))
        except OSError as exc:  # no route while the Wi-Fi is down: the link age tells the executive
            log.debug("send %r failed: %s", text, exc)
        if not text.startswith("rc "):
            self._last_command_s = self._clock.now()

    def _enter_sdk_mode(self) -> None:
        """Send "command" until "ok", then wait for the first state packet (the battery level)."""
        deadline_s = time.monotonic() + self._connect_timeout_s
        answered = False
        while time.monotonic() < deadline_s and not (answered and self._state.values):
            if not answered:
                self._send("command")
            for sock, text in self._read_ready(0.25):
                if sock is self._state_sock:
                    self._state.take_state(parse_state(text), self._clock.now())
                elif text.strip() == "ok":
                    answered = True
        if not answered:
            raise ConnectionError(f"no answer to 'command' from the Tello at {self._address}:{self._command_port} "
                                  f"within {self._connect_timeout_s:g} s: joined its Wi-Fi (TELLO-xxxxxx)?")
        if not self._state.values:
            raise ConnectionError(f"no state from the Tello on port {self._state_port} within {self._connect_timeout_s:g} s "
                                  "(is a firewall dropping it?)")

    def _read_ready(self, timeout_s: float) -> list[tuple[socket.socket, str]]:
        """Every datagram waiting on the two sockets (after waiting up to ``timeout_s`` for one)."""
        socks = [s for s in (self._command_sock, self._state_sock) if s is not None]
        ready, _, _ = select.select(socks, [], [], timeout_s)
        received = []
        for sock in ready:
            while True:
                try:
                    data = sock.recv(2048)
                except (BlockingIOError, OSError):
                    break
                received.append((sock, data.decode(errors="replace")))
        return received

    def _receive(self) -> None:
        """One wait on the sockets: state packets into the state, answers to the pending command."""
        for sock, text in self._read_ready(RECEIVE_TIMEOUT_S):
            now_s = self._clock.now()
            with self._lock:
                if sock is self._state_sock:
                    self._state.take_state(parse_state(text), now_s)
                else:
                    self._state.last_heard_s = now_s
                    self._answer = (text.strip(), now_s)

    def _transmit(self) -> None:
        """One tick: settle the pending command, send the next, the keep-alive, and the rc sticks."""
        now_s = self._clock.now()
        with self._lock:
            self._settle_pending(now_s)
            if self._pending is None and not self._queue and now_s - self._last_command_s >= self._keepalive_s:
                self._queue.append(Request("command", 2.0))
            text = self._next_to_send(now_s)
            sticks = self._state.airborne and not self._landing and not self._taking_off()
        if text is not None:
            self._send(text)
        if sticks:
            self._send(rc_command(self._setpoint.current(), self._full_m_s, self._full_vertical_m_s, self._full_yaw_deg_s))

    # ------------------------------------------------------------------- commands (lock held)

    def _pending_and_queued(self) -> list[Request]:
        return ([self._pending] if self._pending else []) + list(self._queue)

    def _taking_off(self) -> bool:
        return self._pending is not None and self._pending.text == "takeoff"

    def _enqueue(self, request: Request) -> None:
        self._queue.append(request)

    def _settle_pending(self, now_s: float) -> None:
        """Take the answer to the pending command, or give up on it / re-send it after its timeout."""
        request = self._pending
        if request is None or request.sent_s is None:
            return
        answer = self._answer if self._answer is not None and self._answer[1] >= request.sent_s else None
        if answer is not None:
            self._answer, self._pending = None, None
            self._answered(request, answer[0], now_s)
        elif now_s - request.sent_s > request.timeout_s:
            if request.retries is None or request.tries <= request.retries:
                request.sent_s = None  # send it again
            else:
                self._pending = None
                log.warning("no answer to %r from the Tello", request.text)

    def _answered(self, request: Request, answer: str, now_s: float) -> None:
        """What an answer means for the adapter's idea of the drone."""
        ok = answer == "ok"
        if request.text == "takeoff":
            if ok:
                self._state.airborne, self._state.takeoff_s = True, now_s
            else:
                self._refusal = f"take-off refused by the Tello: {answer}"
                log.warning("%s", self._refusal)
        elif request.text in ("land", "emergency"):
            if ok:
                self._state.airborne = False
            elif self._state.airborne:
                self._queue.appendleft(Request(request.text, request.timeout_s, retries=None))

    def _next_to_send(self, now_s: float) -> str | None:
        """The command to send this tick (a new one, or a re-send), or None."""
        if self._pending is None and self._queue:
            self._pending = self._queue.popleft()
            if self._pending.text == "takeoff":
                self._state.ground_tof_cm = self._state.values.get("tof")
        request = self._pending
        if request is None or request.sent_s is not None:
            return None
        request.sent_s, request.tries = now_s, request.tries + 1
        return request.text


@hookimpl
def ropescout_drone_backends() -> dict[str, DroneBackend]:
    """The "tello" backend, on the wall clock."""
    return {"tello": DroneBackend(make=TelloDrone, simulated=False)}
