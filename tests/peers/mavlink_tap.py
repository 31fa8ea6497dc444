"""A TCP relay between a ground station and a MAVLink vehicle that records what the ground station sends.

The tests measure the setpoint stream "on the wire" here (rate, frame, type mask, when it starts and stops)
instead of trusting the adapter's own account, and cut the link here (silent both ways) to test link loss.
It opens its connection to the vehicle at once (ArduPilot SITL starts its sketch only when its first TCP
client connects) and relays one ground station at a time; a ground station that connects again replaces
the last (as a TCP serial port of ArduPilot does).
"""

from __future__ import annotations

import socket
import threading
import time
from dataclasses import dataclass

from pymavlink import mavutil

CHUNK = 4096


@dataclass(frozen=True)
class Sent:
    """One message from the ground station, with its arrival time on ``time.monotonic()``."""

    time_s: float
    msg: object

    @property
    def type(self) -> str:
        return self.msg.get_type()  # type: ignore[attr-defined]


class MavlinkTap:
    """Relay ``127.0.0.1:<port>`` <-> the vehicle at ``upstream``; ``sent`` is what the ground station sent."""

    def __init__(self, upstream: tuple[str, int], connect_timeout_s: float = 5.0) -> None:
        self._upstream = socket.create_connection(upstream, timeout=connect_timeout_s)
        self._upstream.settimeout(0.2)
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.bind(("127.0.0.1", 0))
        self._listener.listen(1)
        self._listener.settimeout(0.2)
        self.port: int = self._listener.getsockname()[1]
        self._client: socket.socket | None = None
        self._lock = threading.Lock()
        self._parser = mavutil.mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self.sent: list[Sent] = []
        self._cut = False
        self.dropped_bytes = 0
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(target=self._accept, name="tap-accept", daemon=True),
            threading.Thread(target=self._down, name="tap-down", daemon=True),
            threading.Thread(target=self._up, name="tap-up", daemon=True),
        ]
        for thread in self._threads:
            thread.start()

    @property
    def uri(self) -> str:
        """The ``drone.uri`` address a ground station connects to."""
        return f"tcp:127.0.0.1:{self.port}"

    def cut(self) -> None:
        """Drop everything both ways from now on (a radio out of range)."""
        self._cut = True

    def restore(self) -> None:
        """Relay again."""
        self._cut = False

    def of_type(self, kind: str) -> list[Sent]:
        """What the ground station sent of one message type, in order."""
        with self._lock:
            return [s for s in self.sent if s.type == kind]

    def close(self) -> None:
        """Stop relaying and close every socket."""
        self._stop.set()
        for thread in self._threads:
            thread.join(2.0)
        for sock in (self._client, self._listener, self._upstream):
            if sock is not None:
                sock.close()

    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                client, _address = self._listener.accept()
            except (socket.timeout, OSError):
                continue
            client.settimeout(0.2)
            with self._lock:
                old, self._client = self._client, client
            if old is not None:
                old.close()

    def _down(self) -> None:
        """Vehicle -> ground station."""
        while not self._stop.is_set():
            try:
                data = self._upstream.recv(CHUNK)
            except socket.timeout:
                continue
            except OSError:
                return
            if not data:
                return  # the vehicle went away
            client = self._client
            if self._cut or client is None:
                self.dropped_bytes += len(data)
                continue
            try:
                client.sendall(data)
            except OSError:
                pass  # the ground station went away; the next one is accepted

    def _up(self) -> None:
        """Ground station -> vehicle, parsed on the way."""
        while not self._stop.is_set():
            client = self._client
            if client is None:
                time.sleep(0.02)
                continue
            try:
                data = client.recv(CHUNK)
            except socket.timeout:
                continue
            except OSError:
                time.sleep(0.02)
                continue
            if not data:  # the ground station hung up
                with self._lock:
                    if self._client is client:
                        self._client = None
                client.close()
                continue
            if self._cut:
                self.dropped_bytes += len(data)
                continue
            now_s = time.monotonic()
            messages = self._parser.parse_buffer(data) or []
            with self._lock:
                self.sent.extend(Sent(now_s, msg) for msg in messages if msg.get_type() != "BAD_DATA")
            try:
                self._upstream.sendall(data)
            except OSError:
                return
