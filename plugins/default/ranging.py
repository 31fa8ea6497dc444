"""Distance to a rope that does not come from its width: the strand pitch along it, and the spacing of
neighbouring ropes.

Strands: a column that sees the rope's face at forward depth ``z`` shows the strand pitch ``p`` as a
period of ``fy * p / z`` pixels along the rope, whatever the rope's diameter (a rope leaning by the camera's
roll spans ``cos(lean)`` rows per pixel along it). Each column's depth is the axis's minus the
face's bulge towards the camera there (``r * sqrt(1 - s^2)`` at ``s`` radii off the axis), with the
radius as a fraction of the distance (``sin`` of the half-angle the edges subtend): the width enters only
through this few-percent correction, never as the scale.

Spacing: the ropes' axes lie on one line (the rope plane) at known spacing. Their bearings ``t_i = tan``
of the angle right of the optical axis fix that line: rope ``i`` at ``n_i`` spacings from the first
satisfies ``F (t_0 - t_i) + n_i c - n_i t_i d = 0`` with ``F`` the first rope's forward depth and
``(c, d) = s (cos, sin)`` of the plane's yaw; three ropes or more solve for the yaw too, two assume
the plane faces the camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mission.api import CameraIntrinsics
from plugins.default.strands import StrandTexture


@dataclass(frozen=True)
class RopeSighting:
    """What ranging needs of one recognised rope: its edges' and axis's bearings (rad), and its strands."""

    left_rad: float
    right_rad: float
    axis_rad: float
    texture: StrandTexture
    face_columns_rad: np.ndarray
    """Bearing of each column whose strands were timed (matches ``texture.column_frequency``)."""
    rows_per_px_along: float
    """Image rows per pixel of length along the rope (the cosine of the rope's tilt)."""


def strand_distance_m(rope: RopeSighting, pitch_m: float, camera: CameraIntrinsics) -> float | None:
    """Distance to the rope's axis from the strand period of each face column, weighted by its peak power,
    for a strand pitch ``pitch_m`` (the distance is proportional to it)."""
    frequency, weight = rope.texture.column_frequency, rope.texture.column_weight
    if rope.texture.period_px is None or frequency.size == 0 or not np.any(weight > 0):
        return None
    half_angle = max((rope.right_rad - rope.left_rad) / 2, 1e-6)
    offset = rope.face_columns_rad - rope.axis_rad
    across = np.minimum(np.maximum(np.sin(offset) / math.sin(half_angle), -1.0), 1.0)  # np.clip, without its overhead
    period_along_px = 1.0 / (frequency * rope.rows_per_px_along)  # cycles per row x rows per px along the rope
    depth_m = camera.fy_px * pitch_m / period_along_px
    along_ray_m = depth_m / np.cos(rope.face_columns_rad)
    bulge = math.sin(half_angle) * np.sqrt(1 - across**2)  # face in front of the axis, in axis distances
    distance_m = along_ray_m / (np.cos(offset) - bulge)
    return float(np.sum(weight * distance_m) / np.sum(weight))


def spacing_distances_m(axes_rad: np.ndarray, forward_guess_m: float, spacing_m: float) -> np.ndarray | None:
    """Distance to every rope's axis from their bearings and the known spacing (None for fewer than two ropes).

    ``forward_guess_m`` (the strands' estimate of the first rope's forward depth) only counts the
    spacings between neighbours, so that a rope missing between two others is allowed for.
    """
    if axes_rad.size < 2:
        return None
    slopes = np.tan(axes_rad)
    gaps = np.rint(np.diff(slopes) * forward_guess_m / spacing_m)  # spacings between neighbours, each rounded
    if np.any(gaps < 1):
        return None
    steps = np.concatenate([[0.0], np.cumsum(gaps)])
    system = np.stack([slopes[0] - slopes[1:], steps[1:], -steps[1:] * slopes[1:]], axis=1)
    if axes_rad.size == 2:
        forward_m, cos_part, sin_part = -system[0, 1] * spacing_m / system[0, 0], spacing_m, 0.0
    else:
        null = np.linalg.svd(system)[2][-1]
        scale = spacing_m / math.hypot(null[1], null[2])
        forward_m, cos_part, sin_part = null * scale * math.copysign(1.0, null[1])
    forwards_m = forward_m + steps * sin_part
    if np.any(forwards_m <= 0):
        return None
    return forwards_m / np.cos(axes_rad)
