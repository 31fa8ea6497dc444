"""Bounded polling for the backend tests: wait for a condition, and act the executive through a link cut.

The bounds here are hang bounds, far above what a quiet machine needs, because these tests run beside
other work (``pytest -n auto`` on shared 2-core machines): a starved thread may be late, never wrong.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Protocol

from mission.drone import SETPOINT_TIMEOUT_S, Drone

POLL_S = 0.02
NEVER_BLOCKS_S = 0.5
"""A hang bound for one ``hold()`` + ``telemetry()``: 10x their worst on a quiet machine (under 50 ms). A
call that waited on the link would wait out the whole cut (1.2 s), so this still tells the two apart."""
IN_FLIGHT_S = 0.3
"""After a cut starts, a datagram already on its way may still be read this long after (a busy reader)."""


class CuttablePeer(Protocol):
    """A loopback peer that can go silent both ways (tests/peers/*)."""

    cut_until_s: float

    def cut_link(self, seconds: float) -> None: ...


@dataclass(frozen=True)
class CutPoll:
    """What a ticking executive saw through a link cut; times on ``time.monotonic()``."""

    cut_start_s: float
    cut_end_s: float
    samples: list[tuple[float, float, float]]
    """(call started, link age it returned, call ended) for every poll."""

    @property
    def slowest_call_s(self) -> float:
        return max(end_s - start_s for start_s, _age_s, end_s in self.samples)

    def silent_samples(self) -> list[tuple[float, float]]:
        """(call started, link age) of the calls made wholly while nothing could be heard: past the data
        in flight at the cut, and ended before the link came back."""
        return [(start_s, age_s) for start_s, age_s, end_s in self.samples
                if start_s > self.cut_start_s + IN_FLIGHT_S and end_s < self.cut_end_s]

    def assert_link_age_honest_and_calls_unblocked(self) -> None:
        """Through the silence the link age only grows, and by at least the silence so far (measured on the
        same clock as the cut); no call waited on the link."""
        silent = self.silent_samples()
        assert len(silent) >= 3, f"only {len(silent)} polls inside the cut"
        ages = [age_s for _start_s, age_s in silent]
        assert ages == sorted(ages), ages
        assert all(age_s >= start_s - (self.cut_start_s + IN_FLIGHT_S) for start_s, age_s in silent), (self.cut_start_s, silent)
        assert self.slowest_call_s < NEVER_BLOCKS_S, f"a call took {self.slowest_call_s:.3f} s"


def wait_until(condition: Callable[[], bool], timeout_s: float, step_s: float = POLL_S) -> bool:
    """Poll ``condition`` until it holds or ``timeout_s`` has passed; True if it held. Give a hang bound
    (10x what a quiet machine needs): a busy machine only makes the wait longer."""
    deadline_s = time.monotonic() + timeout_s
    while time.monotonic() < deadline_s:
        if condition():
            return True
        time.sleep(step_s)
    return condition()


def poll_through_cut(drone: Drone, peer: CuttablePeer, cut_s: float) -> CutPoll:
    """Cut ``peer``'s link for ``cut_s`` and call ``hold()`` and ``telemetry()`` every 20 ms until it is
    back, like a ticking executive."""
    cut_start_s = time.monotonic()
    peer.cut_link(cut_s)
    samples = []
    while time.monotonic() < peer.cut_until_s:
        call_s = time.monotonic()
        drone.hold()
        age_s = drone.telemetry().link_age_s
        samples.append((call_s, age_s, time.monotonic()))
        time.sleep(POLL_S)
    return CutPoll(cut_start_s, peer.cut_until_s, samples)


def runs(values: list[object]) -> list[object]:
    """``values`` with repeats in a row collapsed: [a, a, b, b, a] -> [a, b, a]."""
    return [value for i, value in enumerate(values) if i == 0 or value != values[i - 1]]


def assert_watchdog_held(received: list[tuple[float, object]], set_s: float, moving: object, held: object) -> None:
    """The executive set ``moving`` at ``set_s`` (taken just before the call) and then went quiet; ``received``
    is what the peer got after ``set_s`` (its arrival times, on ``time.monotonic()``). The stream carried
    ``moving``, then ``held`` for good, and the first hold arrived no sooner than ``SETPOINT_TIMEOUT_S`` after
    ``set_s``: a datagram cannot arrive before it was sent, so a late thread only makes the hold later."""
    seen = runs([value for _time_s, value in received])
    if seen and seen[0] == held:
        seen = seen[1:]  # the hold streamed before the setpoint, still arriving
    assert seen == [moving, held], seen
    after_moving = next(i for i, (_time_s, value) in enumerate(received) if value == moving)
    first_hold_s = next(time_s for time_s, value in received[after_moving:] if value == held)
    assert first_hold_s >= set_s + SETPOINT_TIMEOUT_S, (first_hold_s - set_s)


def wait_for_hold(received: Callable[[], list[tuple[float, object]]], moving: object, held: object, count: int = 5) -> bool:
    """Wait (hang bound 10 s) until ``count`` holds have arrived after a ``moving`` setpoint."""
    def holding() -> bool:
        values = [value for _time_s, value in received()]
        return moving in values and values[values.index(moving):].count(held) >= count
    return wait_until(holding, 10.0)
