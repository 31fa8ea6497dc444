"""Labelled frames from the simulator: DESIGN.md's format, the sweep's coverage, exact labels, distractors."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from mission.tools.cli import main
from mission.sim.dataset import ABSENT_CONTENTS, RANDOMISED, Sweep, labelled_frames, write_dataset
from mission.load.mission_file import Mission
from mission.sim.settings import Lighting
from mission.sim.render import Pose, render_view, rope_truth_in_view
from mission.sim.scene import ROPE_LOOKS, Distractor, Scene
from mission.types import CameraIntrinsics, position_class

DEMO = Path(__file__).resolve().parents[1] / "missions" / "demo.yaml"
FRAME_KEYS = {"image", "ropes", "position_class"}
ROPE_KEYS = {"index", "center_x_px", "left_px", "right_px", "distance_cm", "diameter_mm", "nominal_diameter_mm", "defects",
             "strands", "lay_length_mm"}
CAMERA_KEYS = {"width", "height", "fx", "fy", "cx", "cy"}
CLEAN = replace(Sweep(), roll_deg=0.0, blur_share=0.0, noise_levels=(0.0,), jpeg_quality=None, torch_factor=(1.0, 1.0),
                absent_share=0.0, distractor_share=0.0, defect_share=0.0)


def mission() -> Mission:
    return Mission.model_validate({"mission": "dataset test", "building": {"rope_length_m": 12}, "stages": [{"name": "takeoff"}]})


def read_jsonl(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_writes_n_frames_in_the_design_format_with_a_fifth_rope_absent(tmp_path: Path) -> None:
    out = tmp_path / "frames"
    write_dataset(mission(), out, 20, seed=3)
    labels, sweep = read_jsonl(out / "labels.jsonl"), read_jsonl(out / "sweep.jsonl")
    camera = json.loads((out / "camera.json").read_text())
    assert len(labels) == len(sweep) == 20 and set(camera) == CAMERA_KEYS and camera["width"] == 320
    for label in labels:
        assert set(label) == FRAME_KEYS
        assert cv2.imread(str(out / label["image"])).shape == (240, 320, 3)
        for rope in label["ropes"]:
            assert set(rope) == ROPE_KEYS
            assert rope["left_px"] < rope["center_x_px"] < rope["right_px"]
            assert all(set(defect) == {"kind", "box_px"} and len(defect["box_px"]) == 4 for defect in rope["defects"])
        assert [rope["center_x_px"] for rope in label["ropes"]] == sorted(rope["center_x_px"] for rope in label["ropes"])
    absent = [(label, made) for label, made in zip(labels, sweep) if made["content"] != "ropes"]
    assert sorted(made["content"] for _, made in absent) == sorted(ABSENT_CONTENTS)
    assert all(label["ropes"] == [] and label["position_class"] is None for label, _ in absent)


def test_rails_and_cables_are_flat_bands_that_are_not_labelled() -> None:
    frames = [frame for frame in labelled_frames(mission(), 20, seed=3) if frame.conditions["content"] in ("rail", "cable")]
    reflectance = {}
    for frame in frames:
        gray = cv2.cvtColor(frame.image, cv2.COLOR_BGR2GRAY).astype(float)
        profile = gray[60:180].mean(axis=0)
        assert profile.max() - np.median(profile) > 10 and frame.label["ropes"] == []
        reflectance[frame.conditions["content"]] = (profile.max() - np.median(profile)) * frame.conditions["distance_cm"] ** 2
    assert reflectance["rail"] > 5 * reflectance["cable"]  # a rail is bright steel, a cable black rubber


def test_sweep_covers_counts_diameters_distances_and_every_defect_kind() -> None:
    frames = [frame for frame in labelled_frames(mission(), 80, seed=1) if frame.conditions["content"] == "ropes"]
    made = [frame.conditions for frame in frames]
    assert {m["rope_count"] for m in made} == {1, 2, 3, 4, 5, 6}
    assert all(8 <= m["diameter_mm"] <= 16 and 10 <= m["distance_cm"] <= 40 for m in made)
    assert {m["blur_px"] is None for m in made} == {True, False} and len({m["jpeg_quality"] for m in made}) > 10
    ropes = [rope for frame in frames for rope in frame.label["ropes"]]
    assert {defect["kind"] for rope in ropes for defect in rope["defects"]} == {"rust", "rouge", "undersize", "broken_wire"}
    undersize = [rope for rope in ropes if any(d["kind"] == "undersize" for d in rope["defects"])]
    assert all(0.80 <= rope["diameter_mm"] / rope["nominal_diameter_mm"] <= 0.94 for rope in undersize)
    assert 0.7 < max(frame.label["ropes"][0]["center_x_px"] for frame in frames) / 320 and \
        min(frame.label["ropes"][-1]["center_x_px"] for frame in frames) / 320 < 0.3


def test_a_rust_and_a_rouge_patch_on_one_rope_never_overlap() -> None:
    """Painted over, the first would be invisible yet labelled: every label must be there to see."""
    sweep = replace(CLEAN, defect_share=1.0)
    both = 0
    for frame in labelled_frames(mission(), 40, seed=11, sweep=sweep):
        for rope in frame.label["ropes"]:
            boxes = {d["kind"]: d["box_px"] for d in rope["defects"] if d["kind"] in ("rust", "rouge")}
            if len(boxes) == 2:
                both += 1
                (_, rust_y, _, rust_h), (_, rouge_y, _, rouge_h) = boxes["rust"], boxes["rouge"]
                assert rust_y + rust_h <= rouge_y or rouge_y + rouge_h <= rust_y
    assert both >= 10


def test_same_seed_same_frames_other_seed_other_frames() -> None:
    first, again, other = (list(labelled_frames(mission(), 6, seed)) for seed in (5, 5, 6))
    assert all(np.array_equal(a.image, b.image) and a.label == b.label for a, b in zip(first, again))
    assert any(a.label != b.label for a, b in zip(first, other))


def test_label_centres_sit_on_the_rendered_bright_band_of_a_clean_frame() -> None:
    checked = 0
    for frame in labelled_frames(mission(), 12, seed=11, sweep=CLEAN):
        profile = cv2.cvtColor(frame.image, cv2.COLOR_BGR2GRAY)[117:124].astype(float).mean(axis=0)
        for rope in frame.label["ropes"]:
            if rope["left_px"] < 1 or rope["right_px"] > 318:
                continue
            lo, hi = int(np.floor(rope["left_px"])) - 1, int(np.ceil(rope["right_px"])) + 2
            floor = profile[max(0, lo - 3):hi + 3].min()
            bright = np.flatnonzero(profile[lo:hi] > floor + 0.5 * (profile[lo:hi].max() - floor)) + lo
            assert abs((bright[0] + bright[-1]) / 2 - rope["center_x_px"]) <= 1.0
            checked += 1
        nearest = min(frame.label["ropes"], key=lambda rope: abs(rope["center_x_px"] - 160))
        assert frame.label["position_class"] == position_class(nearest["left_px"], nearest["right_px"], 320)
    assert checked >= 10


def test_distractor_renders_where_placed_without_strands_and_flights_are_unchanged() -> None:
    camera = CameraIntrinsics.ardrone_front()
    plain = Scene.from_mission(mission())
    assert plain.distractors == ()
    scene = replace(plain, rope_x_m=(), strand_phase_rad=(), distractors=(Distractor("rail", 0.0, plain.rope_y_m, 0.07),))
    pose = Pose(0.0, plain.rope_y_m - 0.3, 1.5, 0.0)
    gray = cv2.cvtColor(render_view(scene, pose, camera, Lighting()), cv2.COLOR_BGR2GRAY).astype(float)
    half_px = camera.fx_px * 0.035 / 0.3
    inside = gray[:, int(160 - half_px) + 2:int(160 + half_px) - 1]
    assert inside.min() > 3 * gray[:, :int(160 - half_px) - 2].max()
    assert np.abs(np.diff(inside[60:180, 2])).max() <= 2  # flat down its length: no strands
    assert rope_truth_in_view(scene, pose, camera) == []


def test_cli_writes_640x360_frames_through_set_overrides_and_refuses_an_existing_folder(tmp_path: Path, capsys) -> None:
    out = tmp_path / "wide"
    args = ["dataset", str(DEMO), "--out", str(out), "--frames", "3", "--seed", "4",
            "--set", "drone.camera.width_px=640", "--set", "drone.camera.height_px=360"]
    assert main(args) == 0
    assert cv2.imread(str(out / "000000.png")).shape == (360, 640, 3)
    assert json.loads((out / "camera.json").read_text())["width"] == 640
    capsys.readouterr()
    assert main(args) == 2
    assert capsys.readouterr().err.count("\n") == 1
    with pytest.raises(SystemExit):
        main(["dataset", str(DEMO)])


def test_randomised_frames_draw_their_camera_construction_and_look_and_say_so() -> None:
    """Each frame of the randomised sweep has its own field of view (in its label), rope construction (in each
    rope's label), width in the image, surface, light, backdrop and camera response (in sweep.jsonl)."""
    frames = list(labelled_frames(mission(), 60, seed=2, sweep=RANDOMISED))
    made = [frame.conditions for frame in frames]
    assert {m["surface"] for m in made} == set(ROPE_LOOKS) and {m["light"] for m in made} == {"torch", "ambient"}
    assert {m["backdrop"] for m in made} == {"dark", "grey", "cluttered"}
    assert len({m["hfov_deg"] for m in made}) == 60 and all(40 <= m["hfov_deg"] <= 95 for m in made)
    assert len({m["gamma"] for m in made}) == 60 and {m["jpeg_quality"] is None for m in made} == {True, False}
    cameras = {frame.label["camera"]["fx"] for frame in frames}
    assert len(cameras) == 60 and all(frame.image.shape == (240, 320, 3) for frame in frames)
    ropes = [rope for frame in frames for rope in frame.label["ropes"]]
    assert {rope["strands"] for rope in ropes} == {6, 7, 8, 9}
    assert all(5.5 <= rope["lay_length_mm"] / rope["nominal_diameter_mm"] <= 8.0 for rope in ropes)
    widths = [m["width_px"] for m in made if m["content"] == "ropes"]
    assert min(widths) < 8 and max(widths) > 60


def test_randomised_labels_sit_on_the_rope_whatever_its_look() -> None:
    """Under every light, surface and backdrop the labelled envelope is where the rope is: just inside its
    edges the image differs from just outside them (in brightness or in texture) by more than the wall
    differs from itself a rope's width further out."""
    checked = 0
    for frame in labelled_frames(mission(), 40, seed=4, sweep=replace(RANDOMISED, blur_share=0.0, roll_deg=0.0, yaw_deg=0.0,
                                                                      distractor_share=0.0)):
        gray = frame.image.max(axis=2).astype(np.float32)
        level, texture = gray.mean(axis=0), np.abs(np.diff(gray, axis=0)).mean(axis=0)

        def contrast(a: slice, b: slice) -> float:
            return max(abs(level[a].mean() - level[b].mean()) / max(level[b].mean(), 1.0),
                       abs(texture[a].mean() - texture[b].mean()) / max(texture[b].mean(), 1.0))

        ropes = frame.label["ropes"]
        for i, rope in enumerate(ropes):
            left, right = int(rope["left_px"]), int(np.ceil(rope["right_px"]))
            width = right - left
            clear = all(abs(other["center_x_px"] - rope["center_x_px"]) > 3 * width for j, other in enumerate(ropes) if j != i)
            if width < 9 or left < 2 * width or right > 319 - 2 * width or not clear or rope["defects"]:
                continue
            rope_side, wall_side, far_wall = slice(right - width // 3, right - 2), slice(right + 2, right + width // 3), \
                slice(right + width + 2, right + width + width // 3)
            assert contrast(rope_side, wall_side) > contrast(far_wall, wall_side), (frame.label["image"], frame.conditions)
            checked += 1
    assert checked >= 5


def test_the_cli_writes_a_randomised_folder_that_eval_reads(tmp_path: Path, capsys) -> None:
    out = tmp_path / "randomised"
    assert main(["dataset", str(DEMO), "--out", str(out), "--frames", "4", "--seed", "9", "--randomise"]) == 0
    labels = read_jsonl(out / "labels.jsonl")
    assert all(set(label["camera"]) == CAMERA_KEYS for label in labels)
    capsys.readouterr()
    assert main(["eval", str(out), "--pipeline", "paper", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["frames"] == 4
