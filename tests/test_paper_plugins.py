"""The paper plugin set on rendered frames: recognition, distance, rust/rouge and under-size."""

from __future__ import annotations

from dataclasses import replace

import math

import cv2
import numpy as np
import pytest
from pydantic import ValidationError

from mission.sim.settings import SimSettings
from mission.load.mission_file import Mission
from mission.host.pipeline import Pipeline
from mission.host.manager import load_plugins
from mission.sim.render import Pose, render_view, rope_truth_in_view
from mission.sim.scene import Scene
from mission.types import CameraIntrinsics, Frame, RopeDetection, position_class
from plugins.paper.colour import rouge_defect, rust_defect
from plugins.paper.distance import estimate_distance_cm
from plugins.paper.options import PaperOptions
from plugins.paper.recognition import recognise_ropes, rope_template
from plugins.paper.thinning import zhang_suen_thin
from plugins.paper.undersize import measure_diameter_mm

FITTED_A, FITTED_B = -5.7510, 61.443
"""The distance model fitted to the simulator's default torch by benchmarks/fit_paper_distance.py."""
INTRINSICS = CameraIntrinsics.ardrone_front()
CAMERA_Z_M = 2.0


def make_mission(count: int = 1, defects: tuple[dict, ...] = (), paper_options: dict | None = None) -> Mission:
    """A mission with ``count`` 10 mm ropes, the given placed defects and paper options."""
    return Mission.model_validate(
        {
            "mission": "t",
            "building": {"rope_length_m": 12},
            "stages": [{"name": "takeoff"}],
            "ropes": {"count": count, "lay_length_mm": 65, "strands": 8},
            "pipeline": {"options": {"paper": paper_options or {}}},
            "sim": {"defects": list(defects)},
        }
    )


def render(mission: Mission, distance_m: float, camera_x_m: float = 0.0, z_m: float = CAMERA_Z_M) -> tuple[Frame, list[dict]]:
    """A frame from ``distance_m`` in front of the rope plane, with the mission's noise and JPEG, and its truth.

    The ropes are drawn as smooth cylinders, the frames the paper's method was made for: its Hough lines need
    a straight outline, which a real rope's strands scallop (``benchmarks/perception.py`` scores it on those)."""
    scene = replace(Scene.from_mission(mission), scalloped=False)
    pose = Pose(camera_x_m, scene.rope_y_m - distance_m, z_m, 0.0)
    sim = SimSettings.of(mission)
    image = render_view(scene, pose, INTRINSICS, sim.lighting, rng=np.random.default_rng(7), noise=sim.camera_noise, jpeg_quality=sim.jpeg_quality)
    return Frame(image, 0.0, 1, INTRINSICS), rope_truth_in_view(scene, pose, INTRINSICS)


def detection_of(detections: list[RopeDetection], truth: dict) -> RopeDetection:
    """The detection whose centre is nearest the true rope's axis."""
    return min(detections, key=lambda d: abs(d.center_x_px - truth["center_x_px"]))


@pytest.fixture(scope="module")
def fitted() -> PaperOptions:
    return PaperOptions(distance_a=FITTED_A, distance_b=FITTED_B)


def test_options_have_the_papers_defaults_and_forbid_unknown_keys() -> None:
    options = PaperOptions()
    assert (options.distance_a, options.distance_b) == (-3.0857, 38.591)
    with pytest.raises(ValidationError):
        PaperOptions.model_validate({"white_treshold": 10})
    with pytest.raises(ValidationError):
        PaperOptions(white_gate_px=(10, 5))


@pytest.mark.parametrize("rope_u_px", [20, 80, 120, 160, 200, 240, 300])
def test_position_class_and_centre_at_lateral_positions(rope_u_px: float) -> None:
    distance_m = 0.25
    mission = make_mission()
    frame, truth = render(mission, distance_m, camera_x_m=-(rope_u_px - INTRINSICS.cx_px) * distance_m / INTRINSICS.fx_px)
    [found] = recognise_ropes(frame, PaperOptions())
    [rope] = truth
    assert found.position_class == position_class(rope["left_px"], rope["right_px"], INTRINSICS.width_px)
    assert abs(found.center_x_px - rope["center_x_px"]) <= 2
    assert found.box_px[0] <= found.left_px < found.right_px <= found.box_px[0] + found.box_px[2]


def test_positions_cover_all_seven_classes() -> None:
    width = INTRINSICS.width_px
    classes = {position_class(u - 4, u + 4, width) for u in (20, 80, 120, 160, 200, 240, 300)}
    assert classes == set(range(7))


def test_four_ropes_in_view_give_four_detections_left_to_right() -> None:
    frame, truth = render(make_mission(count=4), 0.25)
    found = recognise_ropes(frame, PaperOptions())
    assert len(found) == 4
    assert [d.center_x_px for d in found] == sorted(d.center_x_px for d in found)
    for detection, rope in zip(found, sorted(truth, key=lambda r: r["center_x_px"])):
        assert abs(detection.center_x_px - rope["center_x_px"]) <= 2


def test_black_frame_is_outside_the_gate() -> None:
    black = Frame(np.zeros((240, 320, 3), np.uint8), 0.0, 0, INTRINSICS)
    assert recognise_ropes(black, PaperOptions()) == []


def test_washed_out_frame_is_outside_the_gate() -> None:
    white = np.zeros((240, 320, 3), np.uint8)
    white[:, :200] = 255
    assert recognise_ropes(Frame(white, 0.0, 0, INTRINSICS), PaperOptions()) == []


@pytest.mark.parametrize("distance_m", [0.15, 0.25, 0.35])
def test_distance_with_fitted_coefficients(distance_m: float, fitted: PaperOptions) -> None:
    frame, [rope] = render(make_mission(), distance_m)
    [found] = recognise_ropes(frame, fitted)
    assert estimate_distance_cm(frame, found, fitted) == pytest.approx(rope["distance_cm"], abs=2.5)


def test_distance_is_none_without_white_pixels() -> None:
    dark = Frame(np.full((240, 320, 3), 60, np.uint8), 0.0, 0, INTRINSICS)
    detection = RopeDetection(center_x_px=160, left_px=155, right_px=165, score=1.0, box_px=(155, 0, 11, 240))
    assert estimate_distance_cm(dark, detection, PaperOptions()) is None


def colour_frame(kind: str) -> tuple[Frame, list[dict]]:
    """Four ropes at 25 cm, rope 1 stained with ``kind`` around the camera's height."""
    mission = make_mission(count=4, defects=({"rope": 1, "kind": kind, "from_m": 1.0, "to_m": 3.0, "severity": 0.7},))
    return render(mission, 0.25)


@pytest.mark.parametrize(("kind", "finder", "other"), [("rust", rust_defect, rouge_defect), ("rouge", rouge_defect, rust_defect)])
def test_colour_defect_found_on_its_rope_only(kind: str, finder, other) -> None:
    frame, truth = colour_frame(kind)
    options = PaperOptions()
    found = recognise_ropes(frame, options)
    for rope in truth:
        detection = detection_of(found, rope)
        defect = finder(frame, detection, options)
        assert other(frame, detection, options) is None
        if rope["index"] != 1:
            assert defect is None
            continue
        assert defect is not None and defect.kind == kind and 0.1 <= defect.severity <= 1
        [label] = rope["defects"]
        x, _, w, _ = defect.box_px
        lx, _, lw, _ = label["box_px"]
        assert x < lx + lw and lx < x + w


def test_pipeline_hooks_find_rust_and_measure_distance() -> None:
    mission = make_mission(count=4, defects=({"rope": 2, "kind": "rust", "from_m": 1.0, "to_m": 3.0},), paper_options={"distance_a": FITTED_A, "distance_b": FITTED_B})
    pipeline = Pipeline.from_mission(load_plugins(), mission)
    frame, truth = render(mission, 0.25)
    found = pipeline.find_ropes(frame, None)
    assert len(found) == 4
    for rope in truth:
        detection = detection_of(found, rope)
        distance_cm = pipeline.distance_cm(frame, detection, None)
        rusty = rope["index"] == 2
        if not rusty:  # a rust-coloured rope is not white: the paper's distance model cannot see it
            assert distance_cm == pytest.approx(rope["distance_cm"], abs=2.5)
        kinds = {defect.kind for defect in pipeline.defects(frame, detection, distance_cm)}
        assert ("rust" in kinds) == rusty and "rouge" not in kinds


@pytest.mark.parametrize(("z_m", "undersized"), [(CAMERA_Z_M, True), (5.0, False)])
def test_diameter_hook_reads_the_thin_section_below_the_limit(z_m: float, undersized: bool) -> None:
    mission = make_mission(defects=({"rope": 0, "kind": "undersize", "from_m": 1.0, "to_m": 3.0, "severity": 0.2},), paper_options={"distance_a": FITTED_A, "distance_b": FITTED_B})
    pipeline = Pipeline.from_mission(load_plugins(), mission)
    frame, [rope] = render(mission, 0.20, z_m=z_m)
    [detection] = pipeline.find_ropes(frame, None)
    distance_cm = pipeline.distance_cm(frame, detection, None)
    measured_mm = pipeline.diameter_mm(frame, detection, distance_cm)
    assert measured_mm == pytest.approx(rope["diameter_mm"], rel=0.12)
    limit_mm = mission.ropes.reference_mm * (1 - mission.inspection.undersize_pct / 100)
    assert (measured_mm < limit_mm) == undersized


def test_diameter_scales_with_true_distance() -> None:
    frame, [rope] = render(make_mission(), 0.25)
    [detection] = recognise_ropes(frame, PaperOptions())
    assert measure_diameter_mm(frame, detection, rope["distance_cm"], PaperOptions()) == pytest.approx(10.0, rel=0.08)
    assert measure_diameter_mm(frame, detection, None, PaperOptions()) is None


def test_zhang_suen_thins_a_bar_and_a_disc_to_one_pixel() -> None:
    mask = np.zeros((60, 80), np.uint8)
    cv2.rectangle(mask, (10, 5), (16, 55), 255, -1)
    cv2.circle(mask, (50, 30), 12, 255, -1)
    thin = zhang_suen_thin(mask) > 0
    assert set(np.unique(thin[8:52, :30].sum(axis=1))) == {1}
    assert not (thin[:-1, :-1] & thin[1:, :-1] & thin[:-1, 1:] & thin[1:, 1:]).any()
    assert thin[:, 40:].any() and not thin[~(mask > 0)].any()


def test_rope_template_is_a_bright_bar_between_dark_sides() -> None:
    template = rope_template(12, 12, 120)
    assert template.shape == (120, 36) and not template.flags.writeable
    assert (template[:, 12:24] == 255).all() and (template[:, :12] == 0).all() and (template[:, 24:] == 0).all()
    assert math.isclose(template.mean(), 255 / 3)
