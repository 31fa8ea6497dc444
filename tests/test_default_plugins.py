"""The default plugin set on rendered frames: no rope where there is none, every rope where there is one,
distance from the strands, diameter from sub-pixel edges, rust against rouge, broken wires."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
from pydantic import ValidationError

from mission.sim.camera_response import CameraResponse
from mission.sim.settings import Lighting, SimSettings
from mission.load.mission_file import Mission
from mission.host.pipeline import Pipeline
from mission.host.manager import load_plugins
from mission.sim.render import Pose, blackout_view, render_view, rope_truth_in_view
from mission.sim.looks import ROPE_LOOKS
from mission.sim.scene import Backdrop, Distractor, Scene
from mission.types import CameraIntrinsics, Frame, RopeDetection, RopeGeometry, Telemetry, position_class
from plugins.default.analysis import frame_analysis
from plugins.default.candidates import TEXTURE_EDGED
from plugins.default.colour import hue_saturation, may_be_coloured
from plugins.default.options import DefaultOptions, settings_for
from plugins.default.recognition import GLARING, stands_out
from plugins.default.reduced import DETECTOR_WIDTH_PX, block_centres_px, reduced

CAMERA = CameraIntrinsics.ardrone_front()
CAMERA_Z_M = 2.0


def make_mission(count: int = 4, defects: tuple[dict, ...] = (), torch_power: float = 1.0, options: dict | None = None,
                 diameter_mm: float = 10.0) -> Mission:
    """A mission with ``count`` ropes (10 mm, 45 mm apart), the default set doing every job, and the given placed defects."""
    return Mission.model_validate({
        "mission": "default set",
        "building": {"rope_length_m": 12},
        "stages": [{"name": "takeoff"}],
        "ropes": {"count": count, "nominal_diameter_mm": diameter_mm, "spacing_mm": 35.0 + diameter_mm},
        "pipeline": {"recognition": "default", "distance": "default", "diameter": "default", "defects": ["default"],
                     "options": {"default": options or {}}},
        "sim": {"defects": list(defects), "lighting": {"torch_power": torch_power}},
    })


@pytest.fixture(scope="module")
def plugins():
    return load_plugins()


def pipeline_of(plugins, mission: Mission, unknown_spacing: bool = False) -> Pipeline:
    """The mission's pipeline; with ``unknown_spacing`` told neither the count nor the spacing nor the
    nominal diameter (as for a folder of mixed frames), so that the strands alone must range."""
    pipeline = Pipeline.from_mission(plugins, mission)
    if unknown_spacing:
        pipeline = replace(pipeline, ropes=RopeGeometry(lay_length_mm=65.0, strands=8))
    return pipeline


def render(mission: Mission, distance_m: float, camera_x_m: float = 0.0, roll_rad: float = 0.0, scene: Scene | None = None,
           blur_px: tuple[int, int] | None = None, camera: CameraIntrinsics = CAMERA) -> tuple[Frame, list[dict]]:
    """A frame ``distance_m`` in front of the rope plane with the mission's noise and JPEG (and motion blur
    ``blur_px``), and its labels."""
    scene = scene or Scene.from_mission(mission)
    pose = Pose(camera_x_m, scene.rope_y_m - distance_m, CAMERA_Z_M, 0.0, roll_rad=roll_rad)
    sim = SimSettings.of(mission)
    image = render_view(scene, pose, camera, sim.lighting, np.random.default_rng(3), sim.camera_noise, sim.jpeg_quality, blur_px)
    return Frame(image, 0.0, 1, camera), rope_truth_in_view(scene, pose, camera)


def label_position_class(label: dict) -> int:
    return position_class(label["left_px"], label["right_px"], CAMERA.width_px)


def matched(detections: list[RopeDetection], label: dict) -> RopeDetection:
    return min(detections, key=lambda d: abs(d.center_x_px - label["center_x_px"]))


def test_options_forbid_unknown_keys_and_check_ranges() -> None:
    with pytest.raises(ValidationError):  # the geometry is the mission's ropes, not an option
        DefaultOptions.model_validate({"lay_length_mm": 60})
    with pytest.raises(ValidationError):
        DefaultOptions(distance_range_cm=(40, 10))


def test_geometry_comes_from_ropes_with_fallbacks_where_it_is_unknown() -> None:
    options = DefaultOptions()
    told = settings_for(options, RopeGeometry(count=3, nominal_diameter_mm=12.0, spacing_mm=50.0, lay_length_mm=80.0, strands=6))
    assert (told.lay_length_mm, told.strands, told.nominal_diameter_mm, told.spacing_mm) == (80.0, 6, 12.0, 50.0)
    assert told.diameters_m == pytest.approx((0.009, 0.015))
    unknown = settings_for(options, RopeGeometry())
    assert (unknown.lay_length_mm, unknown.strands, unknown.nominal_diameter_mm, unknown.spacing_mm) == (65.0, 8, None, None)
    assert unknown.diameters_m == pytest.approx((0.0045, 0.0225))
    assert told.tuning == options


def test_black_frame_and_bare_wall_have_no_rope(plugins) -> None:
    mission = make_mission()
    pipeline = pipeline_of(plugins, mission)
    black = Frame(blackout_view(CAMERA, np.random.default_rng(1), 0.03, 60), 0.0, 1, CAMERA)
    assert pipeline.find_ropes(black, None) == []
    bare = replace(Scene.from_mission(mission), rope_x_m=(), strand_phase_rad=(), defects=())
    for distance_m in (0.15, 0.4):
        frame, labels = render(mission, distance_m, scene=bare)
        assert labels == [] and pipeline.find_ropes(frame, None) == []


@pytest.mark.parametrize("kind, width_mm", [("rail", 60.0), ("cable", 40.0)])
def test_rail_or_cable_alone_is_not_a_rope(plugins, kind: str, width_mm: float) -> None:
    mission = make_mission()
    base = Scene.from_mission(mission)
    scene = replace(base, rope_x_m=(), strand_phase_rad=(), defects=(), distractors=(Distractor(kind, 0.0, base.rope_y_m, width_mm / 1000),))
    pipeline = pipeline_of(plugins, mission)
    for distance_m in (0.15, 0.3):
        frame, _ = render(mission, distance_m, scene=scene)
        assert pipeline.find_ropes(frame, None) == []


def test_a_dull_rail_standing_out_from_a_far_wall_is_not_a_rope(plugins) -> None:
    """Smeared along its length it shows no texture and stands out of the far wall as far as a glaring rope,
    but stays dull: rail steel is no rope's bright steel."""
    mission = make_mission()
    base = Scene.from_mission(mission)
    rail = Distractor("rail", 0.0, base.rope_y_m + 0.15, 0.05)
    scene = replace(base, rope_x_m=(), strand_phase_rad=(), defects=(), distractors=(rail,))
    frame, _ = render(mission, 0.2, scene=scene, blur_px=(1, 7))
    assert pipeline_of(plugins, mission).find_ropes(frame, None) == []


def test_a_rope_glaring_at_the_border_is_found_whole_in_the_profiles(plugins) -> None:
    """A lone 15 mm rope 10 cm away, a quarter of it beyond the left border: its band touches the border and
    must stand out of the wall whole (were the border repeated outward, the rope would read as wall)."""
    mission = make_mission(count=1, diameter_mm=15.0)
    frame, [label] = render(mission, 0.10, camera_x_m=0.07)
    assert label["left_px"] < 0 < label["right_px"]
    pipeline = pipeline_of(plugins, mission)
    [found] = pipeline.find_ropes(frame, None)
    assert found.center_x_px == pytest.approx(label["center_x_px"], abs=3.0)
    assert found.position_class == label_position_class(label)
    assert pipeline.diameter_mm(frame, found, None) is None  # one edge is beyond the border


def test_an_edge_just_inside_the_border_is_measured_not_completed(plugins) -> None:
    """The rope's left edge 3 px inside the view: the straightened crop runs past the border, but the wall
    beside the edge is in view, so the edge is found there rather than completed from the strands."""
    mission = make_mission(count=1)
    frame, [label] = render(mission, 0.10, camera_x_m=0.067)
    assert 0 < label["left_px"] < 5
    [found] = pipeline_of(plugins, mission).find_ropes(frame, None)
    assert found.left_px == pytest.approx(label["left_px"], abs=1.0)
    assert found.right_px == pytest.approx(label["right_px"], abs=1.0)


def test_a_rope_cut_by_the_border_of_a_rolled_camera_leans_like_the_others(plugins) -> None:
    """Its runs centre on the part in view, which narrows as the rope leaves the view (a line through them
    leaned 0.031 against the others' 0.050): it takes the others' lean, as the camera's roll tilts them alike."""
    mission = make_mission()
    frame, labels = render(mission, 0.15, camera_x_m=0.086, roll_rad=0.05)
    assert labels[0]["left_px"] < 0
    pipeline = pipeline_of(plugins, mission)
    pipeline.find_ropes(frame, None)
    slopes = [band.line.slope for band in frame_analysis(frame, settings_for(DefaultOptions(), pipeline.ropes)).bands]
    assert len(slopes) == len(labels) and max(slopes) - min(slopes) < 0.003


def test_the_wall_beside_a_band_smeared_across_is_its_darkest_margin_column() -> None:
    """A rope 12 cm away under a 7 px blur across: its edges ramp over the margin columns, so the wall is the
    darkest of them, and the rope glares 11 times out of it (the ramp's first two columns give 7.9)."""
    smeared = np.array([15, 23, 45, 79, 113, 144, 170, 196, 216, 222, 218, 212] + [210] * 18
                       + [213, 214, 215, 212, 200, 177, 147, 118, 90, 62, 36, 20], float)
    assert stands_out(smeared, GLARING)


@pytest.mark.parametrize("distance_m, roll_rad", [(0.2, 0.0), (0.3, 0.05)])
def test_four_ropes_found_left_to_right_where_the_labels_say(plugins, distance_m: float, roll_rad: float) -> None:
    mission = make_mission()
    frame, labels = render(mission, distance_m, camera_x_m=0.004, roll_rad=roll_rad)
    found = pipeline_of(plugins, mission).find_ropes(frame, None)
    assert len(found) == len(labels) == 4
    assert [d.center_x_px for d in found] == sorted(d.center_x_px for d in found)
    for detection, label in zip(found, labels):
        assert detection.center_x_px == pytest.approx(label["center_x_px"], abs=1.0)
        assert detection.left_px == pytest.approx(label["left_px"], abs=1.0)
        assert detection.right_px == pytest.approx(label["right_px"], abs=1.0)


def test_clipped_ropes_close_to_the_torch_are_found_one_cut_by_the_border_too(plugins) -> None:
    """At 11 cm a strong torch clips the steel and no strand shows: the ropes glare; the one the border cuts
    is completed from the depth the whole ones' widths give at the nominal diameter."""
    mission = make_mission(torch_power=1.4)
    frame, labels = render(mission, 0.11, camera_x_m=0.012)
    assert labels[0]["left_px"] < 0
    found = pipeline_of(plugins, mission).find_ropes(frame, None)
    assert len(found) == len(labels) == 4
    for detection, label in zip(found, labels):
        assert detection.center_x_px == pytest.approx(label["center_x_px"], abs=1.5)
        assert detection.position_class == label_position_class(label)


@pytest.mark.parametrize("distance_m, torch_power", [(0.12, 0.5), (0.2, 1.0), (0.3, 1.0), (0.4, 1.0)])
def test_distance_from_the_strands_within_half_a_centimetre(plugins, distance_m: float, torch_power: float) -> None:
    """(At 12 cm the default torch clips the camera and no strand shows: a dimmer torch, as a flight would set.)"""
    mission = make_mission(torch_power=torch_power)
    pipeline = pipeline_of(plugins, mission, unknown_spacing=True)
    frame, labels = render(mission, distance_m)
    found = pipeline.find_ropes(frame, None)
    for label in labels:
        distance_cm = pipeline.distance_cm(frame, matched(found, label), None)
        assert distance_cm == pytest.approx(label["distance_cm"], abs=0.5)


def test_distance_with_known_spacing_and_from_a_range_sensor(plugins) -> None:
    mission = make_mission()
    pipeline = pipeline_of(plugins, mission)
    frame, labels = render(mission, 0.25)
    found = pipeline.find_ropes(frame, None)
    for label in labels:
        assert pipeline.distance_cm(frame, matched(found, label), None) == pytest.approx(label["distance_cm"], abs=0.3)
    frame, labels = render(mission, 0.25)
    telemetry = Telemetry(0.0, True, True, 0, 0, 0, 0, 0, 0, 2.0, 1.0, 0.0, range_forward_m=0.25)
    found = pipeline.find_ropes(frame, telemetry)
    middle = matched(found, labels[1])
    bearing = math.atan((middle.center_x_px - CAMERA.cx_px) / CAMERA.fx_px)
    assert pipeline.distance_cm(frame, middle, telemetry) == pytest.approx(25.0 / math.cos(bearing), abs=0.3)  # fused with the width, mostly the sensor


@pytest.mark.parametrize("distance_m", [0.15, 0.25])
def test_diameter_within_three_percent(plugins, distance_m: float) -> None:
    mission = make_mission()
    pipeline = pipeline_of(plugins, mission)
    frame, labels = render(mission, distance_m)
    found = pipeline.find_ropes(frame, None)
    errors = [pipeline.diameter_mm(frame, matched(found, l), None) / l["diameter_mm"] - 1 for l in labels]
    assert float(np.median(np.abs(errors))) <= 0.03


def test_motion_blur_across_a_wide_rope_keeps_its_diameter_and_a_narrow_one_gives_none(plugins) -> None:
    """A blur across spreads each edge over its length. Beside a rope wide enough for it (16 mm at 20 cm, 18 px,
    blurred 5 px) the edges placed by area over the whole ramp stay where they were; on a narrow one (10 mm,
    11 px, blurred 7 px) the limbs' shading no longer shows inside the ramps, the edges read inward (up to 8 %
    thin here) and the rope gives no diameter. The smeared steel beside the ropes is no broken wire."""
    wide = make_mission(diameter_mm=16.0)
    frame, labels = render(wide, 0.2, blur_px=(5, 1))
    pipeline = pipeline_of(plugins, wide)
    found = pipeline.find_ropes(frame, None)
    errors = [pipeline.diameter_mm(frame, matched(found, l), None) / l["diameter_mm"] - 1 for l in labels]
    assert float(np.median(np.abs(errors))) <= 0.03
    narrow = make_mission()
    frame, labels = render(narrow, 0.2, blur_px=(7, 1))
    pipeline = pipeline_of(plugins, narrow)
    found = pipeline.find_ropes(frame, None)
    assert [pipeline.diameter_mm(frame, matched(found, l), None) for l in labels] == [None] * len(labels)
    assert not [d for l in labels for d in pipeline.defects(frame, matched(found, l), None) if d.kind == "broken_wire"]


def test_a_rope_cut_by_the_border_has_no_diameter_and_the_whole_ones_have_theirs(plugins) -> None:
    """Its strands range it, but the straightened crop repeats the border column past its cut edge: measured
    there it read 6.25 mm on a 10 mm rope, a false under-size call."""
    mission = make_mission()
    pipeline = pipeline_of(plugins, mission)
    frame, labels = render(mission, 0.2, camera_x_m=0.08)
    assert labels[0]["left_px"] < 0
    found = pipeline.find_ropes(frame, None)
    diameters = [pipeline.diameter_mm(frame, matched(found, label), None) for label in labels]
    assert diameters[0] is None
    assert all(d == pytest.approx(10.0, rel=0.03) for d in diameters[1:])


@pytest.mark.parametrize("camera_x_m, measured", [(0.12, False), (0.072, True)])
def test_a_rope_whose_edge_ramp_the_border_cuts_has_no_diameter(plugins, camera_x_m: float, measured: bool) -> None:
    """Its left edge under a pixel inside the view, the wall level came off the ramp and the 10 mm rope read
    8.6 mm, under the 9.4 mm line; with the edge 4 px inside, its ramp and the wall beyond it show and it is
    measured."""
    mission = make_mission()
    pipeline = pipeline_of(plugins, mission)
    frame, labels = render(mission, 0.2, camera_x_m=camera_x_m)
    assert 0 < labels[0]["left_px"] < 5
    diameter = pipeline.diameter_mm(frame, matched(pipeline.find_ropes(frame, None), labels[0]), None)
    if measured:
        assert diameter == pytest.approx(10.0, rel=0.03)
    else:
        assert diameter is None


def test_rust_on_the_measured_rows_gives_no_diameter_and_rust_above_them_leaves_it(plugins) -> None:
    """Rope 1 rusty along its length read 10.6 mm for 10 mm (a patch over one limb moves that edge): no
    diameter. Rope 2's rust is in view above the two lays around the middle row: still measured, and found."""
    defects = ({"rope": 1, "kind": "rust", "from_m": 0.0, "to_m": 12.0, "severity": 0.8},
               {"rope": 2, "kind": "rust", "from_m": CAMERA_Z_M + 0.09, "to_m": CAMERA_Z_M + 0.2, "severity": 0.8})
    mission = make_mission(defects=defects)
    pipeline = pipeline_of(plugins, mission)
    frame, labels = render(mission, 0.2)
    found = [matched(pipeline.find_ropes(frame, None), label) for label in labels]
    diameters = [pipeline.diameter_mm(frame, detection, None) for detection in found]
    assert diameters[1] is None
    assert [d.kind for d in pipeline.defects(frame, found[2], None)] == ["rust"]
    assert all(diameters[i] == pytest.approx(10.0, rel=0.03) for i in (0, 2, 3))


def test_a_rope_found_by_its_texture_alone_is_ranged_but_gives_no_diameter(plugins) -> None:
    """A greased rope in a dim torch, no brighter than the grey wall behind it, is placed where its texture rises:
    its diameter read 27 and 41 % wide (10 mm read 12.65 and 14.09), which the inspection would have signed."""
    mission = make_mission(torch_power=0.4)
    pipeline = pipeline_of(plugins, mission)
    plain = Scene.from_mission(mission)
    scene = replace(plain, look=ROPE_LOOKS["greased"], backdrop=Backdrop(albedo=0.45), shaft_depth_m=plain.rope_y_m + 0.1)
    frame, labels = render(mission, 0.2, scene=scene)
    bands = frame_analysis(frame, settings_for(DefaultOptions(), pipeline.ropes)).bands
    textured = [i for i, band in enumerate(bands) if band.polarity == TEXTURE_EDGED]
    assert textured
    found = pipeline.find_ropes(frame, None)
    for i in textured:
        detection = matched(found, min(labels, key=lambda label: abs(label["center_x_px"] - bands[i].center_px)))
        assert pipeline.distance_cm(frame, detection, None) is not None
        assert pipeline.diameter_mm(frame, detection, None) is None


def test_thin_section_reads_below_the_six_percent_limit_and_a_nominal_rope_does_not(plugins) -> None:
    mission = make_mission(defects=({"rope": 1, "kind": "undersize", "from_m": 1.8, "to_m": 2.2, "severity": 0.1},))
    pipeline = pipeline_of(plugins, mission)
    frame, labels = render(mission, 0.15)
    found = pipeline.find_ropes(frame, None)
    limit_mm = 10.0 * (1 - 0.06)
    thin, nominal = (pipeline.diameter_mm(frame, matched(found, labels[i]), None) for i in (1, 2))
    assert labels[1]["diameter_mm"] == pytest.approx(9.0)
    assert thin < limit_mm < nominal


@pytest.mark.parametrize("torch_power", [0.7, 1.4])
def test_rust_and_rouge_told_apart(plugins, torch_power: float) -> None:
    defects = ({"rope": 1, "kind": "rust", "from_m": 1.95, "to_m": 2.05, "severity": 0.7},
               {"rope": 2, "kind": "rouge", "from_m": 1.95, "to_m": 2.05, "severity": 0.7})
    mission = make_mission(defects=defects, torch_power=torch_power)
    pipeline = pipeline_of(plugins, mission)
    frame, labels = render(mission, 0.25)
    found = pipeline.find_ropes(frame, None)
    kinds = [{d.kind for d in pipeline.defects(frame, matched(found, l), None)} for l in labels]
    assert kinds == [set(), {"rust"}, {"rouge"}, set()]
    rust_box = next(d.box_px for d in pipeline.defects(frame, matched(found, labels[1]), None) if d.kind == "rust")
    label_box = labels[1]["defects"][0]["box_px"]
    assert abs(rust_box[1] - label_box[1]) <= 4 and abs(rust_box[1] + rust_box[3] - label_box[1] - label_box[3]) <= 4


def test_pixels_left_out_before_their_hue_could_not_have_counted_as_coloured() -> None:
    """The colour detector skips the hue of a rope with too few pixels that ``may_be_coloured``: that bound must
    hold for every pixel the colour conversion finds saturated enough, at the threshold too, or a patch is lost."""
    rng = np.random.default_rng(7)
    threshold = DefaultOptions().colour_sat_min
    chroma = rng.uniform(0.05, 1.0, (3, 20000)).astype(np.float32)
    chroma[:, :10000] = 1.0  # half of them grey but for a least channel right at the threshold
    chroma[rng.integers(0, 3, 10000), np.arange(10000)] = (1 - threshold + rng.uniform(-1e-6, 1e-6, 10000)).astype(np.float32)
    balanced = chroma / chroma.max(axis=0)
    _hue, saturation = hue_saturation(balanced)
    coloured = saturation >= threshold
    assert 1000 < coloured.sum() < 19000
    assert np.all(may_be_coloured(balanced, threshold)[coloured])


def test_broken_wire_found_at_its_height_and_none_on_a_clean_rope(plugins) -> None:
    mission = make_mission(defects=({"rope": 1, "kind": "broken_wire", "from_m": 1.99, "to_m": 2.01},))
    pipeline = pipeline_of(plugins, mission)
    frame, labels = render(mission, 0.2)
    found = pipeline.find_ropes(frame, None)
    wires = [d for d in pipeline.defects(frame, matched(found, labels[1]), None) if d.kind == "broken_wire"]
    [label_box] = [d["box_px"] for d in labels[1]["defects"]]
    assert wires
    for wire in wires:
        x, y, w, h = wire.box_px
        assert label_box[1] - 2 <= y and y + h <= label_box[1] + label_box[3] + 2
    for clean in (labels[0], labels[2], labels[3]):
        assert not [d for d in pipeline.defects(frame, matched(found, clean), None) if d.kind == "broken_wire"]


def test_on_a_1280x720_camera_rust_rouge_and_a_wire_are_found_where_they_were_placed(plugins) -> None:
    # 10 mm ropes 20 cm away are 43 px wide here: the detectors look at them reduced four times each way
    camera = CameraIntrinsics.from_fov(1280, 720, 73.5, 58.5)
    defects = ({"rope": 1, "kind": "rust", "from_m": 1.95, "to_m": 2.05, "severity": 0.7},
               {"rope": 2, "kind": "rouge", "from_m": 1.95, "to_m": 2.05, "severity": 0.7},
               {"rope": 0, "kind": "broken_wire", "from_m": 1.99, "to_m": 2.01})
    mission = make_mission(defects=defects)
    pipeline = pipeline_of(plugins, mission)
    frame, labels = render(mission, 0.2, camera=camera)
    found = pipeline.find_ropes(frame, None)
    assert min(d.width_px for d in found) >= 4 * DETECTOR_WIDTH_PX
    seen = [pipeline.defects(frame, matched(found, label), None) for label in labels]
    assert [{d.kind for d in rope} for rope in seen] == [{"broken_wire"}, {"rust"}, {"rouge"}, set()]
    for rope, label in zip(seen, labels):  # at its height: the box's rows within 8 px (2 reduced) of the placed one's
        for defect, placed in zip(rope, label["defects"]):
            _x, y, _w, h = defect.box_px
            _px, placed_y, _pw, placed_h = placed["box_px"]
            assert placed_y - 8 <= y and y + h <= placed_y + placed_h + 8, (defect, placed)


def band_of_a_12px_rope(edge_ramp_px: int):
    """The band recognition gives a vertical rope 12 px wide at columns 150 to 162, its edges ramped so."""
    from plugins.default.recognition import RopeBand
    from plugins.default.tracks import RopeLine

    line = RopeLine(centre_px=156.0, slope=0.0, middle_row_px=120.0, first_row=0, last_row=239, width_px=12.0, strips=8)
    return RopeBand(line, 150.0, 162.0, 156.0, texture=None, aligned=None, face_columns=np.array([], int),  # type: ignore[arg-type]
                    edge_ramp_px=edge_ramp_px)


@pytest.mark.parametrize("blur_px", [3, 5])
def test_a_wire_spread_by_blur_as_far_as_the_edges_is_a_stroke_not_a_blob(blur_px: int) -> None:
    """A wire end 2 px thick blurred 3 to 5 px covers as many px more each way as the rope's edge ramp
    (seen on randomised frames of a blurred 11 px rope, seed 7301 frame 116, whose wires were dropped as blobs)."""
    from plugins.default.wires import wire_defects

    gray = np.full((240, 320), 40.0, np.float32)
    gray[:, 150:162] = 150.0
    cv2.line(gray, (161, 104), (170, 100), 200.0, 2)
    gray = cv2.blur(gray, (blur_px, blur_px))
    wires = wire_defects(gray, 1, band_of_a_12px_rope(edge_ramp_px=blur_px + 1), (None, None), DefaultOptions())
    assert len(wires) == 1
    _x, y, _w, h = wires[0].box_px
    assert 95 <= y and y + h <= 109


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize(("wall", "rope", "wire", "noise_sigma"), [(120.0, 150.0, 200.0, 6.0), (200.0, 60.0, 230.0, 4.0)],
                         ids=["dull rope on a lit wall", "dark rope on a white wall"])
def test_the_noise_of_a_lit_wall_beside_a_rope_is_no_broken_wire_and_a_wire_there_is_one(
        seed: int, wall: float, rope: float, wire: float, noise_sigma: float) -> None:
    """Beside a rope barely brighter than a lit wall the wires' contrast threshold falls inside the wall's noise,
    and specks of it passed as wires (two thirds of the false wires on randomised frames); beside a rope darker
    than a white wall it is nothing, and half the wall passed, one blob along the rope with the wire inside it
    (seed 7301 frames 235 and 548). The wall alone gives no wire; a wire end on it is found at its height."""
    from plugins.default.wires import wire_defects

    rng = np.random.default_rng(seed)
    gray = np.full((240, 320), wall, np.float32)
    gray[:, 150:162] = rope
    wired = gray.copy()
    cv2.line(wired, (161, 104), (170, 100), wire, 1)
    noise = rng.normal(0.0, noise_sigma, gray.shape).astype(np.float32)
    band = band_of_a_12px_rope(edge_ramp_px=2)
    assert wire_defects(gray + noise, 1, band, (None, None), DefaultOptions()) == []
    [found] = wire_defects(wired + noise, 1, band, (None, None), DefaultOptions())
    assert 97 <= found.box_px[1] and found.box_px[1] + found.box_px[3] <= 107


def test_a_wire_thinner_than_a_block_keeps_its_brightness_where_colour_is_averaged() -> None:
    wall = np.full((8, 8), 10.0, np.float32)
    wall[5, :] = 200.0  # a stroke one row thick
    assert np.all(reduced(wall, 4, brightest=True)[1] == 200.0)
    assert np.allclose(reduced(wall, 4)[1], 10.0 + 190.0 / 4)
    assert reduced(wall, 3).shape == (2, 2) and reduced(wall, 1) is wall
    assert list(block_centres_px(3, 4)) == [1.5, 5.5, 9.5]


def climb(mission: Mission, frames: int, distance_m: float = 0.25, roll_deg: float | None = None) -> list[tuple[Frame, Telemetry, list[dict]]]:
    """Frames of a climb at 0.3 m/s and 18 fps past the mission's ropes, swaying a little (rolled ``roll_deg``
    throughout if given), with telemetry."""
    scene = Scene.from_mission(mission)
    sim = SimSettings.of(mission)
    rng = np.random.default_rng(5)
    out = []
    for seq in range(frames):
        t_s = seq / 18
        roll = math.radians(2.0) * math.sin(t_s) if roll_deg is None else math.radians(roll_deg)
        pose = Pose(0.02 * math.sin(0.7 * t_s), scene.rope_y_m - distance_m, CAMERA_Z_M + 0.3 * t_s, 0.0, roll_rad=roll)
        image = render_view(scene, pose, CAMERA, sim.lighting, rng, sim.camera_noise, sim.jpeg_quality)
        telemetry = Telemetry(t_s, True, True, roll, 0, 0, 0, 0, -0.3, pose.z_m, 1.0, 0.0)
        out.append((Frame(image, t_s, seq, CAMERA), telemetry, rope_truth_in_view(scene, pose, CAMERA)))
    return out


def test_in_flight_the_ropes_are_tracked_where_they_are_and_ranged(plugins) -> None:
    """Frames in sequence with telemetry: most are tracked (no search of the whole view), every rope is found
    at its labelled axis and ranged within a centimetre (half of one at the median), the first frames as the
    last."""
    mission = make_mission()
    pipeline = pipeline_of(plugins, mission)
    searched = []
    from plugins.default import recognition
    search = recognition.find_rope_bands

    def counting(*args, **kwargs):
        searched.append(args[0].seq)
        return search(*args, **kwargs)

    import plugins.default.analysis as analysis
    analysis.find_rope_bands = counting
    errors = []
    try:
        for frame, telemetry, labels in climb(mission, 40):
            found = pipeline.find_ropes(frame, telemetry)
            assert len(found) == len(labels) == 4
            for label in labels:
                detection = matched(found, label)
                assert detection.center_x_px == pytest.approx(label["center_x_px"], abs=1.0)
                errors.append(abs(pipeline.distance_cm(frame, detection, telemetry) - label["distance_cm"]))
    finally:
        analysis.find_rope_bands = search
    assert max(errors) < 1.0 and float(np.median(errors)) < 0.5
    assert 3 <= len(searched) <= 8  # one search of the whole view in eight frames


def test_a_flight_measures_the_lay_it_was_not_told_and_then_ranges_by_it(plugins) -> None:
    """Told only the nominal diameter and the spacing, the flight measures the strand pitch (65 mm / 8 strands
    = 8.125 mm) from the ropes it ranges by their spacing; the construction hook reports it."""
    mission = Mission.model_validate(make_mission().model_dump(exclude_unset=True) | {"mission": "untold lay"})
    pipeline = pipeline_of(plugins, mission)
    assert (pipeline.ropes.lay_length_mm, pipeline.ropes.strands) == (None, None)
    for frame, telemetry, labels in climb(mission, 60):
        found = pipeline.find_ropes(frame, telemetry)
        errors = [pipeline.distance_cm(frame, matched(found, label), telemetry) - label["distance_cm"] for label in labels]
    construction = pipeline.rope_construction()
    assert construction is not None and construction.measurements >= 50
    assert construction.strand_pitch_mm == pytest.approx(8.125, rel=0.02)
    assert construction.strand_pitch_sigma_mm < 0.1 and construction.lay_length_mm is None  # strands not told
    assert max(abs(e) for e in errors) < 1.0  # the last frame ranged by the measured pitch


@pytest.mark.parametrize("roll_deg", [0.0, 8.0])
def test_a_camera_rolled_into_a_gust_measures_the_same_pitch_as_a_level_one(plugins, roll_deg: float) -> None:
    """A drone leaning 8 degrees into a gust rolls its camera: the ropes lean across the rows, cross each row
    1/cos(8 deg) (1 %) farther apart than they hang, and their strands span cos(8 deg) fewer rows per period than
    along the rope. Ranged by their spacing square to their lean, and their period taken along them, the flight
    measures the strand pitch (65 mm / 8 strands = 8.125 mm) to 0.4 % rolled as level (it read 2.9 % short)."""
    mission = Mission.model_validate(make_mission().model_dump(exclude_unset=True) | {"mission": f"rolled {roll_deg}"})
    pipeline = pipeline_of(plugins, mission)
    for frame, telemetry, _labels in climb(mission, 60, roll_deg=roll_deg):
        pipeline.distance_cm(frame, pipeline.find_ropes(frame, telemetry)[0], telemetry)
    construction = pipeline.rope_construction()
    assert construction is not None and construction.measurements >= 50
    assert construction.strand_pitch_mm == pytest.approx(8.125, rel=0.004)


def test_a_second_flight_in_the_same_process_starts_without_the_first_ones_pitch(plugins) -> None:
    """A campaign worker flies one flight after another: the frames of the next flight (numbered from 0
    again) range from the prior, not from the pitch the last flight measured, so a seed replays exactly."""
    mission = Mission.model_validate(make_mission().model_dump(exclude_unset=True) | {"mission": "two flights"})

    def flown() -> tuple[list[float], int]:
        pipeline = pipeline_of(plugins, mission)
        distances = []
        for frame, telemetry, _labels in climb(mission, 30):  # frames of its own, as a camera gives
            distances += [pipeline.distance_cm(frame, d, telemetry) for d in pipeline.find_ropes(frame, telemetry)]
        construction = pipeline.rope_construction()
        return distances, construction.measurements if construction is not None else 0

    first, second = flown(), flown()
    assert second == first and first[1] > 0


def test_readings_carry_an_uncertainty_that_covers_their_error(plugins) -> None:
    mission = make_mission()
    pipeline = pipeline_of(plugins, mission)
    covered = []
    for distance_m in (0.15, 0.3):
        frame, labels = render(mission, distance_m)
        found = pipeline.find_ropes(frame, None)
        for label in labels:
            detection = matched(found, label)
            distance = pipeline.distance_reading(frame, detection, None)
            diameter = pipeline.diameter_reading(frame, detection, distance.value)
            assert 0 < distance.sigma < 0.1 * distance.value and 0 < diameter.sigma < 0.08 * diameter.value
            covered += [abs(distance.value - label["distance_cm"]) <= 2 * distance.sigma,
                        abs(diameter.value - label["diameter_mm"]) <= 2 * diameter.sigma]
    assert sum(covered) >= 0.85 * len(covered)


@pytest.mark.parametrize("distance_m", [0.5, 0.6, 0.7])
def test_a_far_thin_blurred_rope_says_how_little_its_range_is_worth(plugins, distance_m: float) -> None:
    """A lone 8.4 mm rope 0.5 to 0.7 m away, 3 to 4 px wide, blurred across by motion: its strand period is
    under 3 px (an alias of a finer one) and blur widens it, so its range is off by a fifth or more. The
    distance must say so (seed 43 of the randomised demo shaft claimed 3.5 % for 25 % short, and the pose
    took it for a fix)."""
    mission = make_mission(count=1, diameter_mm=8.4)
    pipeline = pipeline_of(plugins, mission)
    frame, labels = render(mission, distance_m, blur_px=(3, 1))
    (detection,) = pipeline.find_ropes(frame, None)
    distance = pipeline.distance_reading(frame, detection, None)
    error_cm = abs(distance.value - labels[0]["distance_cm"])
    assert distance.sigma >= 0.1 * distance.value and error_cm <= 3 * distance.sigma


def test_a_far_lone_rope_whose_strands_alias_claims_no_range_it_cannot_keep(plugins) -> None:
    """A lone 9.8 mm rope 0.6 to 0.85 m away, 3 to 4 px wide: its true strand period is under 3 px, and a weak
    peak at 1.5 to 2 times it ranged the rope a third short claiming 3 % (seed 127 of the randomised demo shaft
    took those ranges for fixes and flew into the wall). No reading the pose would trust may be that far off."""
    mission = Mission.model_validate({
        "mission": "far lone rope", "building": {"rope_length_m": 12}, "stages": [{"name": "takeoff"}],
        "ropes": {"count": 1, "nominal_diameter_mm": 9.79, "spacing_mm": 40.9, "lay_length_mm": 63.6, "strands": 8},
        "pipeline": {"recognition": "default", "distance": "default", "diameter": "default", "defects": ["default"]},
        "sim": {"lighting": {"torch_power": 0.72, "ambient": 0.02}, "camera_noise": 0.02, "jpeg_quality": 80},
    })
    pipeline = pipeline_of(plugins, mission)
    trusted_errors, readings = [], 0
    for distance_m in (0.6, 0.65, 0.7, 0.75, 0.8, 0.85):
        for camera_x_m in (-0.04, 0.0, 0.04):
            frame, labels = render(mission, distance_m, camera_x_m)
            found = pipeline.find_ropes(frame, None)
            if not found:
                continue
            distance = pipeline.distance_reading(frame, matched(found, labels[0]), None)
            readings += distance is not None
            if distance is not None and distance.sigma < 0.08 * distance.value:
                trusted_errors.append(abs(distance.value / labels[0]["distance_cm"] - 1))
    assert readings >= 12  # the rope is found and ranged, only not trusted where the range is an alias's
    assert all(error <= 0.15 for error in trusted_errors), sorted(trusted_errors)[-3:]


def test_a_long_row_is_ranged_by_its_spacing_when_the_strand_pitch_is_a_tenth_off(plugins) -> None:
    """Eight ropes 35 cm away, the strands not told (the pitch assumed for eight is known to 10 %): the strands
    range the row 10 % long, and the spacing must still count one spacing between neighbours, not eight for
    seven at the far end (which tilted the rope plane: the outer rope read 21 % long)."""
    mission = make_mission(count=8)
    pipeline = pipeline_of(plugins, mission)
    frame, labels = render(mission, 0.35)
    found = pipeline.find_ropes(frame, None)
    assert len(found) == len(labels) == 8
    for label in labels:
        distance = pipeline.distance_reading(frame, matched(found, label), None)
        assert distance.value == pytest.approx(label["distance_cm"], rel=0.03)


def test_one_rope_of_a_construction_nobody_told_gets_no_diameter_two_get_theirs(plugins) -> None:
    """Without the lay, a lone rope's width is all that ranges it (its diameter would read the nominal back);
    two ropes show the pitch against each other."""
    for count, has_diameter in ((1, False), (2, True)):
        mission = make_mission(count=count)
        pipeline = replace(pipeline_of(plugins, mission), ropes=RopeGeometry(nominal_diameter_mm=10.0))
        frame, labels = render(mission, 0.2)
        found = pipeline.find_ropes(frame, None)
        diameters = [pipeline.diameter_mm(frame, matched(found, label), None) for label in labels]
        assert all((d is not None) == has_diameter for d in diameters)
        if has_diameter:
            assert all(d == pytest.approx(10.0, rel=0.04) for d in diameters)


def test_the_envelope_of_trust_is_the_options_and_the_detections_say_their_sharpness(plugins) -> None:
    mission = make_mission(options={"trusted_distance_cm": [10, 45]})
    pipeline = pipeline_of(plugins, mission)
    assert pipeline.trust().distance_cm == (10.0, 45.0) and pipeline.trust().whole_rope
    sharp, _ = render(mission, 0.2)
    smeared, _ = render(mission, 0.2, blur_px=(7, 1))
    assert max(d.edge_blur_px for d in pipeline.find_ropes(sharp, None)) <= 3
    assert min(d.edge_blur_px for d in pipeline.find_ropes(smeared, None)) >= 5


def plain_bands_image(centres_px: list[float], width_px: float = 5.0, wall: float = 60.0, band: float = 130.0) -> np.ndarray:
    """Flat bands (brighter or darker than the wall) on a noisy wall: ropes too narrow or too blurred to show
    strands or a round limb."""
    columns = np.arange(CAMERA.width_px)
    profile = np.full(columns.shape, wall)
    stronger = np.maximum if band >= wall else np.minimum
    for centre_px in centres_px:
        profile = stronger(profile, wall + (band - wall) * np.clip(width_px / 2 + 0.5 - np.abs(columns - centre_px), 0, 1))
    noisy = profile[None, :] + np.random.default_rng(0).normal(0.0, 3.0, (CAMERA.height_px, CAMERA.width_px))
    return np.repeat(np.clip(noisy, 0, 255).astype(np.uint8)[:, :, None], 3, axis=2)


@pytest.mark.parametrize("stray_px", [178.0, 30.0], ids=["among the ropes", "beyond them"])
def test_a_row_of_plain_narrow_ropes_with_a_stray_band_is_still_a_row_of_ropes(plugins, stray_px: float) -> None:
    """Six plain 5 px bands 22 px apart are a row of ropes; a seventh band off their spacing (a cable between
    two of them, or an edge far to the left) kept the whole row from being one (none found), or was taken
    into it as a rope three spacings off (randomised sweep, seed 7301: 16 ropes in 4 frames were missed so)."""
    pipeline = pipeline_of(plugins, make_mission(count=6), unknown_spacing=True)
    ropes_px = [100.0 + 22.0 * i for i in range(6)]
    alone = pipeline.find_ropes(Frame(plain_bands_image(ropes_px), 0.0, 1, CAMERA), None)
    assert [d.center_x_px for d in alone] == pytest.approx(ropes_px, abs=1.0)
    found = pipeline.find_ropes(Frame(plain_bands_image(ropes_px + [stray_px]), 0.0, 1, CAMERA), None)
    assert [d.center_x_px for d in found] == pytest.approx(ropes_px, abs=1.0)


def test_a_row_of_dark_ropes_on_a_lit_wall_is_found_without_the_wall_between_them(plugins) -> None:
    """Six plain 8 px ropes darker than a lit wall, 15 px apart: the 7 px of wall between two of them is a
    bright band edge to edge with both, in a row of its own interleaved with the ropes'. It is as bright as the
    open wall beyond the row's ends, so it is the wall (randomised sweeps: 21 such false ropes in 4 frames of
    seeds 7301 and 99101); the ropes are found, and only they."""
    ropes_px = [120.0 + 15.0 * i for i in range(6)]
    image = plain_bands_image(ropes_px, width_px=8.0, wall=160.0, band=70.0)
    pipeline = pipeline_of(plugins, make_mission(count=6), unknown_spacing=True)
    found = pipeline.find_ropes(Frame(image, 0.0, 1, CAMERA), None)
    assert [d.center_x_px for d in found] == pytest.approx(ropes_px, abs=1.0)


@pytest.mark.parametrize("wide_band", [False, True], ids=["alone", "beside a wide band"])
def test_plain_narrow_ropes_in_a_view_rolled_7_degrees_are_found_with_no_roll_told(plugins, wide_band: bool) -> None:
    """A frame searched alone (no telemetry: ``ropescout eval``, a photograph) of four plain 4 px ropes leaning
    0.12 columns per row: a first look in the level view verifies none of them, so the view's lean is taken from
    the lines it proposed, and the ropes are found in the view sheared upright; so too beside a 34 px clipped
    band the level look does verify, whose line says nothing of the lean (a wide rope's line follows its strands'
    highlights). Before, the lean came only from narrow ropes already found (randomised sweep: recall 0.70 to
    0.76 at 4 to 6 degrees of roll, 0.82 to 0.91 below)."""
    rows = np.arange(CAMERA.height_px)[:, None] - CAMERA.height_px / 2
    columns = np.arange(CAMERA.width_px)[None, :]
    ropes_px = [60.0 + 25.0 * i for i in range(4)]
    image = np.full((CAMERA.height_px, CAMERA.width_px), 60.0)
    for centre_px in ropes_px:
        image = np.maximum(image, 60.0 + 40.0 * np.clip(2.5 - np.abs(columns - (centre_px + 0.12 * rows)), 0, 1))
    if wide_band:
        image = np.maximum(image, 60.0 + 195.0 * np.clip(17.5 - np.abs(columns - 250.0), 0, 1))
    image += np.random.default_rng(0).normal(0.0, 3.0, image.shape)
    frame = Frame(np.repeat(np.clip(image, 0, 255).astype(np.uint8)[:, :, None], 3, axis=2), 0.0, 1, CAMERA)
    found = pipeline_of(plugins, make_mission(count=4), unknown_spacing=True).find_ropes(frame, None)
    narrow = [d.center_x_px for d in found if d.right_px - d.left_px < 20]
    assert narrow == pytest.approx(ropes_px, abs=1.5)


@pytest.mark.parametrize("roll_deg", [7.0, -6.0])
def test_a_row_leaning_more_than_its_spacing_over_the_view_is_found_with_no_roll_told(plugins, roll_deg: float) -> None:
    """Six 10 mm ropes 45 mm apart, 55 cm from a 59.5 degree lens rolled 6 or 7 degrees, searched alone: each
    rope moves sideways by more than the spacing from the view's top to its bottom, so the level look's lines
    stepped from rope to rope, came out level, and no lean was looked for (none found, or two of six). The
    view's long edges say the lean (``proposals.edges_lean``): all six are found where they hang."""
    camera = CameraIntrinsics.from_fov(320, 240, 59.5, 46.0)
    mission = make_mission(count=6)
    frame, labels = render(mission, 0.55, roll_rad=math.radians(roll_deg), camera=camera)
    found = pipeline_of(plugins, mission, unknown_spacing=True).find_ropes(frame, None)
    assert len(labels) == 6
    assert [d.center_x_px for d in found] == pytest.approx([label["center_x_px"] for label in labels], abs=1.5)


def close_up_in_daylight(plugins, hfov_deg: float, diameter_mm: float) -> tuple[RopeDetection, dict]:
    """The one rope found, and its label, in a photograph-like close-up: a new rope 3 cm from a ``hfov_deg`` lens,
    lit by daylight in front of a dark wall, through a camera of gamma 2.3 (none found or several fail)."""
    camera = CameraIntrinsics.from_fov(320, 240, hfov_deg, hfov_deg * 0.75)
    mission = make_mission(count=1, diameter_mm=diameter_mm)
    scene = replace(Scene.from_mission(mission), look=ROPE_LOOKS["new"], backdrop=Backdrop(albedo=0.1))
    pose = Pose(0.0, scene.rope_y_m - 0.03, CAMERA_Z_M, 0.0)
    image = render_view(scene, pose, camera, Lighting(torch_power=0.01, ambient=0.3), np.random.default_rng(3), 0.0, None, None)
    image = CameraResponse(gamma=2.3, vignetting=0.4, noise=0.017).apply(image, np.random.default_rng(4))
    (label,) = rope_truth_in_view(scene, pose, camera)
    (found,) = pipeline_of(plugins, mission, unknown_spacing=True).find_ropes(Frame(image, 0.0, 1, camera), None)
    return found, label


TEST_DATA = Path(__file__).parent / "data"


def told_image(image: str) -> tuple[dict, Frame]:
    """A frame of ``tests/data`` seen by the camera ``close-ropes.json`` tells of it, and what else it tells."""
    told = json.loads((TEST_DATA / "close-ropes.json").read_text())[image]
    c = told["camera"]
    camera = CameraIntrinsics(c["width"], c["height"], c["fx"], c["fy"], c["cx"], c["cy"])
    return told, Frame(cv2.imread(str(TEST_DATA / image)), 0.0, 1, camera)


@pytest.mark.parametrize("image", ["close-dull-rope-a.jpg", "close-dull-rope-b.jpg"])
def test_a_close_dull_rope_whose_face_is_no_richer_than_the_wall_is_found_by_its_laid_strands(plugins, image: str) -> None:
    """Two frames of the randomised sweep (seed 7301, ``tests/data/close-ropes.json``): a dull rope 3 to 6 cm from
    the torch, 100 and 135 px wide, too wide for a bright band the search proposes, so found only as a textured
    band; its strands too long for the view to time and its face no five times richer in texture than the dark
    wall, it was no rope. Its face's strands slant coherently (``laid_strands``), as on the bright bands: it is
    found, whole."""
    told, frame = told_image(image)
    mission = make_mission(count=told["rope_count"], diameter_mm=told["nominal_diameter_mm"])
    (found,) = pipeline_of(plugins, mission, unknown_spacing=True).find_ropes(frame, None)
    assert (found.left_px, found.right_px) == pytest.approx((told["left_px"], told["right_px"]), abs=3.0)


def test_a_rope_rouged_all_over_is_balanced_on_the_other_ropes_grey_and_reads_rouge(plugins) -> None:
    """Three 7.4 mm ropes under a greenish cast, the right one rouged over most of the view (randomised sweep,
    seed 7301 frame 751, ``tests/data/rouged-ropes.jpg``, JPEG quality 92). With no grey of its own it was balanced
    on neutral grey and its rouge read at rust's hue; on the grey the frame's other ropes share it reads rouge,
    and the rusty middle rope stays rust."""
    camera = CameraIntrinsics(320, 240, 345.466, 345.466, 160.0, 120.0)
    frame = Frame(cv2.imread(str(TEST_DATA / "rouged-ropes.jpg")), 0.0, 1, camera)
    pipeline = Pipeline.from_mission(plugins, make_mission(count=3, diameter_mm=7.375))
    pipeline = replace(pipeline, ropes=RopeGeometry(nominal_diameter_mm=7.375, lay_length_mm=65.0, strands=8))
    found = pipeline.find_ropes(frame, None)
    assert [{d.kind for d in pipeline.defects(frame, rope, None)} & {"rust", "rouge"} for rope in found] == [set(), {"rust"}, {"rouge"}]


def told_frame(plugins, image: str) -> tuple[dict, Frame, Pipeline]:
    """A frame of ``tests/data`` with what ``close-ropes.json`` tells of it, and the pipeline told its construction."""
    told, frame = told_image(image)
    pipeline = replace(Pipeline.from_mission(plugins, make_mission(count=1, diameter_mm=told["nominal_diameter_mm"])),
                       ropes=RopeGeometry(nominal_diameter_mm=told["nominal_diameter_mm"], strands=told["strands"],
                                          lay_length_mm=told["lay_length_mm"]))
    return told, frame, pipeline


def test_a_rope_a_few_cm_away_filling_the_view_is_found_where_no_other_rope_is(plugins) -> None:
    """A 14.1 mm rope 3.8 cm from the camera, 165 px of the view's 320 (randomised sweep, seed 7301 frame 186,
    ``tests/data/close-ropes.json``): wider than any bright band the search proposes, its slanting crests made
    lines that led the view's lean astray, and nothing was found. As the view's widest bright band, stood upright
    by its long edges, whose face shows laid strands that shade it deeply, it is the one rope in view, its axis
    where it is."""
    told, frame, pipeline = told_frame(plugins, "rope-filling-the-view.jpg")
    (found,) = pipeline.find_ropes(frame, None)
    width_px = told["right_px"] - told["left_px"]
    assert found.center_x_px == pytest.approx((told["left_px"] + told["right_px"]) / 2, abs=width_px / 8)


def test_a_lit_panel_filling_the_view_is_no_close_rope(plugins) -> None:
    """A flat, clipped panel 60 px wide and a beam across it, no rope in view (randomised sweep, seed 31337 frame 774,
    ``tests/data/close-ropes.json``): the widest bright band of a view without ropes. Sheared by the lean of the lines
    proposed on the wall, its edges slanted like laid strands and it passed for a rope 3 cm away; stood upright by
    the view's long edges, as a close rope is, it shows no laid strands, and no rope is found."""
    _told, frame, pipeline = told_frame(plugins, "lit-panel-no-rope.jpg")
    assert pipeline.find_ropes(frame, None) == []


def test_six_narrow_ropes_a_textured_band_spans_are_six_ropes_not_its_highlights(plugins) -> None:
    """Six 12.4 mm ropes 31 cm away, 8 px wide and 10 px apart (the standard sweep of ``benchmarks/perception.py``,
    seed 52817 frame 987, ``tests/data/close-ropes.json``): each is found as a bright band with its strands, and
    together they are one textured band 112 px wide, of which each is less than a tenth, the share of a
    highlight on a rope's strands: all six were taken for highlights, and the textured band for one rope. They hang
    in a row, their strands range them where their widths do, and the wall shows between them: six ropes."""
    told, frame, pipeline = told_frame(plugins, "row-in-one-textured-band.jpg")
    found = [rope.center_x_px for rope in pipeline.find_ropes(frame, None)]
    assert found == pytest.approx(told["centres_px"], abs=1.5)


def test_a_row_the_level_look_misses_is_found_in_the_view_stood_upright_by_its_edges(plugins) -> None:
    """Six 17 mm ropes 37 cm away, 8 px wide, in a view rolled by 7.8 degrees (randomised sweep, seed 7301 frame 752,
    ``tests/data/close-ropes.json``). The level look verifies no narrow rope to take a lean from, and the lines it
    proposed lean by two thirds of the roll: three of the ropes were found, and two bands that were none. Stood
    upright by the view's long edges, whose lean is the roll's, all six are found where they are."""
    told, frame, pipeline = told_frame(plugins, "leaning-row-of-six.png")
    found = [rope.center_x_px for rope in pipeline.find_ropes(frame, None)]
    assert found == pytest.approx(told["centres_px"], abs=1.5)


def test_the_wall_showing_between_ropes_of_a_tight_row_is_no_row_of_ropes(plugins) -> None:
    """Six 19.5 mm ropes 16.5 px apart on a lit grey wall (randomised sweep, seed 7301 frame 381,
    ``tests/data/close-ropes.json``): the wall between them shows as bright plain bands in a row, the ropes as
    dark-edged textured bands between them, and the slivers were taken for the row (five ropes where none is, one
    found of six). The columns between the slivers are fourteen times as textured as the slivers and the open wall:
    they are the ropes, and the six are found where they are."""
    told, frame, pipeline = told_frame(plugins, "wall-slivers-between-ropes.jpg")
    found = [rope.center_x_px for rope in pipeline.find_ropes(frame, None)]
    assert found == pytest.approx(told["centres_px"], abs=1.5)


def test_a_line_whose_one_edge_is_a_neighbours_is_no_rope_cut_off(plugins) -> None:
    """Four 19 mm ropes 80 cm away, 9 px wide, torch-lit on a grey wall (randomised sweep, seed 7301 frame 510,
    ``tests/data/close-ropes.json``): a bright line on the last rope's crest took that rope's right edge, right of the
    line's axis, for its own left edge, and found no right edge on the open wall; taken for a rope cut off there, it
    was completed to a 67 px rope 11 cm away on the blank wall. An edge past its line's axis is another band's: four
    ropes."""
    told, frame, pipeline = told_frame(plugins, "crest-line-beside-a-rope.jpg")
    found = [rope.center_x_px for rope in pipeline.find_ropes(frame, None)]
    assert found == pytest.approx(told["centres_px"], abs=2.5)


@pytest.mark.parametrize("image", ["close-rope-crests.jpg", "close-rope-crests-hd.jpg"])
def test_the_crests_of_a_close_rope_in_a_row_are_no_row_of_ropes(plugins, image: str) -> None:
    """A 19 mm rope 3 cm away, 146 px of 320 (randomised sweep, seed 31337 frame 35), and a 7 mm rope 3 cm away, 173
    px of 1280 (seed 52817 at 1280x720, frame 5; ``tests/data/close-ropes.json``): their crests are bright bands in a
    row. Between the first one's lies its face, ten and more times as bright as the wall beyond it; the second one's
    are narrower than their strands' scale makes a rope (``STRANDS_FIT``). One rope each, whole."""
    told, frame, pipeline = told_frame(plugins, image)
    centre_px = (told["left_px"] + told["right_px"]) / 2
    along = [rope for rope in pipeline.find_ropes(frame, None) if told["left_px"] <= rope.center_x_px <= told["right_px"]]
    assert [rope.center_x_px for rope in along] == [pytest.approx(centre_px, abs=10.0)]


def smooth_backdrop_with_flare(seed: int) -> np.ndarray:
    """A brown backdrop, a quarter brighter over a broad leaning patch, a faint arc of lens flare across it, sensor
    noise: as the backdrops of real photographs of rope look, magnified, where no rope is."""
    rows, columns = np.mgrid[0:240, 0:320].astype(np.float32)
    level = 72 * (1 + 0.25 * np.exp(-((columns - 90 + 0.3 * (rows - 120)) / 70) ** 2))
    level += 14 * np.exp(-((np.hypot(columns - 400, rows - 420) - 400) / 6) ** 2)
    level += np.random.default_rng(seed).normal(0, 2.0, level.shape)
    return np.clip(np.stack([0.55 * level, 0.75 * level, level], axis=-1), 0, 255).astype(np.uint8)


def test_a_brighter_patch_of_a_smooth_backdrop_is_no_close_rope(plugins) -> None:
    """A patch of backdrop a quarter brighter than the rest, with a flare's arc slanting across it like laid strands,
    is the widest bright band of a view without a rope; a rope a few cm away stands far further out of its wall
    (``proposals.CLOSE_CONTRAST``). Crops of the real photographs' backdrops had a rope in 55 of 234 so."""
    camera = CameraIntrinsics.from_fov(320, 240, 93.0, 80.0)
    pipeline = pipeline_of(plugins, make_mission(count=1, diameter_mm=10.0), unknown_spacing=True)
    assert pipeline.find_ropes(Frame(smooth_backdrop_with_flare(seed=0), 0.0, 1, camera), None) == []


def test_a_close_rope_is_ranged_by_its_own_width_not_by_the_stripes_of_a_rail_beside_it(plugins) -> None:
    """A greased 18.5 mm rope 7.2 cm away, 84 px wide, its strands too long to time, beside a striped rail that
    ranges 55 cm by its stripes (randomised sweep, seed 7301 frame 32, ``tests/data/close-ropes.json``). The rope
    took the rail's plane and read 61 cm; a plane that makes a precisely measured rope half again as wide as its
    nominal, or a third as narrow, is not the rope's, and its width ranges it."""
    told, frame, pipeline = told_frame(plugins, "close-rope-beside-rail.jpg")
    rope = matched(pipeline.find_ropes(frame, None), {"center_x_px": (told["left_px"] + told["right_px"]) / 2})
    assert pipeline.distance_reading(frame, rope, None).value == pytest.approx(told["distance_cm"], rel=0.2)


def test_a_row_of_ropes_rouged_all_over_is_found_darker_than_the_grey_wall_in_its_darkest_channel(plugins, monkeypatch) -> None:
    """Five red-brown 17.8 mm ropes 57 to 68 cm away, 7 px wide, on a lit grey wall (randomised sweep, seed 7301
    frame 597, ``tests/data/close-ropes.json``): in the brightest channel, red, they are as bright as the wall and
    none or one of five was found; in the darkest they are a row of dark bands, and all five are, and tracked
    from frame to frame in flight there, without a search of the whole view."""
    told, frame, pipeline = told_frame(plugins, "rouged-row-on-grey.jpg")
    found = [rope.center_x_px for rope in pipeline.find_ropes(frame, None)]
    assert found == pytest.approx(told["centres_px"], abs=1.5)
    import plugins.default.analysis as analysis
    searches = []
    search = analysis.find_rope_bands
    monkeypatch.setattr(analysis, "find_rope_bands", lambda *args, **kwargs: searches.append(1) or search(*args, **kwargs))
    for seq in range(6):
        in_flight = Frame(frame.image, seq / 18, seq, frame.intrinsics)
        telemetry = Telemetry(seq / 18, True, True, 0.0, 0, 0, 0, 0, 0.0, CAMERA_Z_M, 1.0, 0.0)
        tracked = [rope.center_x_px for rope in pipeline.find_ropes(in_flight, telemetry)]
        assert tracked == pytest.approx(told["centres_px"], abs=1.5)
    assert len(searches) == 1


def test_a_torch_lit_rouged_rope_is_its_dark_band_not_the_glint_along_its_crown(plugins) -> None:
    """Five rouged 18.6 mm ropes 80 cm away, 9 px wide, torch-lit on a grey wall (randomised sweep, seed 7301 frame
    570, ``tests/data/close-ropes.json``): a faint glint along two of their crowns, 5 px wide, made bright bands
    whose weak texture timed strands a third too short, and they read 1.3 m away. Their dark bands show the strands
    many times more clearly: they are the ropes, whole and ranged."""
    told, frame, pipeline = told_frame(plugins, "rouged-row-torch-lit.png")
    found = pipeline.find_ropes(frame, None)
    assert [(rope.center_x_px - rope.width_px / 2, rope.center_x_px + rope.width_px / 2) for rope in found] == [
        pytest.approx(edges, abs=1.0) for edges in told["edges_px"]]
    distances = [pipeline.distance_cm(frame, rope, None) for rope in found]
    assert distances == pytest.approx(told["distances_cm"], rel=0.05)


def test_the_wall_between_dark_ropes_is_no_rope_of_its_own(plugins) -> None:
    """Four rouged 9 mm ropes 38 cm away, 8 px wide, leaning, darker than a lit pink wall (randomised sweep, seed
    7301 frame 80, ``tests/data/close-ropes.json``): the three gaps of wall between them, bright between dark and
    45 px wide, passed for ropes and the ropes went unseen. A bright band that meets dark ones edge to edge and is
    as bright as the open wall beyond them is that wall: the four ropes are found, and nothing else."""
    told, frame, pipeline = told_frame(plugins, "dark-ropes-lit-wall.jpg")
    found = [rope.center_x_px for rope in pipeline.find_ropes(frame, None)]
    assert found == pytest.approx(told["centres_px"], abs=1.5)


def test_far_ropes_seen_by_their_crowns_are_ranged_by_their_strands_not_by_the_harmonic(plugins) -> None:
    """Three shiny 15.6 mm ropes 80 cm away at 1280x720, 25 px wide, their bands 17 px (the crowns; randomised
    sweep, seed 52817 frame 191, cropped: ``tests/data/close-ropes.json``). The strand periods a 17 px band allows
    stop short of theirs, and the search found the strands' second harmonic: 1.6 m. The stronger fundamental just
    past the range is the strands', and ranges them within 2 %."""
    told, frame, pipeline = told_frame(plugins, "far-ropes-hd-crop.jpg")
    found = pipeline.find_ropes(frame, None)
    assert [rope.center_x_px for rope in found] == pytest.approx(told["centres_px"], abs=2.0)
    assert [pipeline.distance_cm(frame, rope, None) for rope in found] == pytest.approx(told["distances_cm"], rel=0.02)


@pytest.mark.parametrize("second_harmonic, expected_px", [(0.6, 20.0), (0.0, 12.0)])
def test_the_strand_period_past_the_range_is_taken_only_when_the_range_holds_its_second_harmonic(
        second_harmonic: float, expected_px: float) -> None:
    """Crests of a 20 px period with a second harmonic at 10 px, and a weaker 12 px texture besides, searched in
    8 to 16 px with a reach of 1.5: the 20 px fundamental, whose harmonic is the range's peak, is the period; a
    stronger period past the range whose harmonic is not the range's peak (a wall's beam) is not."""
    from plugins.default.strands import strand_texture
    rows = np.arange(240, dtype=np.float32)[:, None]
    crests = np.sin(2 * np.pi * rows / 20) + second_harmonic * np.sin(4 * np.pi * rows / 20) + 0.3 * np.sin(2 * np.pi * rows / 12 + 1.0)
    face = (120 + 20 * crests * np.ones((1, 6))).astype(np.float32)
    assert strand_texture(face, (8.0, 16.0), 1.5).period_px == pytest.approx(expected_px, rel=0.03)
    assert strand_texture(face, (8.0, 16.0)).period_px == pytest.approx(10.0 if second_harmonic else 12.0, rel=0.03)


def test_a_glossy_rope_3_cm_from_a_narrow_lens_is_found_by_its_slanting_strands(plugins) -> None:
    """A close-up as a photograph takes it: a 7.4 mm rope 3 cm from a 40 degree lens, 110 px wide, lit by daylight
    (flat across: not round), its strand period longer than half the view (too long to time), a gamma of 2.3. Its
    face's texture slants coherently, as a laid rope's does, and it is found whole; before, no test passed it."""
    found, label = close_up_in_daylight(plugins, 40.0, 7.4)
    assert (found.left_px, found.right_px) == pytest.approx((label["left_px"], label["right_px"]), abs=2.0)


def test_a_close_ropes_dark_strand_valleys_are_not_ropes_of_their_own(plugins) -> None:
    """A 10 mm rope 3 cm from a 60 degree lens in daylight, 94 px wide: two of its dark strand valleys were taken
    for dark ropes with one edge each (their crops, inside the rope's bright face, found no wall to rise from on
    one side) and completed from the nominal width into two 100 px ropes either side of it, the rope itself
    giving way. A dark band's side may lack an edge only where the border cuts it off; the rope is found whole."""
    found, label = close_up_in_daylight(plugins, 60.0, 10.0)
    assert (found.left_px, found.right_px) == pytest.approx((label["left_px"], label["right_px"]), abs=2.0)


def test_wires_beside_a_narrow_band_whose_edges_lie_off_its_chained_axis_are_looked_for_not_a_crash() -> None:
    """A rope 8 px wide whose edges were found 13 px from the axis its strips chained to, its neighbour close by
    (seen on a randomised frame, seed 52817 frame 492): its crest is the column nearest its centre, not an
    empty selection."""
    from plugins.default.recognition import RopeBand
    from plugins.default.tracks import RopeLine
    from plugins.default.wires import wire_defects

    gray = np.full((240, 320), 40.0, np.float32)
    gray[:, 34:43] = 160.0
    line = RopeLine(centre_px=25.0, slope=0.0, middle_row_px=120.0, first_row=0, last_row=239, width_px=8.0, strips=8)
    band = RopeBand(line, 34.0, 42.0, 38.0, texture=None, aligned=None, face_columns=np.array([], int))  # type: ignore[arg-type]
    assert wire_defects(gray, 492, band, (None, 54.4), DefaultOptions()) == []


def test_one_rope_found_twice_is_one_band_and_neighbours_stay_two() -> None:
    """A wide rope whose highlight and edges both gave a band (seen on randomised tuning frames, a 75 px rope as
    bands 67, 68 and 74 px wide a few px apart) is reported once, as its widest band; ropes side by side, and a
    highlight far narrower than its rope, are left to the earlier checks."""
    from plugins.default.recognition import RopeBand, _distinct
    from plugins.default.tracks import RopeLine

    def band(left_px: float, right_px: float) -> RopeBand:
        centre = (left_px + right_px) / 2
        line = RopeLine(centre, 0.0, 120.0, 0, 239, right_px - left_px, 8)
        return RopeBand(line, left_px, right_px, centre, texture=None, aligned=None, face_columns=np.array([], int))  # type: ignore[arg-type]

    found_thrice = [band(193, 260), band(202, 270), band(205, 279)]
    assert [(b.left_px, b.right_px) for b in _distinct(found_thrice)] == [(205, 279)]
    side_by_side = [band(20, 60), band(75, 115), band(130, 170)]
    assert len(_distinct(side_by_side)) == 3
    highlight_on_rope = [band(70, 131), band(98, 113)]
    assert len(_distinct(highlight_on_rope)) == 2
