"""Command procedures (take-off, land, emergency stop) as steps the link thread advances without blocking.

Each ``run`` returns ``DONE``, ``WAITING``, or any other string: the reason the procedure failed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Literal, Protocol

from plugins.mavlink.protocol import (
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_IN_PROGRESS,
    result_name,
)
from plugins.mavlink.state import Ack

DONE, WAITING = "done", "waiting"
StreamMode = Literal["setpoints", "climb", "quiet"]
"""What the setpoint stream does while a step runs: the executive's setpoints, a take-off climb
(PX4, while the executive is silent), or nothing (ArduPilot's own take-off must not be disturbed)."""


class StepLink(Protocol):
    """What a step may ask of the link."""

    def ack_since(self, command: int, since_s: float) -> Ack | None:
        """The vehicle's answer to ``command`` if it came at or after ``since_s``."""

    def send_command(self, command: int, params: tuple[float, ...], confirmation: int) -> None:
        """COMMAND_LONG to the autopilot."""

    def status_text(self) -> str:
        """The vehicle's recent warnings."""


@dataclass
class CommandStep:
    """Send a COMMAND_LONG and wait for its COMMAND_ACK, re-sending while unanswered.

    ``attempts`` None re-sends until accepted, through refusals too (land, emergency stop); ``done_when`` ends the step early
    once the vehicle shows the effect (a landed vehicle need not acknowledge a land command any more);
    it is asked only after the first send, as the vehicle's state may lag (its heartbeat comes at 1 Hz).
    """

    label: str
    command: int
    params: tuple[float, ...]
    attempts: int | None = 3
    ack_timeout_s: float = 1.0
    done_when: Callable[[], bool] | None = None
    stream: StreamMode = "setpoints"
    _first_sent_s: float | None = field(default=None, init=False)
    _last_sent_s: float = field(default=0.0, init=False)
    _tries: int = field(default=0, init=False)

    def run(self, link: StepLink, now_s: float) -> str:
        """Advance: send or re-send, and read the answer (sent at least once, whatever ``done_when`` says)."""
        if self._tries and self.done_when is not None and self.done_when():
            return DONE
        ack = link.ack_since(self.command, self._first_sent_s) if self._first_sent_s is not None else None
        if ack is not None and ack.result == MAV_RESULT_ACCEPTED:
            return DONE
        in_progress = ack is not None and ack.result == MAV_RESULT_IN_PROGRESS
        if ack is not None and not in_progress and self.attempts is not None:
            text = link.status_text()
            return f"{self.label} refused by the vehicle ({result_name(ack.result)})" + (f": {text}" if text else "")
        waiting_s = self.ack_timeout_s * (3 if in_progress else 1)
        if self._first_sent_s is None or now_s - self._last_sent_s >= waiting_s:
            if self.attempts is not None and self._tries >= self.attempts:
                return f"no answer to {self.label} after {self._tries} tries"
            link.send_command(self.command, self.params, min(self._tries, 255))
            self._first_sent_s = now_s if self._first_sent_s is None else self._first_sent_s
            self._last_sent_s = now_s
            self._tries += 1
        return WAITING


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
