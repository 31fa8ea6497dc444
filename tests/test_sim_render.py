"""The simulated camera: ropes where the labels say, thin ropes visible, defects where they were placed,
and the torch's white pixels falling with distance (what the paper's distance model relies on)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from mission.load.mission_file import Mission
from mission.sim.settings import Lighting
from mission.sim.render import Pose, blackout_view, render_view, rope_truth_in_view
from mission.sim.scene import Scene
from mission.types import CameraIntrinsics

CAMERA = CameraIntrinsics.ardrone_front()
LIGHT = Lighting()
MIDDLE_ROW = CAMERA.height_px // 2


def scene_of(count: int = 1, defects: list[dict] | None = None, seed: int = 0) -> Scene:
    mission = Mission.model_validate({
        "mission": "render test",
        "building": {"rope_length_m": 10},
        "stages": [{"name": "takeoff", "params": {}}],
        "ropes": {"count": count, "nominal_diameter_mm": 10},
        "sim": {"seed": seed, "defects": defects or []},
    })
    return Scene.from_mission(mission)


def facing(scene: Scene, distance_m: float, x_m: float = 0.0, z_m: float = 1.0, **tilt: float) -> Pose:
    return Pose(x_m, scene.rope_y_m - distance_m, z_m, 0.0, **tilt)


def gray_of(image: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)


def bright_band(row_profile: np.ndarray) -> tuple[int, int]:
    """First and last column brighter than a third of the profile's peak above the dark background."""
    floor = np.median(row_profile)
    columns = np.nonzero(row_profile - floor > (row_profile.max() - floor) / 3)[0]
    return int(columns.min()), int(columns.max())


@pytest.mark.parametrize("x_m, roll_rad", [(0.0, 0.0), (0.031, 0.0), (-0.02, 0.08)])
def test_rope_at_25_cm_is_where_the_labels_say(x_m, roll_rad):
    scene = scene_of()
    pose = facing(scene, 0.25, x_m=x_m, roll_rad=roll_rad)
    gray = gray_of(render_view(scene, pose, CAMERA, LIGHT)).astype(float)
    profile = gray[MIDDLE_ROW - 3:MIDDLE_ROW + 4].mean(axis=0)  # a 5 degree tilt moves the edge < 0.3 px here
    (label,) = rope_truth_in_view(scene, pose, CAMERA)
    first, last = bright_band(profile)
    assert abs(first - label["left_px"]) <= 1 and abs(last - label["right_px"]) <= 1
    assert label["left_px"] < label["center_x_px"] < label["right_px"]
    assert label["distance_cm"] == pytest.approx(100 * np.hypot(x_m, 0.25), abs=0.01)
    assert label["diameter_mm"] == label["nominal_diameter_mm"] == 10.0


def test_rope_looks_narrower_further_away_and_a_10_mm_rope_shows_at_40_cm():
    scene = scene_of()
    widths = []
    for distance_m in (0.15, 0.25, 0.4):
        pose = facing(scene, distance_m)
        gray = gray_of(render_view(scene, pose, CAMERA, LIGHT, np.random.default_rng(1), noise=0.02, jpeg_quality=80))
        profile = gray[MIDDLE_ROW - 10:MIDDLE_ROW + 11].astype(float).mean(axis=0)
        first, last = bright_band(profile)
        widths.append(last - first + 1)
        (label,) = rope_truth_in_view(scene, pose, CAMERA)
        assert abs((first + last) / 2 - label["center_x_px"]) <= 1
    assert widths[0] > widths[1] > widths[2] >= 4
    assert profile.max() - np.median(profile) > 60  # at 40 cm still well above the dark shaft


def test_white_pixels_fall_steadily_with_distance():
    scene = scene_of()
    counts = [int((gray_of(render_view(scene, facing(scene, d), CAMERA, LIGHT)) >= 200).sum())
              for d in (0.10, 0.15, 0.20, 0.25, 0.30, 0.35, 0.40)]
    assert all(near > far for near, far in zip(counts, counts[1:])), counts
    assert counts[0] > 2000 and 5 <= counts[-1] <= 200, counts


@pytest.mark.parametrize("kind, hue_range", [("rust", (8, 22)), ("rouge", (170, 186))])
def test_colour_patch_has_its_hue_at_the_placed_height_only(kind, hue_range):
    scene = scene_of(defects=[{"rope": 0, "kind": kind, "from_m": 1.2, "to_m": 1.35, "severity": 0.7}])
    pose = facing(scene, 0.25, z_m=1.3)
    image = render_view(scene, pose, CAMERA, LIGHT, np.random.default_rng(2), noise=0.02, jpeg_quality=80)
    (label,) = rope_truth_in_view(scene, pose, CAMERA)
    (defect,) = label["defects"]
    x, y, w, h = defect["box_px"]
    assert defect["kind"] == kind and 0 < y and y + h < CAMERA.height_px
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV).astype(int)
    hue = np.where(hsv[..., 0] < 90, hsv[..., 0] + 180, hsv[..., 0]) if kind == "rouge" else hsv[..., 0]
    coloured = (hue >= hue_range[0]) & (hue <= hue_range[1]) & (hsv[..., 1] >= 90) & (hsv[..., 2] >= 40)
    core = coloured[y + 2:y + h - 2, x + 1:x + w - 1]
    rope_columns = slice(int(label["left_px"]) + 1, int(label["right_px"]))
    elsewhere = np.concatenate([coloured[:max(0, y - 3), rope_columns], coloured[y + h + 3:, rope_columns]])
    assert core.mean() > 0.6
    assert elsewhere.mean() < 0.01


def test_undersize_narrows_the_rope_and_the_label():
    scene = scene_of(defects=[{"rope": 0, "kind": "undersize", "from_m": 1.0, "to_m": 1.5, "severity": 0.3}])
    gray = gray_of(render_view(scene, facing(scene, 0.2, z_m=1.0), CAMERA, LIGHT)).astype(float)
    top_first, top_last = bright_band(gray[30:60].mean(axis=0))
    low_first, low_last = bright_band(gray[180:210].mean(axis=0))
    assert (top_last - top_first) < (low_last - low_first) - 2
    (label,) = rope_truth_in_view(scene, facing(scene, 0.2, z_m=1.1), CAMERA)
    assert label["diameter_mm"] == pytest.approx(7.0)
    assert [d["kind"] for d in label["defects"]] == ["undersize"]


def test_broken_wires_stick_out_of_the_rope_inside_their_box():
    scene = scene_of(defects=[{"rope": 0, "kind": "broken_wire", "from_m": 1.0, "to_m": 1.0}])
    pose = facing(scene, 0.2)
    gray = gray_of(render_view(scene, pose, CAMERA, LIGHT)).astype(int)
    (label,) = rope_truth_in_view(scene, pose, CAMERA)
    (defect,) = label["defects"]
    x, y, w, h = defect["box_px"]
    outside_rope = np.ones(CAMERA.width_px, bool)
    outside_rope[int(label["left_px"]) - 1:int(label["right_px"]) + 2] = False
    bright_outside = (gray > 80) & outside_rope[None, :]
    ys, xs = np.nonzero(bright_outside)
    assert len(xs) > 0
    assert np.all((xs >= x) & (xs < x + w) & (ys >= y) & (ys < y + h))


def test_blackout_view_is_dark_noise():
    image = blackout_view(CAMERA, np.random.default_rng(0), noise=0.02, jpeg_quality=80)
    assert image.shape == (240, 320, 3) and image.mean() < 5 and image.max() < 60


def test_nothing_in_view_facing_the_back_wall():
    scene = scene_of(count=4)
    assert rope_truth_in_view(scene, Pose(0.0, 0.4, 1.0, np.pi), CAMERA) == []
    assert len(rope_truth_in_view(scene, facing(scene, 0.5), CAMERA)) == 4


@pytest.mark.parametrize("length_px", [4, 7])
def test_motion_blur_across_spreads_the_rope_about_its_label_without_moving_it(length_px):
    """The image is taken at mid-exposure, where the labels are: blurred, the rope's brightness spreads but
    its centroid stays put (a box of even length anchored off-centre moved it half a pixel)."""
    scene, pose = scene_of(), facing(scene_of(), 0.25)
    [label] = rope_truth_in_view(scene, pose, CAMERA)

    def centroid_px(blur_px):
        row = gray_of(render_view(scene, pose, CAMERA, LIGHT, blur_px=blur_px))[MIDDLE_ROW].astype(float)
        above = np.clip(row - np.median(row), 0, None)
        return float((above * np.arange(row.size)).sum() / above.sum())

    sharp, blurred = centroid_px(None), centroid_px((length_px, 1))
    assert sharp == pytest.approx(label["center_x_px"], abs=0.3)
    assert blurred == pytest.approx(sharp, abs=0.05)


def test_a_rolled_camera_sees_the_scene_in_its_corners_not_the_border_repeated():
    """A rope across the left border under 4 degrees of roll: lower down its left edge comes into view, and
    the wall left of it is dark (a turned level image would repeat the level view's border, the rope, there)."""
    scene = scene_of()
    roll_rad = math.radians(4.0)
    pose = facing(scene, 0.3, x_m=0.222, roll_rad=roll_rad)
    [label] = rope_truth_in_view(scene, pose, CAMERA)
    gray = gray_of(render_view(scene, pose, CAMERA, LIGHT)).astype(float)
    rows = np.arange(CAMERA.height_px)
    left_edge_px = label["left_px"] + math.tan(roll_rad) * (rows - MIDDLE_ROW)
    clear = [(row, int(edge) - 1) for row, edge in zip(rows, left_edge_px) if edge >= 3]
    assert len(clear) >= 20
    assert max(gray[row, :end].max() for row, end in clear) < 0.3 * gray.max()
