"""ArduPilot's copter SITL for the tests: a real autopilot, a fresh one per test, started and stopped here.

``ARDUPILOT_SITL`` names the ``arducopter`` binary (its ``copter.parm`` beside it is the default parameter
file). Each vehicle runs in its own folder on its own instance (``-I``: TCP ports 5760 + 10 I and up),
claimed with a lock file so that test processes running side by side never share one. Its SERIAL0 is
reached through a ``MavlinkTap`` (``uri``), which is what the adapter connects to; SERIAL1 is the
harness's own "watch" link: it sets parameters, switches modes as a second ground station would, and
witnesses what the vehicle does. The watch link never sends heartbeats, so the vehicle's ground-station
failsafe hears only the adapter.

Booting runs the simulation ten times faster than the wall clock until the EKF uses GPS (about 40 s of
simulated time), then at the wall clock's pace for the flight, which runs on the wall clock. A start that
dies (ArduPilot's SITL sometimes exits as its first client connects) is retried in a fresh folder. Only
the process started here is stopped, by its pid; it also dies with the test process (PR_SET_PDEATHSIG).
"""

from __future__ import annotations

import ctypes
import fcntl
import math
import os
import random
import signal
import socket
import subprocess
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink import mavutil

from peers.mavlink_tap import MavlinkTap

mavlink = mavutil.mavlink

SITL_ENV = "ARDUPILOT_SITL"
BOOT_SPEEDUP = 10
START_ATTEMPTS = 3
INSTANCES = range(20, 120)
"""Instances tried (ports 5960..6953); 0 and its neighbours are left to a user's own SITL."""
EKF_POS_HORIZ_ABS = 16
EKF_CONST_POS_MODE = 128
WATCH_SYSTEM_ID = 254
ARDUCOPTER_MODE = {"STABILIZE": 0, "GUIDED": 4, "LOITER": 5, "RTL": 6, "LAND": 9, "BRAKE": 17}
PR_SET_PDEATHSIG = 1


def sitl_binary() -> Path | None:
    """The ``arducopter`` named by ``ARDUPILOT_SITL``, or None when unset."""
    value = os.environ.get(SITL_ENV, "")
    return Path(value) if value else None


def _die_with_parent() -> None:
    """In the child before exec: get SIGTERM when the test process dies, however it dies."""
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def _ports(instance: int) -> tuple[int, int, int, int]:
    """SERIAL0, SERIAL1, SERIAL2 (TCP) and the RC input (UDP) of an instance."""
    base = 5760 + 10 * instance
    return base, base + 2, base + 3, 5501 + 10 * instance


def _ports_free(instance: int) -> bool:
    *tcp, udp = _ports(instance)
    for port, kind in [*((p, socket.SOCK_STREAM) for p in tcp), (udp, socket.SOCK_DGRAM)]:
        with socket.socket(socket.AF_INET, kind) as sock:
            try:
                sock.bind(("0.0.0.0", port))
            except OSError:
                return False
    return True


def _claim_instance() -> tuple[int, int]:
    """An instance nobody uses, with its lock file's descriptor (held until ``_release``)."""
    candidates = list(INSTANCES)
    random.shuffle(candidates)
    for instance in candidates:
        fd = os.open(f"/tmp/ropescout-sitl-{instance}.lock", os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        if _ports_free(instance):
            return instance, fd
        os.close(fd)
    raise RuntimeError("no free ArduPilot SITL instance")


def _wait_listening(port: int, process: subprocess.Popen, timeout_s: float) -> bool:
    deadline_s = time.monotonic() + timeout_s
    while time.monotonic() < deadline_s and process.poll() is None:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            return True
        except OSError:
            time.sleep(0.05)
    return False


@dataclass
class Witness:
    """What the watch link saw of the vehicle (times on ``time.monotonic()``)."""

    mode: int | None = None
    armed: bool = False
    altitude_m: float = 0.0
    ekf_flags: int = 0
    prearm_ok: bool = False
    boot_s: float = 0.0
    texts: list[tuple[float, str]] = field(default_factory=list)
    modes: list[tuple[float, int]] = field(default_factory=list)
    armed_changes: list[tuple[float, bool]] = field(default_factory=list)
    params: dict[str, float] = field(default_factory=dict)


class SitlVehicle:
    """One ArduCopter SITL; ``start()``, ``wait_ready()``, fly it at ``uri``, then ``stop()``."""

    def __init__(self, binary: Path, folder: Path) -> None:
        self.binary = binary
        self.folder = folder
        self.defaults = binary.parent / "copter.parm"
        self.instance = -1
        self.process: subprocess.Popen | None = None
        self.tap: MavlinkTap | None = None
        self.watch: mavutil.mavfile | None = None
        self.seen = Witness()
        self.starts = 0
        self._lock_fd: int | None = None
        self._stop = threading.Event()
        self._reader: threading.Thread | None = None

    # ------------------------------------------------------------------------------------- life

    @property
    def uri(self) -> str:
        """Where the adapter connects: the tap in front of SERIAL0."""
        assert self.tap is not None
        return self.tap.uri

    def start(self) -> "SitlVehicle":
        """Start the vehicle (again in a fresh folder if a start dies) and open the tap and the watch link."""
        for attempt in range(1, START_ATTEMPTS + 1):
            self.starts = attempt
            if self._start_once(self.folder / f"start{attempt}"):
                return self
            self._shut_down()
        raise RuntimeError(f"arducopter did not start in {START_ATTEMPTS} attempts (see {self.folder})")

    def _start_once(self, folder: Path) -> bool:
        folder.mkdir(parents=True)
        self.instance, self._lock_fd = _claim_instance()
        serial0, serial1, _serial2, _rc = _ports(self.instance)
        with open(folder / "arducopter.log", "w") as out:
            self.process = subprocess.Popen(
                [str(self.binary), "--model", "quad", "--speedup", str(BOOT_SPEEDUP), "--defaults", str(self.defaults),
                 f"-I{self.instance}", "--sim-address=127.0.0.1"],
                cwd=folder, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, preexec_fn=_die_with_parent,
            )
        if not _wait_listening(serial0, self.process, 10.0):
            return False
        self.tap = MavlinkTap(("127.0.0.1", serial0))  # the sketch starts when SERIAL0 gets its first client
        if not _wait_listening(serial1, self.process, 10.0):
            return False
        self.watch = mavutil.mavlink_connection(f"tcp:127.0.0.1:{serial1}", source_system=WATCH_SYSTEM_ID,
                                                source_component=mavlink.MAV_COMP_ID_MISSIONPLANNER)
        self._stop.clear()
        self._reader = threading.Thread(target=self._read, name="sitl-watch", daemon=True)
        self._reader.start()
        deadline_s = time.monotonic() + 10.0
        while time.monotonic() < deadline_s and self.process.poll() is None:
            if self.seen.mode is not None:
                for name, rate_hz in (("EKF_STATUS_REPORT", 2), ("SYS_STATUS", 2), ("LOCAL_POSITION_NED", 4), ("SYSTEM_TIME", 2)):
                    self._interval(name, rate_hz)
                time.sleep(1.0)  # a start that dies does so within a second of its first client
                return self.process.poll() is None
            time.sleep(0.05)
        return False

    def wait_ready(self, timeout_s: float = 60.0, params: dict[str, float] | None = None) -> float:
        """Wait until the EKF uses GPS and the pre-arm checks pass, set ``params``, then run at the wall clock's
        pace; returns the wall seconds waited."""
        started_s = time.monotonic()
        ready = self._wait(lambda: self.seen.prearm_ok and self.seen.ekf_flags & EKF_POS_HORIZ_ABS
                           and not self.seen.ekf_flags & EKF_CONST_POS_MODE, timeout_s)
        if not ready:
            raise RuntimeError(f"ArduPilot SITL not ready within {timeout_s:g} s (EKF flags {self.seen.ekf_flags:#x})")
        self.set_params({**(params or {}), "SIM_SPEEDUP": 1.0})
        return time.monotonic() - started_s

    def hand_over_early(self, boot_s: float, timeout_s: float = 60.0, params: dict[str, float] | None = None) -> None:
        """Run at the wall clock's pace from ``boot_s`` of simulated time on, before the EKF is ready (a user who
        starts ropescout right after switching the vehicle on)."""
        if not self._wait(lambda: self.seen.boot_s >= boot_s, timeout_s):
            raise RuntimeError(f"ArduPilot SITL did not reach {boot_s:g} s of boot in {timeout_s:g} s")
        self.set_params({**(params or {}), "SIM_SPEEDUP": 1.0})

    def stop(self) -> None:
        """Stop what was started here: the links, then the process (by its pid), then free the instance."""
        self._shut_down()

    def _shut_down(self) -> None:
        self._stop.set()
        if self._reader is not None:
            self._reader.join(2.0)
        if self.watch is not None:
            self.watch.close()
        if self.tap is not None:
            self.tap.close()
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(5.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(5.0)
        if self._lock_fd is not None:
            os.close(self._lock_fd)
        self.watch, self.tap, self._reader, self._lock_fd = None, None, None, None

    # ------------------------------------------------------------------------------ watch link

    def set_params(self, params: dict[str, float], timeout_s: float = 3.0) -> None:
        """PARAM_SET each, confirmed by the vehicle's PARAM_VALUE."""
        assert self.watch is not None
        for name, value in params.items():
            self.seen.params.pop(name, None)
            for _ in range(3):
                self.watch.mav.param_set_send(1, 1, name.encode(), float(value), mavlink.MAV_PARAM_TYPE_REAL32)
                if self._wait(lambda: name in self.seen.params, timeout_s / 3):
                    break
            if not math.isclose(self.seen.params.get(name, math.nan), value, rel_tol=1e-5, abs_tol=1e-6):
                raise RuntimeError(f"ArduPilot SITL did not take {name}={value}")

    def set_mode(self, mode: str) -> float:
        """Switch the vehicle's mode from the watch link (another ground station); returns when it was sent."""
        assert self.watch is not None
        self.watch.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                         ARDUCOPTER_MODE[mode], 0, 0, 0, 0, 0)
        return time.monotonic()

    def wait_for(self, condition, timeout_s: float) -> bool:
        """Poll ``condition()`` (reading ``seen``) until it holds or the time is up."""
        return self._wait(condition, timeout_s)

    def texts(self) -> list[str]:
        """Every STATUSTEXT the vehicle sent on the watch link."""
        return [text for _t, text in list(self.seen.texts)]

    def _interval(self, name: str, rate_hz: float) -> None:
        assert self.watch is not None
        message_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
        self.watch.mav.command_long_send(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, message_id, 1e6 / rate_hz, 0, 0, 0, 0, 0)

    def _wait(self, condition, timeout_s: float) -> bool:
        deadline_s = time.monotonic() + timeout_s
        while time.monotonic() < deadline_s:
            if condition():
                return True
            if self.process is None or self.process.poll() is not None:
                return False
            time.sleep(0.05)
        return bool(condition())

    def _read(self) -> None:
        assert self.watch is not None
        seen = self.seen
        while not self._stop.is_set():
            try:
                msg = self.watch.recv_match(blocking=True, timeout=0.1)
            except OSError:
                return
            if msg is None:
                continue
            now_s, kind = time.monotonic(), msg.get_type()
            if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
                armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                if msg.custom_mode != seen.mode:
                    seen.modes.append((now_s, msg.custom_mode))
                if armed != seen.armed:
                    seen.armed_changes.append((now_s, armed))
                seen.mode, seen.armed = msg.custom_mode, armed
            elif kind == "EKF_STATUS_REPORT":
                seen.ekf_flags = msg.flags
            elif kind == "SYS_STATUS":
                seen.prearm_ok = bool(msg.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK)
            elif kind == "LOCAL_POSITION_NED":
                seen.altitude_m = -msg.z
            elif kind == "SYSTEM_TIME":
                seen.boot_s = msg.time_boot_ms / 1000
            elif kind == "STATUSTEXT":
                seen.texts.append((now_s, msg.text))
            elif kind == "PARAM_VALUE":
                seen.params[msg.param_id] = msg.param_value
