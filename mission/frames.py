"""The two horizontal frames the executive works in, and the rotation between them.

The take-off frame: x to the right and y forward as the drone faced at take-off. The body frame:
forward and right as the drone faces now. Yaw is clockwise seen from above, from the take-off heading.
"""

from __future__ import annotations

import math

import numpy as np


def body_to_frame(yaw_rad: float, forward: float, right: float) -> np.ndarray:
    """A body-frame (forward, right) vector in the take-off frame."""
    sin_yaw, cos_yaw = math.sin(yaw_rad), math.cos(yaw_rad)
    return np.array([forward * sin_yaw + right * cos_yaw, forward * cos_yaw - right * sin_yaw])


def frame_to_body(yaw_rad: float, xy: np.ndarray) -> tuple[float, float]:
    """A take-off-frame vector as body-frame (forward, right) components."""
    sin_yaw, cos_yaw = math.sin(yaw_rad), math.cos(yaw_rad)
    return float(xy[0] * sin_yaw + xy[1] * cos_yaw), float(xy[0] * cos_yaw - xy[1] * sin_yaw)
