"""The simulator: a torch-lit lift shaft with hoist ropes, and a quadrotor flying in it.

``scene`` places the shaft, ropes and defects; ``render`` draws the camera's view and its exact labels;
``dynamics`` and ``battery`` are the flight model; ``faults`` schedules the faults a mission injects;
``drone.SimDrone`` puts them behind the ``Drone`` interface; ``camera.ShaftCamera`` is the shaft as the camera of
a real autopilot (``sim://``); ``truth.SimTruth`` is the separate channel that only tests and evaluation read.

A plugin registered through the entry point ``sim`` like any third-party one, importing only ``mission.api``:
it offers the ``sim`` drone backend (which prepares the missions it flies: ``sim.randomise``), the ``sim://``
camera source (the shaft rendered from the pose a real autopilot reports), the model of the mission's ``sim`` section, the hook wrapper that injects plugin faults into a simulated flight, and the
``dataset`` and ``campaign`` commands.
"""

from __future__ import annotations

from mission import hookimpl
from mission.api import CameraFactory, CliCommand, DroneBackend, Mission
from mission.sim.camera import open_shaft_camera
from mission.sim.campaign_command import CAMPAIGN_COMMAND
from mission.sim.dataset import DATASET_COMMAND, write_dataset
from mission.sim.drone import SimDrone
from mission.sim.randomise import randomised
from mission.sim.render import Pose, render_view, rope_truth_in_view
from mission.sim.scene import Scene
from mission.sim.settings import SimSettings
from mission.sim.truth import SimTruth

__all__ = ["Pose", "Scene", "SimDrone", "SimSettings", "SimTruth", "render_view", "rope_truth_in_view", "write_dataset"]


@hookimpl
def ropescout_options_model() -> type[SimSettings]:
    """The model of the mission's ``sim`` section."""
    return SimSettings


@hookimpl
def ropescout_drone_backends() -> dict[str, DroneBackend]:
    """The "sim" backend: a SimDrone in the mission's simulated shaft, on simulated time."""
    return {"sim": DroneBackend(make=SimDrone, simulated=True, prepare=prepare_mission)}


def prepare_mission(mission: Mission) -> Mission:
    """The mission as the simulator flies it: where ``sim.start_*`` alone says where the drone stands, that is also
    where the mission says it was put (``building.takeoff``); with ``sim.randomise``, the shaft drawn from the seed."""
    sim = SimSettings.of(mission)
    if "takeoff" not in mission.building.model_fields_set and (sim.start_offset_m, sim.start_distance_m) != (None, None):
        offset_m, distance_m = sim.start_xy_m(mission)
        takeoff = mission.building.takeoff.model_copy(update={"offset_m": offset_m, "distance_m": distance_m})
        mission = mission.model_copy(update={"building": mission.building.model_copy(update={"takeoff": takeoff})})
    return randomised(mission, sim) if sim.randomise else mission


@hookimpl
def ropescout_camera_sources() -> dict[str, CameraFactory]:
    """``sim://``: the mission's simulated shaft, seen from the pose a real autopilot reports (e.g. ArduPilot SITL)."""
    return {"sim": open_shaft_camera}


@hookimpl
def ropescout_flight_plugins(drone: object) -> list[object]:
    """A simulated flight's plugin faults, wrapping the recognition hook."""
    return [drone.plugin_faults] if isinstance(drone, SimDrone) else []


@hookimpl
def ropescout_cli_commands() -> list[CliCommand]:
    """``ropescout dataset`` (labelled frames from the simulator) and ``ropescout campaign`` (many randomised flights)."""
    return [DATASET_COMMAND, CAMPAIGN_COMMAND]
