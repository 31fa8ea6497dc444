"""Bounded polling for the backend tests: wait for a condition, and act the executive through a link cut."""

from __future__ import annotations

import time
from typing import Callable

from mission.drone import Drone

POLL_S = 0.02


def wait_until(condition: Callable[[], bool], timeout_s: float, step_s: float = POLL_S) -> bool:
    """Poll ``condition`` until it holds or ``timeout_s`` has passed; True if it held."""
    deadline_s = time.monotonic() + timeout_s
    while time.monotonic() < deadline_s:
        if condition():
            return True
        time.sleep(step_s)
    return condition()


def poll_through_cut(drone: Drone, cut_s: float) -> tuple[list[float], float]:
    """Call ``hold()`` and ``telemetry()`` every 20 ms until just before a link cut of ``cut_s`` (started
    just now) ends, like a ticking executive; the link ages seen after the first 0.2 s (a datagram already
    on its way may still land then) and the slowest call."""
    start_s = time.monotonic()
    ages, slowest_call_s = [], 0.0
    while time.monotonic() < start_s + cut_s - 0.1:
        call_s = time.monotonic()
        drone.hold()
        age_s = drone.telemetry().link_age_s
        slowest_call_s = max(slowest_call_s, time.monotonic() - call_s)
        if call_s > start_s + 0.2:
            ages.append(age_s)
        time.sleep(POLL_S)
    return ages, slowest_call_s
