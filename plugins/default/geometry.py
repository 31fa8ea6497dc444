"""Pinhole relations between the rope's geometry in metres and its image in pixels."""

from __future__ import annotations

import math

from mission.api import CameraIntrinsics
from plugins.default.options import Settings

FRONT_DEPTH_RADII = 0.8
"""The columns whose strands are timed see the rope's face about this many radii in front of the axis
(the mean of sqrt(1 - s^2) over the face columns)."""


def bearing_rad(column_px: float, camera: CameraIntrinsics) -> float:
    """Horizontal angle of an image column right of the optical axis."""
    return math.atan2(column_px - camera.cx_px, camera.fx_px)


def level_bearing_rad(column_px: float, row_px: float, slope: float, camera: CameraIntrinsics) -> float:
    """Horizontal angle right of the optical axis of a vertical rope that crosses image row ``row_px`` at
    ``column_px`` leaning ``slope`` columns per row. The camera's roll turns the image rows off the horizontal,
    so ropes cross a row ``1 / cos(roll)`` farther apart than they hang (a rope plane ranged by its spacing
    would read that much too close); measured square to the rope through the principal point, they do not."""
    at_centre_px = column_px + slope * (camera.cy_px - row_px)
    return math.atan2((at_centre_px - camera.cx_px) / math.hypot(1.0, slope), camera.fx_px)


def axis_column_px(left_px: float, right_px: float, camera: CameraIntrinsics) -> float:
    """The column of a rope's axis: the tangent rays of its edges are symmetric about the axis's bearing."""
    middle = (bearing_rad(left_px, camera) + bearing_rad(right_px, camera)) / 2
    return camera.cx_px + camera.fx_px * math.tan(middle)


def width_px_at(distance_m: float, diameter_m: float, camera: CameraIntrinsics) -> float:
    """Width in px of a rope of ``diameter_m`` seen face-on from ``distance_m``."""
    return camera.fx_px * diameter_m / max(distance_m, 1e-6)


def width_range_px(options: Settings, camera: CameraIntrinsics) -> tuple[float, float]:
    """Narrowest and widest band a rope can make over the distances it is looked for at."""
    near_m, far_m = (cm / 100 for cm in options.distance_range_cm)
    thinnest_m, thickest_m = options.diameters_m
    return width_px_at(far_m, thinnest_m, camera), width_px_at(near_m, thickest_m, camera)


def distance_from_period_m(period_px: float, bearing: float, half_angle_rad: float, options: Settings, camera: CameraIntrinsics) -> float:
    """Distance to the axis of a rope whose edges subtend ``2 * half_angle_rad``, from its strand period."""
    depth_m = camera.fy_px * options.strand_pitch_m / period_px / math.cos(bearing)
    return depth_m / (1 - FRONT_DEPTH_RADII * math.sin(half_angle_rad))


def completed_edges_px(seen_px: float, seen_is_left: bool, distance_m: float, radius_m: float, camera: CameraIntrinsics) -> tuple[float, float]:
    """Both edges of a rope of ``radius_m`` at ``distance_m`` of which only one edge, at ``seen_px``, is in view."""
    half_angle = math.asin(min(1.0, radius_m / max(distance_m, radius_m)))
    seen = bearing_rad(seen_px, camera)
    other = seen + 2 * half_angle if seen_is_left else seen - 2 * half_angle
    other_px = camera.cx_px + camera.fx_px * math.tan(other)
    return (seen_px, other_px) if seen_is_left else (other_px, seen_px)
