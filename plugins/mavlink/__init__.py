"""The "mavlink" drone backend: PX4 and ArduPilot multicopters through pymavlink (``ropescout[mavlink]``).

Importing this plugin never imports pymavlink, so ``load_plugins()`` works without the extra; making
the drone without it raises a ``ConnectionError`` that names the extra.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mission import hookimpl
from mission.api import DroneBackend

if TYPE_CHECKING:
    from mission.api import Clock, Mission
    from plugins.mavlink.drone import MavlinkDrone


def make_mavlink_drone(mission: "Mission", clock: "Clock") -> "MavlinkDrone":
    """A MavlinkDrone for ``mission.drone.uri`` (raises ``ConnectionError`` without pymavlink or on a bad URI)."""
    from plugins.mavlink.drone import MavlinkDrone

    return MavlinkDrone(mission, clock)


@hookimpl
def ropescout_drone_backends() -> dict[str, DroneBackend]:
    """The "mavlink" backend, on the wall clock."""
    return {"mavlink": DroneBackend(make=make_mavlink_drone, simulated=False)}
