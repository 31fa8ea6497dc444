"""What the real-drone backends share: URI options, the setpoint watchdog, named worker threads, camera frames.

A real backend never blocks the tree tick: its link runs on named background threads started by
``connect()`` and stopped by ``close()``, and the executive's calls only read or replace shared state.
"""

from __future__ import annotations

import importlib
import logging
import math
import os
import threading
import time
from dataclasses import dataclass
from types import ModuleType
from collections.abc import Mapping
from typing import Callable

import cv2
import numpy as np

from mission.api import (
    SETPOINT_TIMEOUT_S,
    CameraFactory,
    CameraIntrinsics,
    Clock,
    Command,
    Frame,
    FrameReader,
    Mission,
    VehiclePose,
)

log = logging.getLogger("ropescout.drones")

HOLD = Command()


def import_extra(module: str, backend: str, extra: str) -> ModuleType:
    """Import an optional package, or raise ``ConnectionError`` naming the extra that installs it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ConnectionError(
            f"the {backend} backend needs the {module.split('.')[0]} package: pip install 'ropescout[{extra}]' ({exc})"
        ) from exc


def parse_uri(uri: str, backend: str, default_address: str, defaults: dict[str, str]) -> tuple[str, dict[str, str]]:
    """Split ``address;key=value;...`` into the address and its options (defaults filled in).

    An unknown or malformed option is a ``ConnectionError`` that lists the known ones.
    """
    address, *parts = [part.strip() for part in uri.split(";")]
    options = dict(defaults)
    for part in parts:
        if not part:
            continue
        key, sep, value = part.partition("=")
        if not sep or key not in defaults:
            known = ", ".join(sorted(defaults)) or "none"
            raise ConnectionError(f"drone.uri {uri!r}: unknown {backend} option {part!r}; known options: {known}")
        options[key] = value
    return address or default_address, options


def float_option(options: dict[str, str], key: str, low: float, high: float, uri: str) -> float:
    """A numeric URI option checked against its range (``ConnectionError`` otherwise)."""
    try:
        value = float(options[key])
    except ValueError:
        value = math.nan
    if not low <= value <= high:
        raise ConnectionError(f"drone.uri {uri!r}: {key} must be a number from {low:g} to {high:g}, got {options[key]!r}")
    return value


class SetpointWatchdog:
    """The executive's latest setpoint ("latest wins"), which turns into a hold once it is older than
    ``SETPOINT_TIMEOUT_S``."""

    def __init__(self, clock: Clock) -> None:
        self._clock = clock
        self._lock = threading.Lock()
        self._command = HOLD
        self._set_s = -math.inf

    def set(self, command: Command) -> None:
        """Replace the setpoint and refresh the watchdog."""
        with self._lock:
            self._command, self._set_s = command, self._clock.now()

    def fresh(self) -> bool:
        """True while the executive has refreshed the setpoint within the timeout."""
        with self._lock:
            return self._clock.now() - self._set_s <= SETPOINT_TIMEOUT_S

    def current(self) -> Command:
        """The setpoint to send now: the latest one, or zero velocity once it has gone stale."""
        with self._lock:
            fresh = self._clock.now() - self._set_s <= SETPOINT_TIMEOUT_S
            return self._command if fresh else HOLD


class MessageQueue:
    """What a drone said, queued for the executive; the same text again within ``repeat_s`` is dropped
    (ArduPilot repeats its pre-arm warnings every 30 s and its arming refusal on every attempt)."""

    def __init__(self, clock: Clock, repeat_s: float = 60.0) -> None:
        self._clock = clock
        self._repeat_s = repeat_s
        self._lock = threading.Lock()
        self._queued: list[str] = []
        self._last_put_s: dict[str, float] = {}

    def put(self, text: str) -> None:
        """Queue ``text`` unless it was queued within ``repeat_s``."""
        now_s = self._clock.now()
        with self._lock:
            if now_s - self._last_put_s.get(text, -math.inf) < self._repeat_s:
                return
            self._last_put_s[text] = now_s
            self._queued.append(text)
        log.info("%s", text)

    def take(self) -> list[str]:
        """The texts queued since the last call, oldest first."""
        with self._lock:
            taken, self._queued = self._queued, []
        return taken


class Worker:
    """A named daemon thread that calls ``step()`` every ``period_s`` (back to back if 0) until stopped.

    ``step`` must return within a bounded time; an exception in it is logged (once while it repeats),
    and the loop goes on after a short pause.
    """

    ERROR_PAUSE_S = 0.05

    def __init__(self, name: str, period_s: float, step: Callable[[], None]) -> None:
        self._period_s = period_s
        self._step = step
        self._stop = threading.Event()
        self._last_error = ""
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> None:
        """Start the thread."""
        self._thread.start()

    def stop(self, timeout_s: float = 2.0) -> None:
        """Ask the thread to stop and wait for it (at most ``timeout_s``)."""
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout_s)

    def _run(self) -> None:
        next_s = time.monotonic()
        while not self._stop.is_set():
            try:
                self._step()
                self._last_error = ""
            except Exception as exc:
                if repr(exc) != self._last_error:
                    log.exception("%s: step failed", self._thread.name)
                self._last_error = repr(exc)
                self._stop.wait(self.ERROR_PAUSE_S)
            next_s += self._period_s
            delay_s = next_s - time.monotonic()
            if delay_s < -self._period_s:  # fell far behind: do not try to catch up in a burst
                next_s, delay_s = time.monotonic(), 0.0
            if delay_s > 0:
                self._stop.wait(delay_s)


def camera_intrinsics(mission: Mission) -> CameraIntrinsics:
    """The intrinsics of the mission's camera (frames are resized to its size)."""
    camera = mission.drone.camera
    return CameraIntrinsics.from_fov(camera.width_px, camera.height_px, camera.hfov_deg, camera.vfov_deg)


def rgb_to_bgr(image_rgb: np.ndarray) -> np.ndarray:
    """An RGB image (what PyAV-based decoders such as djitellopy's and ardrone-sdk's give) as BGR."""
    return np.ascontiguousarray(image_rgb[:, :, ::-1])


NO_FRAME_BACKOFF_S = 0.05


@dataclass
class _Latest:
    frame: Frame | None = None
    seq: int = 0


class ThreadedCamera:
    """Frames from a blocking reader on a named background thread, resized to the mission's camera; latest wins.

    ``open_reader`` runs on that thread (opening a network stream may take seconds) and returns the
    reader; if it raises, the camera logs why and stays dark (``latest()`` keeps returning None).
    A live stream is read as fast as it comes (so no backlog builds up); a ``paced`` source (a file)
    at the mission camera's frame rate.
    """

    def __init__(
        self, name: str, open_reader: Callable[[], FrameReader], mission: Mission, clock: Clock, paced: bool = False,
    ) -> None:
        self._name = name
        self._open_reader = open_reader
        self._reader: FrameReader | None = None
        self._failed = False
        self._clock = clock
        self._intrinsics = camera_intrinsics(mission)
        self._lock = threading.Lock()
        self._latest = _Latest()
        self._worker = Worker(name, 1.0 / mission.drone.camera.fps if paced else 0.0, self._step)

    def start(self) -> None:
        """Start reading frames."""
        self._worker.start()

    def latest(self) -> Frame | None:
        """The newest frame, or None before the first."""
        with self._lock:
            return self._latest.frame

    def close(self) -> None:
        """Stop reading and release the decoder."""
        self._worker.stop()
        if self._reader is not None:
            self._reader.close()

    def _step(self) -> None:
        if self._failed:
            return
        if self._reader is None:
            try:
                self._reader = self._open_reader()
            except Exception as exc:
                self._failed = True
                log.warning("%s: no video: %s", self._name, exc)
                return
        image = self._reader.read()
        if image is None:
            time.sleep(NO_FRAME_BACKOFF_S)
        else:
            self._publish(image)

    def _publish(self, image_bgr: np.ndarray) -> None:
        k = self._intrinsics
        if image_bgr.shape[:2] != (k.height_px, k.width_px):
            image_bgr = cv2.resize(image_bgr, (k.width_px, k.height_px), interpolation=cv2.INTER_AREA)
        with self._lock:
            self._latest = _Latest(Frame(image_bgr, self._clock.now(), self._latest.seq, k), self._latest.seq + 1)


class LinkThreads:
    """A backend's receive and transmit workers and its optional camera, started and stopped together."""

    def __init__(self, rx: Worker, tx: Worker, camera: ThreadedCamera | None) -> None:
        self.rx, self.tx, self.camera = rx, tx, camera

    def start(self) -> None:
        """Start receiving, then transmitting, then the camera."""
        self.rx.start()
        self.tx.start()
        if self.camera is not None:
            self.camera.start()

    def stop(self) -> None:
        """Stop transmitting first (nothing more is sent), then receiving, then the camera."""
        self.tx.stop()
        self.rx.stop()
        if self.camera is not None:
            self.camera.close()


def open_camera(
    source: str, mission: Mission, clock: Clock, name: str, cameras: Mapping[str, CameraFactory],
    pose: Callable[[], VehiclePose | None],
) -> ThreadedCamera:
    """The camera at ``source`` on a thread named ``name``: the installed camera source for its URI scheme
    (``sim://``: the simulator's shaft from ``pose``), else OpenCV's VideoCapture."""
    scheme, sep, _rest = source.partition("://")
    factory = cameras.get(scheme) if sep else None
    if factory is None:
        return opencv_camera(source, mission, clock, name)
    return ThreadedCamera(name, lambda: factory(source, mission, clock, pose), mission, clock)


def opencv_camera(source: str, mission: Mission, clock: Clock, name: str) -> ThreadedCamera:
    """A camera on ``cv2.VideoCapture(source)``: a file (paced at the camera's rate), a device number or a stream URL."""
    return ThreadedCamera(name, lambda: OpenCVReader(source), mission, clock, paced=os.path.isfile(source))


class OpenCVReader:
    """``cv2.VideoCapture(source)``: a file, a device number, or a stream URL (FFmpeg); BGR already."""

    def __init__(self, source: str, read_timeout_s: float = 1.0) -> None:
        params = [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, 5000, cv2.CAP_PROP_READ_TIMEOUT_MSEC, int(1000 * read_timeout_s)]
        self._capture = cv2.VideoCapture(int(source) if source.isdigit() else source, cv2.CAP_ANY, params)
        if not self._capture.isOpened():
            raise ConnectionError(f"cannot open camera {source!r} with OpenCV")

    def read(self) -> np.ndarray | None:
        """The next frame, or None at the end of a file or after the read timeout."""
        ok, image = self._capture.read()
        return image if ok else None

    def close(self) -> None:
        """Release the capture."""
        self._capture.release()
