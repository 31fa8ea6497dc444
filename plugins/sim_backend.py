"""The simulator as the default drone backend ("sim"), registered like any third-party plugin."""

from __future__ import annotations

from mission import hookimpl
from mission.drone import DroneBackend
from mission.sim.drone import SimDrone


@hookimpl
def ropescout_drone_backends() -> dict[str, DroneBackend]:
    """The "sim" backend: a SimDrone in the mission's simulated shaft, on simulated time."""
    return {"sim": DroneBackend(make=SimDrone, simulated=True)}
