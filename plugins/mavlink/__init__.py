"""The "mavlink" drone backend: PX4 and ArduPilot multicopters through pymavlink (``ropescout[mavlink]``).

Importing this plugin never imports pymavlink, so ``load_plugins()`` works without the extra; making
the drone without it raises a ``ConnectionError`` that names the extra.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Callable

from mission import hookimpl
from mission.api import CameraFactory, DroneBackend

if TYPE_CHECKING:
    from mission.api import Clock, Mission
    from plugins.mavlink.drone import MavlinkDrone


def mavlink_drone_maker(cameras: Mapping[str, CameraFactory]) -> "Callable[[Mission, Clock], MavlinkDrone]":
    """``make(mission, clock)`` for a MavlinkDrone whose ``camera=`` URI may name one of ``cameras``' schemes."""

    def make_mavlink_drone(mission: "Mission", clock: "Clock") -> "MavlinkDrone":
        """A MavlinkDrone for ``mission.drone.uri`` (raises ``ConnectionError`` without pymavlink or on a bad URI)."""
        from plugins.mavlink.drone import MavlinkDrone

        return MavlinkDrone(mission, clock, cameras)

    return make_mavlink_drone


@hookimpl
def ropescout_drone_backends(cameras: Mapping[str, CameraFactory]) -> dict[str, DroneBackend]:
    """The "mavlink" backend, on the wall clock; its camera may be any installed camera source (``sim://``)."""
    return {"mavlink": DroneBackend(make=mavlink_drone_maker(cameras), simulated=False)}
