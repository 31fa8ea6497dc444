"""Command procedures (take-off, land, emergency stop) as steps the link thread advances without blocking.

Each ``run`` returns ``DONE``, ``WAITING``, or any other string: the reason the procedure failed, in the
vehicle's own words where it gave some (its STATUSTEXT around the refusal).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Callable, Literal, Protocol

from plugins.mavlink.protocol import MAV_RESULT_ACCEPTED, MAV_RESULT_IN_PROGRESS, MAV_RESULT_TEMPORARILY_REJECTED, result_name
from plugins.mavlink.state import Ack

DONE, WAITING = "done", "waiting"
StreamMode = Literal["setpoints", "climb", "quiet"]
"""What the setpoint stream does while a step runs: the executive's setpoints, a take-off climb
(PX4, while the executive is silent), or nothing (ArduPilot is sent no setpoint before its take-off)."""

NOT_READY = re.compile(
    r"position estimate|waiting|\bekf|\bahrs|\bgps|3d fix|settling|inconsistent|initiali[sz]|not ready", re.IGNORECASE,
)
"""Refusals that waiting cures: the estimator, the GPS or the sensors are still starting. ArduCopter 4.7
in SITL says "Arm: Need Position Estimate" for its first 40 s; others say "PreArm: EKF3 waiting for GPS
config data", "AHRS: waiting for home", "PreArm: Gyros inconsistent", PX4 "Preflight Fail: ekf2 ...".
Anything else ("PreArm: Compass not calibrated", "Arm: Throttle too high") ends the procedure at once."""
NOT_READY_RETRY_S = 2.0
REASON_WAIT_S = 0.3
"""ArduPilot sends the STATUSTEXT that says why just after the refusing COMMAND_ACK: wait this long for it."""


def says_not_ready(result: int, reason: str) -> bool:
    """True if a refusal is the vehicle saying "not yet" (its estimator, GPS or sensors are starting)."""
    return result == MAV_RESULT_TEMPORARILY_REJECTED or bool(NOT_READY.search(reason))


class StepLink(Protocol):
    """What a step may ask of the link."""

    def ack_since(self, command: int, since_s: float) -> Ack | None:
        """The vehicle's answer to ``command`` if it came at or after ``since_s``."""

    def send_command(self, command: int, params: tuple[float, ...], confirmation: int) -> None:
        """COMMAND_LONG to the autopilot."""

    def warnings_since(self, since_s: float) -> str:
        """The vehicle's warnings since ``since_s``."""

    def notice(self, text: str) -> None:
        """Hand a message to the executive (its events and report)."""


@dataclass
class CommandStep:
    """Send a COMMAND_LONG and wait for its COMMAND_ACK, re-sending while unanswered.

    ``attempts`` None re-sends until accepted, through refusals too (land, emergency stop); ``done_when`` ends the step early
    once the vehicle shows the effect (a landed vehicle need not acknowledge a land command any more);
    it is asked only after the first send, as the vehicle's state may lag (its heartbeat comes at 1 Hz).
    ``retry_not_ready`` re-sends every ``NOT_READY_RETRY_S``, without limit, while the vehicle refuses
    because it is not ready yet (``says_not_ready``); the caller bounds the wait (the take-off stage's timeout).
    """

    label: str
    command: int
    params: tuple[float, ...]
    attempts: int | None = 3
    ack_timeout_s: float = 1.0
    done_when: Callable[[], bool] | None = None
    stream: StreamMode = "setpoints"
    retry_not_ready: bool = False
    _window_s: float | None = field(default=None, init=False)
    """Answers count from here: the first send, or the re-send after a not-ready refusal."""
    _last_sent_s: float = field(default=0.0, init=False)
    _tries: int = field(default=0, init=False)
    """Sends in the current window (MAVLink's confirmation field counts re-transmissions of one request)."""
    _waiting_since_s: float | None = field(default=None, init=False)
    """When the vehicle first said it was not ready."""
    not_ready_reason: str | None = field(default=None, init=False)
    """What the vehicle said on its latest not-ready refusal, while the step retries."""

    def run(self, link: StepLink, now_s: float) -> str:
        """Advance: send or re-send, and read the answer (sent at least once, whatever ``done_when`` says)."""
        if self._tries and self.done_when is not None and self.done_when():
            return DONE
        ack = link.ack_since(self.command, self._window_s) if self._window_s is not None else None
        if ack is not None and ack.result == MAV_RESULT_ACCEPTED:
            if self._waiting_since_s is not None:
                link.notice(f"{self.label} accepted after {now_s - self._waiting_since_s:.0f} s of waiting for the vehicle")
            return DONE
        in_progress = ack is not None and ack.result == MAV_RESULT_IN_PROGRESS
        if ack is not None and not in_progress and self.attempts is not None:
            return self._refused(link, ack, now_s)
        waiting_s = self.ack_timeout_s * (3 if in_progress else 1)
        if self._window_s is None or now_s - self._last_sent_s >= waiting_s:
            if self.attempts is not None and self._tries >= self.attempts:
                return f"no answer to {self.label} after {self._tries} tries"
            self._send(link, now_s)
        return WAITING

    def _refused(self, link: StepLink, ack: Ack, now_s: float) -> str:
        """A refusal: wait briefly for the vehicle's reason, then retry (not ready yet) or fail with it."""
        reason = link.warnings_since(ack.time_s - REASON_WAIT_S)
        if not reason and now_s - ack.time_s < REASON_WAIT_S:
            return WAITING
        if self.retry_not_ready and says_not_ready(ack.result, reason):
            self.not_ready_reason = reason or result_name(ack.result)
            if self._waiting_since_s is None:  # said once; what the vehicle says on later refusals is in its own messages
                self._waiting_since_s = ack.time_s
                link.notice(f"{self.label} refused by the vehicle, not ready yet (retrying every "
                            f"{NOT_READY_RETRY_S:g} s): {reason or result_name(ack.result)}")
            if now_s - ack.time_s >= NOT_READY_RETRY_S:
                self._send(link, now_s)
            return WAITING
        return f"{self.label} refused by the vehicle ({result_name(ack.result)})" + (f": {reason}" if reason else "")

    def _send(self, link: StepLink, now_s: float) -> None:
        """Send the command; a re-send after a refusal is a new request, with a new window for its answer."""
        if self._window_s is None or link.ack_since(self.command, self._window_s) is not None:
            self._window_s, self._tries = now_s, 0
        link.send_command(self.command, self.params, min(self._tries, 255))
        self._last_sent_s = now_s
        self._tries += 1


@dataclass
class WaitStep:
    """Wait until ``until()`` holds; fail after ``timeout_s``."""

    label: str
    until: Callable[[], bool]
    timeout_s: float
    stream: StreamMode = "setpoints"
    _start_s: float | None = field(default=None, init=False)

    def run(self, link: StepLink, now_s: float) -> str:
        """Check the condition and the time."""
        self._start_s = now_s if self._start_s is None else self._start_s
        if self.until():
            return DONE
        if now_s - self._start_s > self.timeout_s:
            return f"{self.label}: not done within {self.timeout_s:g} s"
        return WAITING


Step = CommandStep | WaitStep
