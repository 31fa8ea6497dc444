"""The cage (geofence): a box inside the shaft walls and in front of the rope plane, in the take-off frame.

Frame: the take-off frame, metres, origin at the take-off spot, x to the right and y forward as the camera
looked at take-off. The technician places the drone facing the ropes, ``building.takeoff.distance_m`` in
front of the rope group's centre and ``building.takeoff.offset_m`` to its right, so the walls of
``building.shaft`` are known in this frame: that placement is the one thing the executive is told about the
shaft. The drone's position in this frame is the pose estimate's (``mission.state.pose``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from mission.load.mission_file import Mission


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
        shaft, cage, takeoff = mission.building.shaft, mission.safety.cage, mission.building.takeoff
        takeoff_x_m = takeoff.offset_m
        takeoff_y_m = shaft.depth_m / 2 - takeoff.distance_m
        return cls(
            x_min_m=-shaft.width_m / 2 + cage.wall_margin_m - takeoff_x_m,
            x_max_m=shaft.width_m / 2 - cage.wall_margin_m - takeoff_x_m,
            y_min_m=cage.wall_margin_m - takeoff_y_m,
            y_max_m=shaft.depth_m / 2 - cage.rope_margin_m - takeoff_y_m,
        )

    def widened(self, rope_margin_m: float) -> "CageBox":
        """This cage with ``rope_margin_m`` more kept in front of the rope plane (the stopping distance, say)."""
        return replace(self, y_max_m=self.y_max_m - max(0.0, rope_margin_m))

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

    def inset_within_m(self, wanted_m: float) -> float:
        """``wanted_m``, or less in a cage too small for a point that far inside every bound: at most four fifths
        of ``deepest_inset_m``, so some room to move is left."""
        return min(wanted_m, 0.8 * self.deepest_inset_m())

    def nearest_point_inside_m(self, xy_m: np.ndarray, inset_m: float) -> np.ndarray:
        """The point nearest ``xy_m`` that lies at least ``inset_m`` inside every bound."""
        x_low, x_high = self.x_min_m + inset_m, self.x_max_m - inset_m
        y_low, y_high = self.y_min_m + inset_m, self.y_max_m - inset_m
        return np.array([
            min(max(float(xy_m[0]), x_low), x_high) if x_low <= x_high else (self.x_min_m + self.x_max_m) / 2,
            min(max(float(xy_m[1]), y_low), y_high) if y_low <= y_high else (self.y_min_m + self.y_max_m) / 2,
        ])
