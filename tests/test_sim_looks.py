"""The renderer's looks for the randomised dataset: strand outlines, rope surfaces, backdrops, the camera's
response. Flights keep the default look; these make frames that do not look like one renderer's."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from mission.load.mission_file import Mission
from mission.sim.settings import Lighting
from mission.sim.camera_response import CameraResponse
from mission.sim.looks import Looks, draw_look
from mission.sim.render import Pose, render_view, rope_truth_in_view
from mission.sim.scene import ROPE_LOOKS, Backdrop, Scene
from mission.types import CameraIntrinsics

CAMERA = CameraIntrinsics.from_fov(320, 240, 60.0, 46.8)


def one_rope(strands: int = 6, diameter_mm: float = 20.0, lay_mm: float = 120.0) -> Scene:
    mission = Mission.model_validate({"mission": "looks", "building": {"rope_length_m": 12}, "stages": [{"name": "takeoff"}],
                                      "ropes": {"count": 1, "nominal_diameter_mm": diameter_mm, "spacing_mm": 60,
                                                "lay_length_mm": lay_mm, "strands": strands}})
    return Scene.from_mission(mission)


def row_edges_px(image: np.ndarray, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """Per row, the first and last column brighter than ``threshold`` (the rope against a black wall)."""
    bright = image.max(axis=2) > threshold
    columns = np.arange(bright.shape[1])
    return np.where(bright, columns, 10**6).min(axis=1).astype(float), np.where(bright, columns, -1).max(axis=1).astype(float)


@pytest.mark.parametrize("strands", [6, 9])
def test_a_scalloped_rope_reaches_its_envelope_only_where_a_strand_is_at_the_limb(strands: int) -> None:
    """Two strands either side of the limb fall short of the envelope by R_p (1 - cos(pi / n)): each edge
    wanders by that much down the rope, reaching the label's envelope (its crest diameter) where a strand is
    at the limb; the plain cylinder's edges stay on the envelope."""
    scene = replace(one_rope(strands), backdrop=Backdrop(albedo=0.0))
    pose = Pose(0.0, scene.rope_y_m - 0.2, 2.0, 0.0)
    lighting = Lighting(torch_power=0.5, ambient=0.0)
    camera = CameraIntrinsics.from_fov(320, 240, 20.0, 15.1)  # a narrow lens: the rope is 90 px wide
    [label] = rope_truth_in_view(scene, pose, camera)
    envelope_px = label["right_px"] - label["left_px"]
    plain = row_edges_px(render_view(replace(scene, scalloped=False), pose, camera, lighting), 8)
    scalloped = row_edges_px(render_view(scene, pose, camera, lighting), 8)
    sin_half = math.sin(math.pi / strands)
    dip_px = envelope_px / 2 * (1 - sin_half / (1 + sin_half)) * (1 - math.cos(math.pi / strands))
    rows = slice(20, 220)
    assert max(np.ptp(plain[0][rows]), np.ptp(plain[1][rows])) <= 1
    assert plain[0][rows].min() == pytest.approx(label["left_px"], abs=1) and plain[1][rows].max() == pytest.approx(label["right_px"], abs=1)
    assert scalloped[0][rows].min() == pytest.approx(label["left_px"], abs=1) and scalloped[1][rows].max() == pytest.approx(label["right_px"], abs=1)
    assert np.ptp(scalloped[0][rows]) == pytest.approx(dip_px, abs=1) and np.ptp(scalloped[1][rows]) == pytest.approx(dip_px, abs=1)
    assert label["diameter_mm"] == 20.0  # the label is the envelope over the crests either way


def test_a_greased_rope_in_daylight_is_darker_than_a_grey_wall_and_a_new_one_brighter() -> None:
    """What recognition cannot assume: a rope brighter than the wall behind it."""
    base = one_rope()
    pose = Pose(0.0, base.rope_y_m - 0.3, 2.0, 0.0)
    daylight = Lighting(torch_power=0.05, ambient=0.5)
    levels = {}
    for surface in ("greased", "new"):
        scene = replace(base, look=ROPE_LOOKS[surface], backdrop=Backdrop(albedo=0.6), shaft_depth_m=base.rope_y_m + 0.1)
        gray = render_view(scene, pose, CAMERA, daylight).max(axis=2).astype(float)
        [label] = rope_truth_in_view(scene, pose, CAMERA)
        rope = gray[:, int(label["center_x_px"]) - 3 : int(label["center_x_px"]) + 4].mean()
        levels[surface] = rope / gray[:, :40].mean()
    assert levels["greased"] < 0.6 < 1.2 < levels["new"]


def test_a_cluttered_backdrop_has_structure_a_plain_one_does_not() -> None:
    base = replace(one_rope(), rope_x_m=(), strand_phase_rad=(), defects=())
    pose = Pose(0.0, base.rope_y_m - 0.3, 2.0, 0.0)
    lighting = Lighting(torch_power=0.05, ambient=0.4)
    plain = render_view(replace(base, backdrop=Backdrop(albedo=0.4)), pose, CAMERA, lighting).astype(float)
    cluttered = render_view(replace(base, backdrop=Backdrop(albedo=0.4, clutter_seed=3)), pose, CAMERA, lighting).astype(float)
    assert plain[:, :, 1].std() < 1 < 5 < cluttered[:, :, 1].std()


def test_the_camera_response_darkens_corners_tints_channels_lifts_shadows_and_blurs() -> None:
    grey = np.full((240, 320, 3), 100, np.uint8)
    rng = np.random.default_rng(0)
    vignetted = CameraResponse(vignetting=0.4).apply(grey, rng).astype(float)
    assert vignetted[120, 160, 1] == pytest.approx(100, abs=1) and vignetted[0, 0, 1] == pytest.approx(60, abs=2)
    tinted = CameraResponse(white_balance_bgr=(0.9, 1.0, 1.1)).apply(grey, rng).astype(float)
    assert tuple(tinted[120, 160]) == pytest.approx((90, 100, 110), abs=1)
    lifted = CameraResponse(gamma=2.2).apply(grey, rng).astype(float)
    assert lifted[120, 160, 0] == pytest.approx(255 * (100 / 255) ** (1 / 2.2), abs=1)
    edge = np.zeros((240, 320, 3), np.uint8)
    edge[:, 160:] = 200
    blurred = CameraResponse(defocus_px=1.5).apply(edge, rng).astype(float)
    assert 0 < blurred[120, 159, 0] < 100 < blurred[120, 160, 0] < 200
    noisy = CameraResponse(noise=0.03, jpeg_quality=50).apply(grey, rng).astype(float)
    assert 1.5 < noisy[:, :, 1].std() < 8


def test_auto_exposure_keeps_a_close_torch_lit_rope_from_clipping_whole() -> None:
    """A rope 6 cm from a torch at full power is 800 times as bright as the sweep's mid level: the look's
    exposure scales the light so its crests sit about the target, and the strands still show."""
    scene = one_rope(8, 12.0, 80.0)
    pose = Pose(0.0, scene.rope_y_m - 0.06, 2.0, 0.0)
    looks = Looks(lights=("torch",), torch_power=(2.0, 2.0), exposure_levels=(200.0, 200.0))
    look = draw_look(looks, Lighting(), 320, 240, np.random.default_rng(1))
    exposed = look.exposed(0.06, 0.06 + look.wall_behind_m)
    scene = replace(scene, look=look.rope_look)
    gray = render_view(scene, pose, look.intrinsics, exposed.lighting).max(axis=2)
    [label] = rope_truth_in_view(scene, pose, look.intrinsics)
    face = gray[:, int(label["center_x_px"]) - 5 : int(label["center_x_px"]) + 6]
    assert (face >= 255).mean() < 0.3 and np.ptp(face.mean(axis=1)) > 20
