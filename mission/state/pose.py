"""The pose estimate: where the drone is in the shaft, the one estimate the rope map, the cage, the search
and the stages all steer by.

Two horizontal frames: the take-off frame (metres, origin at the take-off spot, x to the right and y forward
as the camera looked at take-off) and the body frame (forward and right as the drone faces now). Yaw is
clockwise seen from above, from the take-off heading.

The position is dead reckoning of the telemetry's body velocity, pulled towards the position that a rope
sighting gives (the ropes hang still, where the technician said the drone was put in front of them), with
the velocity-estimate bias learned while the rope is in sight. Only sightings nearer than
``safety.cage.fix_within_m`` count: the torch-lit distance models are trusted about the stand-off. Pure dead
reckoning drifts tens of centimetres in half a minute, and its bias is the autopilot's own, so the drone
drifts blind exactly where the integration cannot see it; the learned bias carries a sighting through a
blind spell. A wrong sighting moves the estimate by at most ``MAX_FIX_SPEED_M_S``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from mission.types import Telemetry

if TYPE_CHECKING:
    from mission.load.mission_file import Mission


def body_to_frame(yaw_rad: float, forward: float, right: float) -> np.ndarray:
    """A body-frame (forward, right) vector in the take-off frame."""
    sin_yaw, cos_yaw = math.sin(yaw_rad), math.cos(yaw_rad)
    return np.array([forward * sin_yaw + right * cos_yaw, forward * cos_yaw - right * sin_yaw])


def frame_to_body(yaw_rad: float, xy: np.ndarray) -> tuple[float, float]:
    """A take-off-frame vector as body-frame (forward, right) components."""
    sin_yaw, cos_yaw = math.sin(yaw_rad), math.cos(yaw_rad)
    return float(xy[0] * sin_yaw + xy[1] * cos_yaw), float(xy[0] * cos_yaw - xy[1] * sin_yaw)


FIX_GAIN_PER_S = 1.5
"""How fast a sighting pulls the position estimate towards itself."""
BIAS_GAIN_PER_S2 = 0.6
"""How fast sightings teach the velocity bias (with FIX_GAIN_PER_S: about critically damped, 5 s to learn)."""
MAX_FIX_SPEED_M_S = 0.3
MAX_BIAS_M_S = 0.5
MAX_FIX_GAP_S = 0.2
"""A sighting after a longer gap corrects as if it came this soon after the last one."""


class PoseEstimate:
    """Where the drone is in the take-off frame: dead reckoning, corrected by rope sightings, with a learned bias."""

    def __init__(self, rope_group_xy_m: tuple[float, float], fix_within_m: float) -> None:
        self.rope_group_xy_m = np.array(rope_group_xy_m, dtype=float)
        self.fix_within_m = fix_within_m
        self.xy_m = np.zeros(2)
        self.yaw_rad = 0.0
        self.bias_m_s = np.zeros(2)
        """Learned (forward, right) bias of the telemetry's body velocity."""
        self._last_time_s: float | None = None
        self._last_fix_s: float | None = None

    @classmethod
    def from_mission(cls, mission: "Mission") -> "PoseEstimate":
        """An estimate that knows where the technician placed the drone in front of the ropes."""
        takeoff = mission.building.takeoff
        return cls((-takeoff.offset_m, takeoff.distance_m), mission.safety.cage.fix_within_m)

    def integrate_telemetry(self, telemetry: Telemetry) -> None:
        """Advance the position by the bias-corrected body velocity since the last telemetry; a snapshot no
        newer than the last (a frozen or delayed link) adds nothing."""
        if self._last_time_s is not None:
            if telemetry.time_s <= self._last_time_s:
                return
            dt_s = telemetry.time_s - self._last_time_s
            forward_m_s = telemetry.velocity_forward_m_s - self.bias_m_s[0]
            right_m_s = telemetry.velocity_right_m_s - self.bias_m_s[1]
            self.xy_m = self.xy_m + dt_s * body_to_frame(telemetry.yaw_rad, forward_m_s, right_m_s)
        self._last_time_s = telemetry.time_s
        self.yaw_rad = telemetry.yaw_rad

    def observe_rope(self, distance_m: float, group_lateral_m: float, time_s: float) -> None:
        """Pull the position towards where a sighting of the rope group puts the drone, and learn the bias."""
        if distance_m > self.fix_within_m:
            return
        sighted_xy_m = self.rope_group_xy_m - body_to_frame(self.yaw_rad, distance_m, group_lateral_m)
        gap_s = MAX_FIX_GAP_S if self._last_fix_s is None else min(MAX_FIX_GAP_S, max(0.0, time_s - self._last_fix_s))
        self._last_fix_s = time_s
        residual_m = sighted_xy_m - self.xy_m
        pull_m_s = FIX_GAIN_PER_S * residual_m
        speed_m_s = float(np.linalg.norm(pull_m_s))
        if speed_m_s > MAX_FIX_SPEED_M_S:
            pull_m_s *= MAX_FIX_SPEED_M_S / speed_m_s
        self.xy_m = self.xy_m + gap_s * pull_m_s
        forward_m, right_m = frame_to_body(self.yaw_rad, residual_m)
        learned = self.bias_m_s - BIAS_GAIN_PER_S2 * gap_s * np.array([forward_m, right_m])
        self.bias_m_s = np.clip(learned, -MAX_BIAS_M_S, MAX_BIAS_M_S)

    def rope_xy_m(self, distance_m: float, lateral_m: float) -> np.ndarray:
        """Where a rope seen ``distance_m`` ahead and ``lateral_m`` to the right of the camera is, in the take-off frame."""
        return self.xy_m + body_to_frame(self.yaw_rad, distance_m, lateral_m)

    def command_for_m_s(self, velocity_xy_m_s: np.ndarray) -> tuple[float, float]:
        """The body (forward, right) setpoint that moves the drone at ``velocity_xy_m_s`` despite the learned bias."""
        forward_m_s, right_m_s = frame_to_body(self.yaw_rad, velocity_xy_m_s)
        return forward_m_s + float(self.bias_m_s[0]), right_m_s + float(self.bias_m_s[1])
