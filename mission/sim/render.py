"""The simulated camera: a torch-lit view of the shaft, and the exact truth of what that view shows.

The camera is level while rendering: vertical ropes then project to vertical bands, so all geometry is
solved once per image column (ray against rope circle or wall) and only shading runs per pixel. Roll and
pitch are applied afterwards as an image rotation and shift. Pixel j's centre is at u = j (OpenCV's
convention); a rope's coverage of each column is exact, so thin ropes survive.

Light: a torch at the camera, falling off with the square of the distance and as cos^k of the angle off
its axis (half power at half the cone angle), on Lambertian surfaces, plus a little ambient light. The
camera clips a pixel's brightness before colouring it, so saturated rust stays rust-coloured.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import cv2
import numpy as np

from mission.api import CameraIntrinsics
from mission.sim.scene import Distractor, Scene, SceneDefect
from mission.sim.settings import Lighting

TORCH_GAIN = 27.0
"""Gray level of a white Lambertian surface facing the torch at 1 m, at torch_power 1."""
FLOOR_ALBEDO = 0.3
WIRE_ALBEDO = 1.5
"""Broken wire ends are fresh, bright steel."""
DISTRACTOR_ALBEDO = {"rail": 0.45, "cable": 0.04}
"""A guide rail's face is greasy machined steel, bright but duller than rope crests; a travelling cable is black rubber."""

STEEL_BGR = np.array([0.94, 0.97, 1.0], np.float32)
DEFECT_BGR = {
    "rust": np.array([0.15, 0.44, 0.92], np.float32),  # orange-brown: OpenCV hue ~12
    "rouge": np.array([0.08, 0.11, 0.55], np.float32),  # dark red: hue ~2, lower value
}
WIRE_BGR = (0.97, 0.99, 1.0)
DISTRACTOR_BGR = {"rail": STEEL_BGR, "cable": np.array([1.0, 1.0, 1.0], np.float32)}
NOISE_BANK_FRAMES = 3
PerColumn = float | np.ndarray
"""One value for every column, or each column's own."""


@dataclass(frozen=True)
class Pose:
    """Camera pose in the world frame; yaw is positive turning right, roll right-side-down, pitch nose-up."""

    x_m: float
    y_m: float
    z_m: float
    yaw_rad: float
    roll_rad: float = 0.0
    pitch_rad: float = 0.0


@dataclass(frozen=True)
class _View:
    """A level camera: position, horizontal axes, and the ray slopes of every column (a) and row (b)."""

    x_m: float
    y_m: float
    z_m: float
    forward: tuple[float, float]
    right: tuple[float, float]
    intrinsics: CameraIntrinsics

    @classmethod
    def of(cls, pose: Pose, intrinsics: CameraIntrinsics) -> "_View":
        sin_yaw, cos_yaw = math.sin(pose.yaw_rad), math.cos(pose.yaw_rad)
        return cls(pose.x_m, pose.y_m, pose.z_m, (sin_yaw, cos_yaw), (cos_yaw, -sin_yaw), intrinsics)

    def column_slope(self, u_px: np.ndarray) -> np.ndarray:
        return (np.asarray(u_px, np.float64) - self.intrinsics.cx_px) / self.intrinsics.fx_px

    def row_slope(self, v_px: np.ndarray) -> np.ndarray:
        return (self.intrinsics.cy_px - np.asarray(v_px, np.float64)) / self.intrinsics.fy_px

    def ray_directions(self, u_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World x, y of each column's horizontal ray, scaled so its forward component is 1."""
        a = self.column_slope(u_px)
        return self.forward[0] + a * self.right[0], self.forward[1] + a * self.right[1]

    def to_camera(self, x_m: float, y_m: float) -> tuple[float, float]:
        """A world point's (right, forward) offset from the camera, horizontally."""
        dx, dy = x_m - self.x_m, y_m - self.y_m
        return dx * self.right[0] + dy * self.right[1], dx * self.forward[0] + dy * self.forward[1]

    def project(self, x_m: float, y_m: float, z_m: float) -> tuple[float, float] | None:
        """Pixel (u, v) of a world point in the level image, or None behind the camera."""
        right_m, forward_m = self.to_camera(x_m, y_m)
        if forward_m <= 1e-6:
            return None
        k = self.intrinsics
        return k.cx_px + k.fx_px * right_m / forward_m, k.cy_px - k.fy_px * (z_m - self.z_m) / forward_m


@dataclass(frozen=True)
class _Silhouette:
    """A rope's outline in the level image: the tangent columns of its circle and its axis column."""

    left_px: float
    center_px: float
    right_px: float
    axis_forward_m: float
    axis_distance_m: float


@dataclass(frozen=True)
class _ColumnHits:
    """Where the rays of some columns meet a rope: forward depth, azimuth, facing (cos of incidence)."""

    depth_m: np.ndarray
    azimuth_rad: np.ndarray
    facing: np.ndarray
    ray_length: np.ndarray


# ----------------------------------------------------------------------------------------- geometry


def _silhouette(view: _View, rope_x_m: float, rope_y_m: float, radius_m: float) -> _Silhouette | None:
    """The outline of a vertical cylinder, or None if it is not (wholly) in front of the camera."""
    right_m, forward_m = view.to_camera(rope_x_m, rope_y_m)
    distance_m = math.hypot(right_m, forward_m)
    if distance_m <= radius_m:
        return None
    bearing_rad = math.atan2(right_m, forward_m)
    half_rad = math.asin(radius_m / distance_m)
    if abs(bearing_rad) + half_rad >= math.radians(85):
        return None
    k = view.intrinsics
    return _Silhouette(
        left_px=k.cx_px + k.fx_px * math.tan(bearing_rad - half_rad),
        center_px=k.cx_px + k.fx_px * right_m / forward_m,
        right_px=k.cx_px + k.fx_px * math.tan(bearing_rad + half_rad),
        axis_forward_m=forward_m,
        axis_distance_m=distance_m,
    )


def _hit_rope(view: _View, rope_x_m: float, rope_y_m: float, radius_m: float, u_px: np.ndarray) -> _ColumnHits:
    """Intersect the horizontal rays of columns ``u_px`` (inside the silhouette) with the rope's circle."""
    qx, qy = rope_x_m - view.x_m, rope_y_m - view.y_m
    return _hit_circles(view, qx, qy, qx * qx + qy * qy - radius_m**2, radius_m, u_px)


def _hit_circles(view: _View, qx: PerColumn, qy: PerColumn, offset_sq: PerColumn, radius_m: PerColumn,
                 u_px: np.ndarray) -> _ColumnHits:
    """Intersect the rays of columns ``u_px`` with circles: each column's own (``qx``, ``qy``: the axis from the
    camera; ``offset_sq`` = qx^2 + qy^2 - r^2) or one for all, so all ropes in view are solved in one pass."""
    dx, dy = view.ray_directions(u_px)
    dq = dx * qx + dy * qy
    dd = dx * dx + dy * dy
    disc = np.maximum(dq * dq - dd * offset_sq, 0.0)
    depth_m = (dq - np.sqrt(disc)) / dd
    nx, ny = (depth_m * dx - qx) / radius_m, (depth_m * dy - qy) / radius_m
    ray_length = np.sqrt(dd)
    facing = np.clip(-(nx * dx + ny * dy) / ray_length, 0.0, 1.0)
    return _ColumnHits(depth_m, np.arctan2(nx, -ny), facing, ray_length)


def _wall_hits(scene: Scene, view: _View) -> tuple[np.ndarray, np.ndarray]:
    """Per column: forward depth to the shaft wall the ray meets, and |wall normal . ray|."""
    dx, dy = view.ray_directions(np.arange(view.intrinsics.width_px))
    half_w = scene.shaft_width_m / 2
    sx = _distance_along(dx, half_w - view.x_m, -half_w - view.x_m)
    sy = _distance_along(dy, scene.shaft_depth_m - view.y_m, -view.y_m)
    depth_m = np.maximum(np.minimum(sx, sy), 0.05)
    return depth_m, np.where(sx < sy, np.abs(dx), np.abs(dy))


def _distance_along(d: np.ndarray, ahead_m: float, behind_m: float) -> np.ndarray:
    """Ray parameter to the wall ``ahead_m`` (rays with d > 0) or ``behind_m`` (d < 0) away; inf for d = 0."""
    out = np.full(d.shape, np.inf)
    np.divide(ahead_m, d, out=out, where=d > 0)
    np.divide(behind_m, d, out=out, where=d < 0)
    return out


def _attitude_warp(intrinsics: CameraIntrinsics, roll_rad: float, pitch_rad: float) -> np.ndarray:
    """The 2x3 image map from the level view to the tilted camera's view (small-angle)."""
    warp = cv2.getRotationMatrix2D((intrinsics.cx_px, intrinsics.cy_px), math.degrees(roll_rad), 1.0)
    warp[1, 2] += intrinsics.fy_px * math.tan(pitch_rad)
    return warp


def _tilt_margin_px(intrinsics: CameraIntrinsics, pose: Pose) -> int:
    """Pixels of level view needed beyond each side for the tilted image, in steps of 8 (few distinct canvases,
    so the torch's gain stays cached): the corners turn by the roll, the rows shift by the pitch."""
    turned_px = (intrinsics.width_px + intrinsics.height_px) / 2 * abs(math.sin(pose.roll_rad))
    shifted_px = intrinsics.fy_px * abs(math.tan(pose.pitch_rad))
    return 8 * math.ceil((turned_px + shifted_px + 2) / 8)


def _is_level(pose: Pose) -> bool:
    return abs(pose.roll_rad) < 1e-4 and abs(pose.pitch_rad) < 1e-4


# ---------------------------------------------------------------------------------------- rendering


@dataclass(frozen=True)
class _Band:
    """The image columns one piece of rope (constant radius, between two heights) covers: ``start:stop`` of
    the columns of all bands, which are solved and shaded together."""

    rope: int
    start: int
    stop: int
    z_from_m: float
    z_to_m: float
    radius_m: float


@dataclass(frozen=True)
class _Bands:
    """Every rope band in view, far to near, with the columns of all of them end to end."""

    bands: list[_Band]
    columns: np.ndarray
    band_of_column: np.ndarray
    """Each column's index in ``bands``."""
    coverage: np.ndarray
    hits: _ColumnHits
    strand_phase_rad: np.ndarray


def render_view(
    scene: Scene,
    pose: Pose,
    intrinsics: CameraIntrinsics,
    lighting: Lighting,
    rng: np.random.Generator | None = None,
    noise: float = 0.0,
    jpeg_quality: int | None = None,
    blur_px: tuple[int, int] | None = None,
) -> np.ndarray:
    """The camera image (HxWx3 uint8 BGR) at ``pose``: walls, distractors, ropes, defects, then attitude,
    motion blur (a box kernel ``blur_px`` = (width, height)), noise and JPEG.

    A tilted camera's image is the level view turned: the level view is rendered with a margin wide enough
    that the turned image's corners still see the scene (not the level view's border repeated)."""
    margin_px = 0 if _is_level(pose) else _tilt_margin_px(intrinsics, pose)
    level = intrinsics if not margin_px else replace(
        intrinsics, width_px=intrinsics.width_px + 2 * margin_px, height_px=intrinsics.height_px + 2 * margin_px,
        cx_px=intrinsics.cx_px + margin_px, cy_px=intrinsics.cy_px + margin_px)
    view = _View.of(pose, level)
    torch = _torch_gain(level, lighting.torch_cone_deg, lighting.torch_power)
    ambient = 255.0 * lighting.ambient
    image = _background(scene, view, torch, ambient)
    for distractor in sorted(scene.distractors, key=lambda d: -view.to_camera(d.x_m, d.y_m)[1]):
        _paint_distractor(image, scene, view, distractor, torch, ambient)
    bands = _rope_bands(scene, view)
    if bands is not None:
        _paint_bands(image, scene, view, bands, torch, ambient)
    for rope in sorted({d.rope for d in scene.defects if d.kind == "broken_wire"}):
        _paint_wire_ends(image, scene, view, rope, lighting)
    if margin_px:
        warp = _attitude_warp(level, pose.roll_rad, pose.pitch_rad)
        warp[:, 2] -= margin_px  # into the camera's own pixels
        image = cv2.warpAffine(image, warp, (intrinsics.width_px, intrinsics.height_px), flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_REPLICATE)
    if blur_px is not None:
        image = _motion_blur(image, blur_px)
    return _sensor(image, rng, noise, jpeg_quality)


def _motion_blur(image: np.ndarray, blur_px: tuple[int, int]) -> np.ndarray:
    """A box ``blur_px`` = (width, height) long centred on each pixel: the image at mid-exposure, where the
    labels are (an even-length ``cv2.blur`` would shift the image half a pixel off them)."""
    across, along = (_centred_box(length_px) for length_px in blur_px)
    return cv2.sepFilter2D(image, -1, across, along, borderType=cv2.BORDER_REPLICATE)


def _centred_box(length_px: int) -> np.ndarray:
    """Taps of a box ``length_px`` long with its centre on the middle tap (an even length halves its end taps)."""
    if length_px % 2:
        return np.full(length_px, 1.0 / length_px, np.float32)
    taps = np.ones(length_px + 1, np.float32)
    taps[[0, -1]] = 0.5
    return taps / length_px


def blackout_view(intrinsics: CameraIntrinsics, rng: np.random.Generator | None = None, noise: float = 0.0,
                  jpeg_quality: int | None = None) -> np.ndarray:
    """What a camera that has lost its picture delivers: black plus sensor noise."""
    image = np.zeros((intrinsics.height_px, intrinsics.width_px, 3), np.uint8)
    return _sensor(image, rng, noise, jpeg_quality)


@lru_cache(maxsize=8)
def _torch_gain(intrinsics: CameraIntrinsics, cone_deg: float, power: float) -> np.ndarray:
    """Per pixel gray level of a white surface facing the torch at unit forward depth: the beam (cos^k of
    the angle off axis, half power at half the cone) times the spreading of a ray with unit forward part."""
    view_a = (np.arange(intrinsics.width_px) - intrinsics.cx_px) / intrinsics.fx_px
    view_b = (intrinsics.cy_px - np.arange(intrinsics.height_px)) / intrinsics.fy_px
    exponent = math.log(0.5) / math.log(math.cos(math.radians(min(cone_deg, 179.0)) / 2))
    ray_sq = 1 + view_a[None, :] ** 2 + view_b[:, None] ** 2
    gain = (TORCH_GAIN * power * ray_sq ** -(1.5 + exponent / 2)).astype(np.float32)
    gain.setflags(write=False)
    return gain


def _background(scene: Scene, view: _View, torch: np.ndarray, ambient: float) -> np.ndarray:
    """The lit walls and floor (the backdrop's concrete, with its clutter if it has any), HxWx3 uint8 BGR."""
    backdrop = scene.backdrop
    wall_depth_m, wall_facing = _wall_hits(scene, view)
    ambient_level = np.float32(ambient * backdrop.albedo)
    gray = torch * (backdrop.albedo * wall_facing / wall_depth_m**2).astype(np.float32)[None, :] + ambient_level
    if backdrop.clutter_seed is not None:
        gray *= _clutter(view.intrinsics, float(np.median(wall_depth_m)), backdrop.clutter_seed)
    _lay_floor(gray, scene, view, torch, wall_depth_m, ambient_level)
    image = cv2.cvtColor(cv2.convertScaleAbs(gray), cv2.COLOR_GRAY2BGR)
    if backdrop.tint_bgr != (1.0, 1.0, 1.0):
        image = cv2.convertScaleAbs(image.astype(np.float32) * np.array(backdrop.tint_bgr, np.float32))
    return image


def _clutter(intrinsics: CameraIntrinsics, depth_m: float, seed: int) -> np.ndarray:
    """A wall's albedo pattern (HxW float32, about 1) in a cluttered shaft, seen ``depth_m`` away: stains and
    concrete grain, horizontal beams and mortar lines, brackets, and a vertical conduit or two (smooth and
    round, a rope's shape without its strands)."""
    rng = np.random.default_rng([seed, 0xC1])
    height_px, width_px = intrinsics.height_px, intrinsics.width_px
    px_per_m = intrinsics.fx_px / max(depth_m, 0.05)
    grain = rng.normal(1.0, rng.uniform(0.03, 0.12), (height_px, width_px)).astype(np.float32)
    pattern = cv2.GaussianBlur(grain, (0, 0), rng.uniform(0.6, 2.0))
    stains = cv2.resize(rng.uniform(0.6, 1.4, (4, 5)).astype(np.float32), (width_px, height_px), interpolation=cv2.INTER_CUBIC)
    pattern *= stains
    for _ in range(int(rng.integers(0, 4))):  # beams and mortar lines across the view
        top = int(rng.uniform(0, height_px))
        tall = max(1, int(rng.uniform(0.005, 0.12) * px_per_m))
        pattern[top : top + tall] *= rng.uniform(0.3, 1.8)
    for _ in range(int(rng.integers(0, 6))):  # brackets and plates
        x, y = int(rng.uniform(0, width_px)), int(rng.uniform(0, height_px))
        w, h = (max(2, int(rng.uniform(0.02, 0.12) * px_per_m)) for _ in range(2))
        pattern[y : y + h, x : x + w] *= rng.uniform(0.3, 2.0)
    columns = np.arange(width_px, dtype=np.float32)
    for _ in range(int(rng.integers(0, 3))):  # conduits: round, smooth, plumb
        centre, half = rng.uniform(0, width_px), max(1.0, rng.uniform(0.0125, 0.03) * px_per_m)
        across = np.clip(1 - ((columns - centre) / half) ** 2, 0, None)
        shade = np.where(across > 0, rng.uniform(1.2, 2.2) * np.sqrt(across), 1.0).astype(np.float32)
        pattern *= shade[None, :]
    return np.clip(pattern, 0.05, None)


def _lay_floor(gray: np.ndarray, scene: Scene, view: _View, torch: np.ndarray, wall_depth_m: np.ndarray, ambient_level: float) -> None:
    """Replace the walls by the lit floor below each wall's foot (``ambient_level`` added to the torch's light)."""
    k = view.intrinsics
    height_m = max(view.z_m - scene.floor_z_m, 1e-3)
    foot_v_px = k.cy_px + k.fy_px * height_m / wall_depth_m
    first = max(0, math.ceil(foot_v_px.min()))
    if first >= k.height_px:
        return
    rows = np.arange(first, k.height_px)
    down = -view.row_slope(rows)
    floor = (FLOOR_ALBEDO * down**3 / height_m**2).astype(np.float32)
    in_front = rows[:, None] > foot_v_px[None, :]
    gray[first:] = np.where(in_front, torch[first:] * floor[:, None] + ambient_level, gray[first:])


def _far_to_near(scene: Scene, view: _View) -> list[int]:
    """Rope indices in painting order."""
    distances = [math.hypot(x - view.x_m, scene.rope_y_m - view.y_m) for x in scene.rope_x_m]
    return sorted(range(scene.rope_count), key=lambda i: -distances[i])


def _visible_heights(view: _View, depth_m: float) -> tuple[float, float]:
    """Lowest and highest height in the image at a forward depth."""
    k = view.intrinsics
    return view.z_m - (k.height_px - k.cy_px) * depth_m / k.fy_px, view.z_m + (k.cy_px + 1) * depth_m / k.fy_px


def _rope_bands(scene: Scene, view: _View) -> _Bands | None:
    """The bands of every rope in view, one per piece of constant radius, far to near; None if there is none."""
    width_px = view.intrinsics.width_px
    bands: list[_Band] = []
    pieces: list[tuple[float, float, float, float, float, float]] = []  # left, right px, qx, qy, offset_sq, r
    firsts: list[int] = []
    stop = 0
    for rope in _far_to_near(scene, view):
        rope_x_m = scene.rope_x_m[rope]
        _, forward_m = view.to_camera(rope_x_m, scene.rope_y_m)
        if forward_m <= scene.nominal_radius_m:
            continue
        z_low_m, z_high_m = _visible_heights(view, forward_m + scene.nominal_radius_m)
        for z0_m, z1_m, radius_m in scene.radius_pieces(rope, z_low_m, z_high_m):
            silhouette = _silhouette(view, rope_x_m, scene.rope_y_m, radius_m)
            if silhouette is None:
                continue
            first, last = _column_span(silhouette.left_px, silhouette.right_px, width_px)
            if last < first:
                continue
            start, stop = stop, stop + last - first + 1
            bands.append(_Band(rope, start, stop, z0_m, z1_m, radius_m))
            firsts.append(first)
            qx, qy = rope_x_m - view.x_m, scene.rope_y_m - view.y_m
            pieces.append((silhouette.left_px, silhouette.right_px, qx, qy, qx * qx + qy * qy - radius_m**2, radius_m))
    if not bands:
        return None
    counts = [band.stop - band.start for band in bands]
    columns = np.concatenate([np.arange(first, first + count) for first, count in zip(firsts, counts)])
    band_of_column = np.repeat(np.arange(len(bands)), counts)
    left_px, right_px, qx, qy, offset_sq, radius_m = (np.array(values)[band_of_column] for values in zip(*pieces))
    low = np.maximum(left_px, columns - 0.5)
    high = np.minimum(right_px, columns + 0.5)
    hits = _hit_circles(view, qx, qy, offset_sq, radius_m, (low + high) / 2)
    strand_phase_rad = np.array([scene.strand_phase_rad[band.rope] for band in bands])[band_of_column]
    return _Bands(bands, columns, band_of_column, np.minimum(high - low, 1.0), hits, strand_phase_rad)


def _column_span(left_px: float, right_px: float, width_px: int) -> tuple[int, int]:
    """First and last image column a band between ``left_px`` and ``right_px`` touches (last < first: none)."""
    return max(0, int(math.floor(left_px + 0.5))), min(width_px - 1, int(math.ceil(right_px - 0.5)))


def _column_coverage(left_px: float, right_px: float, width_px: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Columns a band between ``left_px`` and ``right_px`` touches, the fraction of each it covers, and the
    middle of the covered part."""
    first, last = _column_span(left_px, right_px, width_px)
    columns = np.arange(first, last + 1)
    low = np.maximum(left_px, columns - 0.5)
    high = np.minimum(right_px, columns + 0.5)
    return columns, np.minimum(high - low, 1.0), (low + high) / 2


def _paint_distractor(image: np.ndarray, scene: Scene, view: _View, distractor: Distractor, torch: np.ndarray, ambient: float) -> None:
    """Blend a distractor's flat face into ``image``: Lambertian under the torch, the same shade across its
    width at a given depth (no strands), standing on the floor."""
    ends = [view.project(distractor.x_m + side * distractor.width_m / 2, distractor.y_m, view.z_m) for side in (-1, 1)]
    if None in ends:
        return
    left_px, right_px = sorted(end[0] for end in ends)
    columns, coverage, u_px = _column_coverage(left_px, right_px, view.intrinsics.width_px)
    if columns.size == 0:
        return
    _, dy = view.ray_directions(u_px)
    depth_m = (distractor.y_m - view.y_m) / dy
    albedo = DISTRACTOR_ALBEDO[distractor.kind]
    gray = torch[:, columns] * (albedo * np.abs(dy) / depth_m**2).astype(np.float32)[None, :] + np.float32(ambient * albedo)
    np.minimum(gray, 255.0, out=gray)
    k = view.intrinsics
    foot_v_px = k.cy_px + k.fy_px * (view.z_m - scene.floor_z_m) / depth_m
    standing = np.arange(k.height_px)[:, None] <= foot_v_px[None, :]
    weight = (coverage.astype(np.float32)[None, :] * standing)[:, :, None]
    region = image[:, columns[0]:columns[-1] + 1].astype(np.float32)
    region += weight * (gray[:, :, None] * DISTRACTOR_BGR[distractor.kind] - region)
    image[:, columns[0]:columns[-1] + 1] = region + 0.5


def _paint_bands(image: np.ndarray, scene: Scene, view: _View, bands: _Bands, torch: np.ndarray, ambient: float) -> None:
    """Shade all rope bands at once, then blend each into ``image`` (far to near) by its coverage."""
    rows = np.arange(view.intrinsics.height_px)
    z_m = (view.z_m + view.row_slope(rows)[:, None] * bands.hits.depth_m[None, :]).astype(np.float32)
    gray = _rope_gray(scene, view, bands, z_m, torch[:, bands.columns], ambient)
    np.minimum(gray, 255.0, out=gray)
    z_from_m, z_to_m = (np.array(ends, np.float64)[bands.band_of_column]
                        for ends in zip(*((b.z_from_m, b.z_to_m) for b in bands.bands)))
    if scene.scalloped:
        coverage = _scalloped_coverage(scene, view, bands, rows)
    else:
        coverage = bands.coverage.astype(np.float32)[None, :]
    weight = coverage * ((z_m >= z_from_m[None, :]) & (z_m < z_to_m[None, :]))
    # Colour and blend with the channels side by side, (rows, 3 x columns): every operand then runs
    # contiguously, where a broadcast over a last axis of 3 would run three elements at a time.
    rows_px = z_m.shape[0]
    shaded = _interleaved(*(gray * channel for channel in _bands_colour(scene, bands, z_m)))
    weight = _interleaved(weight, weight, weight)
    for band, first in zip(bands.bands, bands.columns[[b.start for b in bands.bands]].tolist()):
        part, columns = slice(3 * band.start, 3 * band.stop), slice(first, first + band.stop - band.start)
        region = image[:, columns].reshape(rows_px, -1).astype(np.float32)
        region += weight[:, part] * (shaded[:, part] - region)
        image[:, columns] = (region + 0.5).reshape(rows_px, -1, 3)


def _scalloped_coverage(scene: Scene, view: _View, bands: _Bands, rows: np.ndarray) -> np.ndarray:
    """The share of each pixel (rows x the bands' columns) inside its rope's strand outline: on each side, a
    strand at the limb reaches the envelope, two strands either side of it reach ``R_p cos(pi / n) + r_s``
    (strand radius ``r_s``, the strands' centres on a circle ``R_p = R - r_s``; ``n`` strands touching).
    All bands are solved in one pass: per band outlines (rows x bands), per column rays."""
    sin_half = math.sin(math.pi / scene.strands)
    twist = scene.strands * 2 * math.pi / scene.lay_length_m
    per_band = [_band_outline_terms(scene, view, band, sin_half) for band in bands.bands]
    strand_m, centres_m, forward_m, limb_phases, distance_m, bearing_rad = (np.array(terms) for terms in zip(*per_band))
    z_rows = (view.z_m + view.row_slope(rows)[:, None] * forward_m[None, :]).astype(np.float32)
    twisted = np.float32(twist) * z_rows
    outlines = []  # the left limbs' (rows x bands), then the right limbs'
    for index in (0, 1):
        phase = limb_phases[:, index].astype(np.float32)[None, :] - twisted
        off_limb = np.abs(np.mod(phase + np.float32(math.pi), np.float32(2 * math.pi)) - np.float32(math.pi)) / np.float32(scene.strands)
        outlines.append(centres_m.astype(np.float32)[None, :] * np.cos(off_limb) + strand_m.astype(np.float32)[None, :])
    band_of_column = bands.band_of_column
    k = view.intrinsics
    columns = bands.columns
    ray_rad = np.arctan((np.stack([columns - 0.5, columns + 0.5]) - k.cx_px) / k.fx_px)
    offset_m = distance_m[band_of_column] * np.sin(ray_rad - bearing_rad[band_of_column])  # perpendicular miss of each pixel edge's ray, right positive
    near_m, far_m = np.minimum(np.abs(offset_m[0]), np.abs(offset_m[1])), np.maximum(np.abs(offset_m[0]), np.abs(offset_m[1]))
    straddles = offset_m[0] * offset_m[1] < 0
    near_m = np.where(straddles, 0.0, near_m)[None, :]
    span_m = np.maximum(far_m[None, :] - near_m, 1e-9)
    right_side = offset_m[0] + offset_m[1] >= 0
    side_outline = np.concatenate(outlines, axis=1)[:, band_of_column + len(bands.bands) * right_side]
    share = side_outline - near_m
    share /= span_m
    return np.clip(share, 0.0, 1.0, out=share).astype(np.float32)


def _band_outline_terms(scene: Scene, view: _View, band: _Band, sin_half: float) -> tuple[float, ...]:
    """One band's strand radius, strand-centre radius, forward distance, the strand phase at each limb (left,
    right) before the twist, and its axis's distance and bearing from the camera."""
    radius_m = band.radius_m
    strand_m = radius_m * sin_half / (1 + sin_half)
    axis_x, axis_y = scene.rope_x_m[band.rope], scene.rope_y_m
    right_m, forward_m = view.to_camera(axis_x, axis_y)
    facing_az = math.atan2(view.x_m - axis_x, -(view.y_m - axis_y))
    limbs = [scene.strands * (facing_az + side * math.pi / 2) + scene.strand_phase_rad[band.rope] for side in (-1, 1)]
    return strand_m, radius_m - strand_m, forward_m, limbs, math.hypot(right_m, forward_m), math.atan2(right_m, forward_m)


def _bands_colour(scene: Scene, bands: _Bands, z_m: np.ndarray) -> tuple[np.ndarray, ...] | np.ndarray:
    """The surface tint of every band's pixels, channel by channel (B, G, R): the look's steel, or per pixel
    where rust or rouge patches are in view."""
    steel = np.array(scene.look.tint_bgr, np.float32)
    patched = [(b, _surface_colour(scene, b.rope, z_m[:, b.start:b.stop], bands.hits.azimuth_rad[b.start:b.stop]))
               for b in bands.bands if scene.defects_on(b.rope, ("rust", "rouge"))]
    patched = [(b, colour) for b, colour in patched if colour.ndim == 3]
    if not patched:
        return steel
    colours = np.broadcast_to(steel, z_m.shape + (3,)).copy()
    for b, colour in patched:
        colours[:, b.start:b.stop] = colour
    return tuple(colours[:, :, channel] for channel in range(3))


def _interleaved(blue: np.ndarray, green: np.ndarray, red: np.ndarray) -> np.ndarray:
    """Three (rows, columns) float32 planes as one (rows, 3 x columns) array, B, G, R per pixel."""
    planes = [np.ascontiguousarray(plane, np.float32) for plane in (blue, green, red)]
    return cv2.merge(planes).reshape(planes[0].shape[0], -1)


def _rope_gray(scene: Scene, view: _View, bands: _Bands, z_m: np.ndarray, torch: np.ndarray, ambient: float) -> np.ndarray:
    """Brightness of the ropes' surface under the torch and the ambient light: Lambertian strands with dark
    valleys and a highlight on each crest facing the camera (``scene.look``); the helical strands
    (``strands`` of them, one turn per lay length) run around the axis."""
    hits = bands.hits
    depth_m, facing = hits.depth_m, hits.facing
    twist = np.float32(scene.strands * 2 * math.pi / scene.lay_length_m)
    phase = (scene.strands * hits.azimuth_rad + bands.strand_phase_rad).astype(np.float32)[None, :] - twist * z_m
    crest_period_px = view.intrinsics.fy_px * scene.lay_length_m / scene.strands / depth_m
    contrast = 0.5 * np.clip(crest_period_px / 2 - 1, 0.0, 1.0)
    crest = 0.5 + contrast.astype(np.float32)[None, :] * np.cos(phase)
    crest_4 = np.square(np.square(crest))
    look = scene.look
    crest_k = crest_4 if look.shine_power == 4 else crest ** np.float32(look.shine_power)
    shaded = look.limb_shade + (1 - look.limb_shade) * facing
    valley = (look.albedo * look.valley_shade * shaded).astype(np.float32)
    ridge = (look.albedo * (1 - look.valley_shade) * shaded).astype(np.float32)
    shine = (look.shine * facing**4).astype(np.float32)
    surface = valley + ridge * crest + shine * crest_k
    if look.wires and look.wire_depth > 0:
        surface *= _wire_stripes(scene, view, hits.azimuth_rad, bands.strand_phase_rad, depth_m, z_m)
    spread = (hits.ray_length / depth_m**2).astype(np.float32)
    return (torch * spread + np.float32(ambient)) * surface


def _wire_stripes(scene: Scene, view: _View, azimuth_rad: np.ndarray, strand_phase: np.ndarray, depth_m: np.ndarray,
                  z_m: np.ndarray) -> np.ndarray:
    """The fine stripes of the outer wires (rows x columns, 1 on a wire's crown): ``wires`` per strand around
    the rope, leaning a fifth as much as the strands against the other hand (a regular lay), faded where they
    are finer than two pixels."""
    look = scene.look
    count = look.wires * scene.strands
    twist = np.float32(-0.2 * count * 2 * math.pi / scene.lay_length_m)
    phase = (count * azimuth_rad + look.wires * strand_phase).astype(np.float32)[None, :] - twist * z_m
    period_px = view.intrinsics.fx_px * 2 * math.pi * scene.nominal_radius_m / count / depth_m
    contrast = (look.wire_depth * np.clip(period_px / 2 - 1, 0.0, 1.0)).astype(np.float32)[None, :]
    return 1 - contrast * (0.5 - 0.5 * np.cos(phase))


def _surface_colour(scene: Scene, rope: int, z_m: np.ndarray, azimuth_rad: np.ndarray) -> np.ndarray:
    """BGR tint (max 1) of the rope surface: its look's, or per pixel where rust or rouge patches are in view."""
    steel = np.array(scene.look.tint_bgr, np.float32)
    patches = [d for d in scene.defects_on(rope, ("rust", "rouge")) if d.from_m <= z_m.max() and d.to_m >= z_m.min()]
    if not patches:
        return steel
    colour = np.broadcast_to(steel, z_m.shape + (3,)).copy()
    for patch in patches:
        inside = (z_m >= patch.from_m) & (z_m <= patch.to_m) & patch.covers_azimuth(azimuth_rad)[None, :]
        strength = np.float32(patch.severity) * inside
        colour += strength[:, :, None] * (DEFECT_BGR[patch.kind] - colour)
    return colour


def _wire_segments(scene: Scene, view: _View, rope: int) -> list[tuple[tuple[float, float], tuple[float, float], float]]:
    """Level-image end points of the broken wires of rope ``rope`` that face the camera, with their distance."""
    segments = []
    radius_m = scene.nominal_radius_m
    axis_x, axis_y = scene.rope_x_m[rope], scene.rope_y_m
    away_x, away_y = view.x_m - axis_x, view.y_m - axis_y
    away_m = max(math.hypot(away_x, away_y), 1e-9)
    for defect in scene.defects_on(rope, ("broken_wire",)):
        for wire in defect.wire_ends:
            nx, ny = math.sin(wire.azimuth_rad), -math.cos(wire.azimuth_rad)
            if (nx * away_x + ny * away_y) / away_m < -0.5:
                continue
            out_m, up_m = wire.length_m * math.cos(wire.rise_rad), wire.length_m * math.sin(wire.rise_rad)
            root = view.project(axis_x + radius_m * nx, axis_y + radius_m * ny, wire.z_m)
            tip = view.project(axis_x + (radius_m + out_m) * nx, axis_y + (radius_m + out_m) * ny, wire.z_m + up_m)
            if root is not None and tip is not None:
                segments.append((root, tip, math.dist((view.x_m, view.y_m, view.z_m), (axis_x, axis_y, wire.z_m))))
    return segments


def _paint_wire_ends(image: np.ndarray, scene: Scene, view: _View, rope: int, lighting: Lighting) -> None:
    """Draw the broken wire ends as bright short lines, lit by the torch."""
    shift = 4
    for root, tip, distance_m in _wire_segments(scene, view, rope):
        gray = min(255.0, TORCH_GAIN * lighting.torch_power * WIRE_ALBEDO / distance_m**2 + 255 * lighting.ambient)
        colour = tuple(gray * c for c in WIRE_BGR)
        p0 = (round(root[0] * 2**shift), round(root[1] * 2**shift))
        p1 = (round(tip[0] * 2**shift), round(tip[1] * 2**shift))
        cv2.line(image, p0, p1, colour, 1, cv2.LINE_AA, shift)


# ------------------------------------------------------------------------------------------- sensor


@lru_cache(maxsize=4)
def _noise_bank(size: int, sigma_levels: float) -> tuple[np.ndarray, np.ndarray]:
    """A fixed bank of Gaussian noise, a few frames long, split into its positive and negative parts (uint8)
    so that a frame adds it with two saturating operations; frames read it at random offsets."""
    levels = np.rint(sigma_levels * np.random.default_rng(0x0015E).standard_normal(size * NOISE_BANK_FRAMES))
    positive = np.clip(levels, 0, 255).astype(np.uint8)
    negative = np.clip(-levels, 0, 255).astype(np.uint8)
    positive.setflags(write=False)
    negative.setflags(write=False)
    return positive, negative


def _sensor(image: np.ndarray, rng: np.random.Generator | None, noise: float, jpeg_quality: int | None) -> np.ndarray:
    """Sensor noise (Gaussian, sigma = noise * 255, saturating) then an optional JPEG round trip."""
    if noise > 0:
        rng = rng if rng is not None else np.random.default_rng(0)
        positive, negative = _noise_bank(image.size, round(noise * 255, 3))
        offset = int(rng.integers(0, positive.size - image.size))
        window = slice(offset, offset + image.size)
        image = cv2.subtract(cv2.add(image, positive[window].reshape(image.shape)), negative[window].reshape(image.shape))
    if jpeg_quality is None:
        return image
    return jpeg_round_trip(image, jpeg_quality)[0]


def jpeg_round_trip(image: np.ndarray, quality: int) -> tuple[np.ndarray, bytes]:
    """The image as a camera that compresses to JPEG delivers it, and the JPEG bytes it sent."""
    _, encoded = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    return cv2.imdecode(encoded, cv2.IMREAD_COLOR), encoded.tobytes()


# -------------------------------------------------------------------------------------------- truth


def rope_truth_in_view(scene: Scene, pose: Pose, intrinsics: CameraIntrinsics) -> list[dict]:
    """Labels of every rope whose axis is in view: position and envelope on the middle row, distance,
    true and nominal diameter, and the defects in view with their boxes (the evaluation truth)."""
    view = _View.of(pose, intrinsics)
    warp = _attitude_warp(intrinsics, pose.roll_rad, pose.pitch_rad)
    unwarp = cv2.invertAffineTransform(warp)
    labels = []
    for rope in range(scene.rope_count):
        label = _rope_label(scene, view, rope, warp, unwarp)
        if label is not None:
            labels.append(label)
    return labels


def _rope_label(scene: Scene, view: _View, rope: int, warp: np.ndarray, unwarp: np.ndarray) -> dict | None:
    """One rope's label, or None if its axis is not in view on the middle row."""
    k = view.intrinsics
    nominal = _silhouette(view, scene.rope_x_m[rope], scene.rope_y_m, scene.nominal_radius_m)
    if nominal is None:
        return None
    middle_v = float(k.height_px // 2)
    center_px, level_v = _on_row(nominal.center_px, middle_v, unwarp)
    front_m = nominal.axis_forward_m - scene.nominal_radius_m
    z_m = view.z_m + float(view.row_slope(level_v)) * front_m
    if not (0 <= center_px <= k.width_px - 1 and scene.rope_bottom_m <= z_m <= scene.rope_top_m):
        return None
    radius_m = scene.radius_m(rope, z_m)
    local = _silhouette(view, scene.rope_x_m[rope], scene.rope_y_m, radius_m) or nominal
    return {
        "index": rope,
        "center_x_px": center_px,
        "left_px": _on_row(local.left_px, middle_v, unwarp)[0],
        "right_px": _on_row(local.right_px, middle_v, unwarp)[0],
        "distance_cm": 100 * nominal.axis_distance_m,
        "diameter_mm": 2000 * radius_m,
        "nominal_diameter_mm": 2000 * scene.nominal_radius_m,
        "defects": _defect_labels(scene, view, rope, nominal, warp),
    }


def _on_row(level_u_px: float, row_v_px: float, unwarp: np.ndarray) -> tuple[float, float]:
    """Where the level image's vertical line u = ``level_u_px`` crosses row ``row_v_px`` of the tilted image:
    the tilted image's column there, and the level image's row it came from."""
    column_px = (level_u_px - unwarp[0, 1] * row_v_px - unwarp[0, 2]) / unwarp[0, 0]
    level_v_px = unwarp[1, 0] * column_px + unwarp[1, 1] * row_v_px + unwarp[1, 2]
    return float(column_px), float(level_v_px)


def _defect_labels(scene: Scene, view: _View, rope: int, silhouette: _Silhouette, warp: np.ndarray) -> list[dict]:
    """The defects of one rope that show in the image, with their boxes [x, y, w, h] in pixels."""
    labels = []
    for defect in scene.defects_on(rope):
        level_box = _level_box(scene, view, rope, defect, silhouette)
        box = None if level_box is None else _warped_box(level_box, warp, view.intrinsics)
        if box is not None:
            labels.append({"kind": defect.kind, "box_px": box})
    return labels


def _level_box(scene: Scene, view: _View, rope: int, defect: SceneDefect, silhouette: _Silhouette) -> tuple[float, float, float, float] | None:
    """A defect's extent (u0, v0, u1, v1) in the level image, or None if it faces away."""
    if defect.kind == "broken_wire":
        points = [p for root, tip, _ in _wire_segments(scene, view, rope) for p in (root, tip)]
        if not points:
            return None
        us, vs = zip(*points)
        return min(us) - 1, min(vs) - 1, max(us) + 1, max(vs) + 1
    columns = np.arange(math.ceil(silhouette.left_px), math.floor(silhouette.right_px) + 1)
    if columns.size == 0:
        columns = np.array([round(silhouette.center_px)])
    hits = _hit_rope(view, scene.rope_x_m[rope], scene.rope_y_m, scene.nominal_radius_m, columns)
    if defect.kind in ("rust", "rouge"):
        on_patch = defect.covers_azimuth(hits.azimuth_rad)
        if not on_patch.any():
            return None
        columns, depth_m = columns[on_patch], hits.depth_m[on_patch]
        u0, u1 = columns.min() - 0.5, columns.max() + 0.5
    else:
        depth_m = hits.depth_m
        u0, u1 = silhouette.left_px, silhouette.right_px
    k = view.intrinsics
    z_low_m, z_high_m = max(defect.from_m, scene.rope_bottom_m), min(defect.to_m, scene.rope_top_m)
    v0 = float((k.cy_px - k.fy_px * (z_high_m - view.z_m) / depth_m).min())
    v1 = float((k.cy_px - k.fy_px * (z_low_m - view.z_m) / depth_m).max())
    return float(u0), v0, float(u1), v1


def _warped_box(level_box: tuple[float, float, float, float], warp: np.ndarray, intrinsics: CameraIntrinsics) -> list[int] | None:
    """The integer box [x, y, w, h] around a level-image box after the attitude warp, cut to the image."""
    u0, v0, u1, v1 = level_box
    corners = np.array([[u0, v0, 1], [u1, v0, 1], [u0, v1, 1], [u1, v1, 1]]) @ warp.T
    x0 = max(0, math.floor(corners[:, 0].min() + 0.5))
    y0 = max(0, math.floor(corners[:, 1].min() + 0.5))
    x1 = min(intrinsics.width_px, math.floor(corners[:, 0].max() + 0.5) + 1)
    y1 = min(intrinsics.height_px, math.floor(corners[:, 1].max() + 0.5) + 1)
    if x1 <= x0 or y1 <= y0:
        return None
    return [x0, y0, x1 - x0, y1 - y0]
