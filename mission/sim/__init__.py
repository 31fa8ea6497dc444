"""The simulator: a torch-lit lift shaft with hoist ropes, and a quadrotor flying in it.

``scene`` places the shaft, ropes and defects; ``render`` draws the camera's view and its exact labels;
``dynamics`` and ``battery`` are the flight model; ``faults`` schedules the faults a mission injects;
``drone.SimDrone`` puts them behind the ``Drone`` interface; ``truth.SimTruth`` is the separate channel that
only tests and evaluation read.
"""

from mission.sim.drone import SimDrone
from mission.sim.render import Pose, render_view, rope_truth_in_view
from mission.sim.scene import Scene
from mission.sim.truth import SimTruth

__all__ = ["Pose", "Scene", "SimDrone", "SimTruth", "render_view", "rope_truth_in_view"]
