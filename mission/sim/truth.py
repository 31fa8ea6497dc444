"""The simulator's truth channel: what really happened, for tests and evaluation only (never for plugins)."""

from __future__ import annotations

from dataclasses import dataclass

from mission.api import CameraIntrinsics
from mission.sim.render import Pose, rope_truth_in_view
from mission.sim.scene import Scene


@dataclass(frozen=True)
class SimTruth:
    """The true state of a simulated flight at one instant, and of the latest camera frame."""

    time_s: float
    pose: Pose
    velocity_m_s: tuple[float, float, float]
    """World-frame (x, y, z) velocity."""
    mode: str
    crashed: bool
    hit: str | None
    """What the drone crashed into ("right wall", "rope 2", "floor", "battery empty"), or None."""
    crashed_at_s: float | None
    battery_fraction: float
    flight_time_s: float | None
    """Time since ``takeoff()`` was called, or None before."""
    scene: Scene
    intrinsics: CameraIntrinsics
    frame_seq: int | None
    frame_pose: Pose | None
    frame_blackout: bool
    active_faults: tuple[str, ...] = ()
    """Kinds of the sim.faults active now."""

    def rope_truth_in_view(self) -> list[dict]:
        """Labels of the latest frame (the one ``frame()`` returns): [] before the first or when it is black."""
        if self.frame_pose is None or self.frame_blackout:
            return []
        return rope_truth_in_view(self.scene, self.frame_pose, self.intrinsics)
