"""The broken-wire detector on the labelled frames of ``mission.testing`` and on a frame rendered for the test."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mission.api import CameraIntrinsics, Frame, RopeDetection, read_camera, read_image, read_labels
from mission.sim import Pose, Scene, SimSettings, render_view
from mission.testing import load_small_shaft
from ropescout_example_plugin.wires import WireOptions, broken_wire

OPTIONS = WireOptions()


def detection_of(rope: dict, height_px: int) -> RopeDetection:
    """A detection where the label says the rope is, as a perfect recognition plugin would give it."""
    left, right = rope["left_px"], rope["right_px"]
    return RopeDetection(rope["center_x_px"], left, right, 1.0, (int(left), 0, int(right - left) + 1, height_px), rope["index"])


def scores(folder: Path) -> tuple[int, int, int]:
    """(true positives, false positives, false negatives) over every labelled rope of a frames folder."""
    camera = read_camera(folder)
    tp = fp = fn = 0
    records = [json.loads(line) for line in (folder / "labels.jsonl").read_text().splitlines()]
    for label, record in zip(read_labels(folder), records):
        image = read_image(folder, label)
        frame = Frame(image, 0.0, 0, camera)
        for rope in record["ropes"]:
            truth = any(defect["kind"] == "broken_wire" for defect in rope["defects"])
            found = broken_wire(frame, detection_of(rope, image.shape[0]), OPTIONS) is not None
            tp, fp, fn = tp + (truth and found), fp + (found and not truth), fn + (truth and not found)
    return tp, fp, fn


def test_finds_most_broken_wires_and_reports_almost_none_elsewhere(labelled_frames: Path) -> None:
    tp, fp, fn = scores(labelled_frames)
    assert tp + fn >= 5, "the frames should show some broken wires"
    assert tp / (tp + fp) >= 0.8 and tp / (tp + fn) >= 0.5


def rendered(defects: list[dict]) -> tuple[Frame, RopeDetection]:
    """A frame of rope 1 of the small shaft from 25 cm at 2.1 m, with ``defects`` placed, and rope 1's detection."""
    mission = load_small_shaft(sim={"seed": 1, "defects": defects, "camera_noise": 0.0})
    scene = Scene.from_mission(mission)
    camera = CameraIntrinsics.ardrone_front()
    pose = Pose(scene.rope_x_m[1], scene.rope_y_m - 0.25, 2.1, 0.0)
    image = render_view(scene, pose, camera, SimSettings.of(mission).lighting, np.random.default_rng(0), 0.02, 80)
    half_px = camera.fx_px * 0.005 / 0.25
    centre = camera.cx_px
    return Frame(image, 0.0, 0, camera), RopeDetection(centre, centre - half_px, centre + half_px, 1.0, (0, 0, 1, 240), 1)


def test_a_broken_wire_in_view_is_boxed_around_its_wire_ends() -> None:
    frame, detection = rendered([{"rope": 1, "kind": "broken_wire", "from_m": 2.05, "to_m": 2.15}])
    found = broken_wire(frame, detection, OPTIONS)
    assert found is not None and found.kind == "broken_wire" and 0 < found.severity <= 1
    x, y, w, h = found.box_px
    assert x <= detection.left_px and x + w >= detection.right_px and 40 <= y and y + h <= 200


def test_a_sound_rope_has_no_broken_wire() -> None:
    frame, detection = rendered([{"rope": 1, "kind": "rust", "from_m": 2.0, "to_m": 2.2, "severity": 0.8}])
    assert broken_wire(frame, detection, OPTIONS) is None
