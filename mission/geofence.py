"""The cage (geofence) inside the shaft, and the drone's position estimate that is checked against it.

Frame: the take-off frame, metres, origin at the take-off spot, x to the right and y forward as the camera
looked at take-off. The technician places the drone facing the ropes, ``sim.start_distance_m`` in front of
the rope group's centre and ``sim.start_offset_m`` to its right, so the walls of ``building.shaft`` are
known in this frame: that placement is the one thing the executive is told about the shaft.

The position is dead reckoning of the telemetry's body velocity, pulled towards the position that a rope
sighting gives (the ropes hang still, where the technician said), with the velocity-estimate bias learned
while the rope is in sight. Only sightings nearer than ``safety.cage.fix_within_m`` count: the torch-lit
distance model is calibrated about the stand-off and reads 40 cm as 53. Pure dead reckoning drifts tens of centimetres in half a minute, and its bias is
the autopilot's own, so the drone drifts blind exactly where the integration cannot see it; the learned bias
carries a sighting through a blind spell. A wrong sighting moves the estimate by at most
``MAX_FIX_SPEED_M_S``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from mission.frames import body_to_frame, frame_to_body
from mission.types import Telemetry

if TYPE_CHECKING:
    from mission.mission_file import Mission

FIX_GAIN_PER_S = 1.5
"""How fast a sighting pulls the position estimate towards itself."""
BIAS_GAIN_PER_S2 = 0.6
"""How fast sightings teach the velocity bias (with FIX_GAIN_PER_S: about critically damped, 5 s to learn)."""
MAX_FIX_SPEED_M_S = 0.3
MAX_BIAS_M_S = 0.5
MAX_FIX_GAP_S = 0.2
"""A sighting after a longer gap corrects as if it came this soon after the last one."""


@dataclass(frozen=True)
class CageBox:
    """The box the drone must stay in: the shaft minus a margin from each wall, and the space in front of the ropes."""

    x_min_m: float
    x_max_m: float
    y_min_m: float
    y_max_m: float

    @classmethod
    def from_mission(cls, mission: "Mission") -> "CageBox":
        """The cage of ``mission`` in the take-off frame."""
        shaft, cage, sim = mission.building.shaft, mission.safety.cage, mission.sim
        takeoff_x_m = sim.start_offset_m
        takeoff_y_m = shaft.depth_m / 2 - sim.start_distance_m
        return cls(
            x_min_m=-shaft.width_m / 2 + cage.wall_margin_m - takeoff_x_m,
            x_max_m=shaft.width_m / 2 - cage.wall_margin_m - takeoff_x_m,
            y_min_m=cage.wall_margin_m - takeoff_y_m,
            y_max_m=shaft.depth_m / 2 - cage.rope_margin_m - takeoff_y_m,
        )

    def clearances_m(self, xy_m: np.ndarray) -> dict[str, float]:
        """Distance inside each bound (negative when past it), by the wall it keeps the drone from."""
        x_m, y_m = float(xy_m[0]), float(xy_m[1])
        return {
            "left wall": x_m - self.x_min_m,
            "right wall": self.x_max_m - x_m,
            "back wall": y_m - self.y_min_m,
            "rope plane": self.y_max_m - y_m,
        }

    def nearest_bound(self, xy_m: np.ndarray) -> tuple[str, float]:
        """The bound nearest to ``xy_m`` and the distance inside it (negative: outside the cage)."""
        return min(self.clearances_m(xy_m).items(), key=lambda item: item[1])

    def deepest_inset_m(self) -> float:
        """How far inside every bound a point can be: half the cage's smaller side."""
        return min(self.x_max_m - self.x_min_m, self.y_max_m - self.y_min_m) / 2

    def nearest_point_inside_m(self, xy_m: np.ndarray, inset_m: float) -> np.ndarray:
        """The point nearest ``xy_m`` that lies at least ``inset_m`` inside every bound."""
        x_low, x_high = self.x_min_m + inset_m, self.x_max_m - inset_m
        y_low, y_high = self.y_min_m + inset_m, self.y_max_m - inset_m
        return np.array([
            min(max(float(xy_m[0]), x_low), x_high) if x_low <= x_high else (self.x_min_m + self.x_max_m) / 2,
            min(max(float(xy_m[1]), y_low), y_high) if y_low <= y_high else (self.y_min_m + self.y_max_m) / 2,
        ])


class ShaftEstimate:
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
    def from_mission(cls, mission: "Mission") -> "ShaftEstimate":
        """An estimate that knows where the technician placed the drone in front of the ropes."""
        return cls((-mission.sim.start_offset_m, mission.sim.start_distance_m), mission.safety.cage.fix_within_m)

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

    def command_for_m_s(self, velocity_xy_m_s: np.ndarray) -> tuple[float, float]:
        """The body (forward, right) setpoint that moves the drone at ``velocity_xy_m_s`` despite the learned bias."""
        forward_m_s, right_m_s = frame_to_body(self.yaw_rad, velocity_xy_m_s)
        return forward_m_s + float(self.bias_m_s[0]), right_m_s + float(self.bias_m_s[1])
