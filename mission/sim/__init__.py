"""The simulator: a torch-lit lift shaft with hoist ropes, and a quadrotor flying in it.

``scene`` places the shaft, ropes and defects; ``render`` draws the camera's view and its exact labels;
``dynamics`` and ``battery`` are the flight model; ``faults`` schedules the faults a mission injects;
``drone.SimDrone`` puts them behind the ``Drone`` interface; ``truth.SimTruth`` is the separate channel that
only tests and evaluation read.

Registered through the entry point ``sim`` like any third-party plugin: it offers the ``sim`` drone backend.
"""

from __future__ import annotations

from mission import hookimpl
from mission.drone import DroneBackend
from mission.sim.drone import SimDrone
from mission.sim.render import Pose, render_view, rope_truth_in_view
from mission.sim.scene import Scene
from mission.sim.truth import SimTruth

__all__ = ["Pose", "Scene", "SimDrone", "SimTruth", "render_view", "rope_truth_in_view"]


@hookimpl
def ropescout_drone_backends() -> dict[str, DroneBackend]:
    """The "sim" backend: a SimDrone in the mission's simulated shaft, on simulated time."""
    return {"sim": DroneBackend(make=SimDrone, simulated=True)}


@hookimpl
def ropescout_flight_plugins(drone: object) -> list[object]:
    """A simulated flight's plugin faults, wrapping the recognition hook."""
    return [drone.plugin_faults] if isinstance(drone, SimDrone) else []
