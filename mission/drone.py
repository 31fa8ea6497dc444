"""The drone interface every backend implements: synchronous, non-blocking, polled by the tree tick.

Setpoints are "latest wins". Every backend keeps its own link alive and holds position when the
executive stops refreshing setpoints for ``SETPOINT_TIMEOUT_S``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Protocol, runtime_checkable

import numpy as np

from mission.types import Frame, Telemetry, VehiclePose

if TYPE_CHECKING:
    from mission.clock import Clock
    from mission.load.mission_file import Mission

SETPOINT_TIMEOUT_S = 0.5


@runtime_checkable
class Drone(Protocol):
    def connect(self) -> None:
        """Open the link; raise ``ConnectionError`` with a clear message if it cannot."""

    def close(self) -> None:
        """Close the link and release resources."""

    def takeoff(self) -> None:
        """Start a take-off to the backend's hover height; returns at once."""

    def land(self) -> None:
        """Start landing where the drone is; returns at once."""

    def hold(self) -> None:
        """Hold position (zero velocity setpoint)."""

    def emergency_stop(self) -> None:
        """Cut the motors."""

    def set_velocity(self, forward_m_s: float, right_m_s: float, down_m_s: float, yaw_rate_rad_s: float) -> None:
        """Body-frame velocity setpoint."""

    def telemetry(self) -> Telemetry:
        """The latest telemetry snapshot."""

    def frame(self) -> Frame | None:
        """The latest camera frame, or None if none has arrived yet."""

    def messages(self) -> list[str]:
        """What the vehicle said since the last call, oldest first, in its own words (an autopilot's status texts,
        the simulator's injected faults); the executive writes each into the flight's events."""


@dataclass(frozen=True)
class DroneBackend:
    """A way to get a drone: ``make(mission, clock)`` returns it, not yet connected. A ``simulated`` one runs on
    simulated time. ``prepare(mission)``, if given, returns the mission as this backend will fly it; the loader
    applies it to every mission that names the backend (the simulator draws a randomised shaft there)."""

    make: "Callable[[Mission, Clock], Drone]"
    simulated: bool = False
    prepare: "Callable[[Mission], Mission] | None" = None


class FrameReader(Protocol):
    """A camera a backend reads on its own thread: ``read()`` blocks until the next image (HxWx3 uint8 BGR) or
    returns None if none came within the reader's own short timeout; ``close()`` releases it."""

    def read(self) -> np.ndarray | None:
        """The next BGR image, or None."""

    def close(self) -> None:
        """Release the camera."""


CameraFactory = Callable[[str, "Mission", "Clock", Callable[[], "VehiclePose | None"]], FrameReader]
"""A camera source for a URI scheme (``ropescout_camera_sources``): ``factory(uri, mission, clock, pose)`` opens
``uri``; ``pose()`` is the drone's latest own estimate of where it is (None before it has one), for a
source that renders a simulated view (``sim://``). Raising ``ConnectionError`` says the camera cannot open."""
