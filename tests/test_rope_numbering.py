"""Rope numbers from the shaft (issue 10): the mission's count and spacing and the pose estimate, on rendered
frames with some ropes out of view, as after a long blackout."""

from __future__ import annotations

import numpy as np
import pytest

from mission.flight.perception import GroupPrior, RopeIndexer
from mission.host.manager import load_plugins
from mission.host.pipeline import Pipeline
from mission.load.mission_file import Mission
from mission.sim.render import Pose, render_view
from mission.sim.scene import Scene
from mission.sim.settings import Lighting
from mission.types import CameraIntrinsics, Frame, RopeDetection

SPACING_M = 0.07


@pytest.fixture(scope="module")
def world():
    mission = Mission.model_validate({
        "mission": "numbering", "building": {"rope_length_m": 10},
        "ropes": {"count": 4, "nominal_diameter_mm": 10, "spacing_mm": 1000 * SPACING_M},
        "stages": [{"name": "takeoff"}], "sim": {"seed": 3},
    })
    camera = mission.drone.camera
    intrinsics = CameraIntrinsics.from_fov(camera.width_px, camera.height_px, camera.hfov_deg, camera.vfov_deg)
    return mission, Scene.from_mission(mission), intrinsics, Pipeline.from_mission(load_plugins(), mission)


def frame_at(world, lateral_m: float, standoff_m: float = 0.25) -> Frame:
    """The view from ``lateral_m`` right of the group's centre, ``standoff_m`` in front of it."""
    _mission, scene, intrinsics, _pipeline = world
    image = render_view(scene, Pose(lateral_m, scene.rope_y_m - standoff_m, 3.0, 0.0), intrinsics, Lighting(),
                        np.random.default_rng(1), 0.02, jpeg_quality=80)
    return Frame(image=image, time_s=0.0, seq=0, intrinsics=intrinsics)


def numbers(world, frame: Frame, prior: GroupPrior | None) -> list[int | None]:
    mission, _scene, _intrinsics, pipeline = world
    ropes = mission.ropes
    indexer = RopeIndexer(ropes.count, ropes.spacing_mm / 1000, ropes.nominal_diameter_mm / 1000)
    return [d.index for d in indexer.assign(pipeline.find_ropes(frame, None), frame, prior)]


@pytest.mark.parametrize("lateral_m, expected", [(0.11, [1, 2, 3]), (-0.11, [0, 1, 2]), (0.16, [2, 3]), (-0.16, [0, 1])])
def test_a_partial_view_is_numbered_from_the_groups_edge_even_with_a_stale_prior(world, lateral_m, expected):
    """After a long blind spell the pose believes the drone is still centred (and knows it may be wrong by
    20 cm): the empty wall beyond the group's edge, in view, tells which ropes these are. The old indexer,
    numbering from the stale prediction, called [1, 2, 3] [None, 0, 1] and [0, 1] [2, 3]."""
    frame = frame_at(world, lateral_m)
    stale = GroupPrior(lateral_m=0.0, distance_m=0.25, sigma_m=0.2)
    assert numbers(world, frame, stale) == expected


@pytest.mark.parametrize("lateral_m", [0.11, -0.11, 0.0])
def test_a_sure_prior_numbers_as_the_pose_says(world, lateral_m):
    frame = frame_at(world, lateral_m)
    sure = GroupPrior(lateral_m=-lateral_m, distance_m=0.25, sigma_m=0.01)
    found = numbers(world, frame, sure)
    assert found and all(index is not None for index in found) and found == sorted(found)
    for index in found:  # every numbered rope is in view where that rope hangs
        assert abs((index - 1.5) * SPACING_M - lateral_m) < 0.2


def test_all_ropes_in_view_are_numbered_by_their_order_without_any_prior(world):
    assert numbers(world, frame_at(world, 0.0, standoff_m=0.35), None) == [0, 1, 2, 3]


def test_a_partial_view_without_any_prior_is_numbered_from_the_edge_in_view(world):
    """Before any sighting the empty wall beside the group is the only evidence, and enough."""
    assert numbers(world, frame_at(world, 0.11), None) == [1, 2, 3]


def test_a_sure_prior_that_slipped_whole_spacings_gives_way_to_the_groups_edge_in_view(world):
    """The pose is corrected by the numbered ropes, so once gusts carried the drone past half a spacing the two
    confirm each other, the sigma stays at a centimetre and the drone is steered along the group: in a
    randomised gusts-30m flight (seed 4: eight ropes, 0.65 m/s^2) it drifted 0.5 m right past the last rope and
    into the wall. The pose here is two spacings off and sure of itself; the empty wall right of rope 3 wins."""
    frame = frame_at(world, 0.16)
    slipped = GroupPrior(lateral_m=-(0.16 - 2 * SPACING_M), distance_m=0.25, sigma_m=0.01)
    assert numbers(world, frame, slipped) == [2, 3]


def detections_of_a_row(count: int, spacing_m: float, distance_m: float, drone_right_m: float,
                        camera: CameraIntrinsics) -> tuple[list[RopeDetection], list[int]]:
    """The ropes of a row of ``count`` in view from ``drone_right_m`` right of its centre, and their numbers."""
    found, truth = [], []
    for index in range(count):
        x_px = camera.cx_px + camera.fx_px * ((index - (count - 1) / 2) * spacing_m - drone_right_m) / distance_m
        if 4 <= x_px <= camera.width_px - 5:
            found.append(RopeDetection(x_px, x_px - 5, x_px + 5, 0.9, (int(x_px) - 5, 0, 10, 240)))
            truth.append(index)
    return found, truth


@pytest.mark.parametrize("range_error", [0.8, 1.0, 1.2, 1.4])
def test_ropes_in_view_are_numbered_at_the_distance_their_gaps_give_not_only_the_poses(range_error):
    """A randomised campaign flight (eight 12.85 mm ropes 62.5 mm apart, 0.65 m/s^2 gusts): the pose's range
    was 10-20 % off, the row of seven ropes in view was numbered 0, 1, 2, 4, 5, 6, 7 and 1..7 by turns, and the
    rouge and rust were reported on their neighbours (1 of 3 placed defects found, 6 false findings)."""
    camera = CameraIntrinsics(320, 240, 214.27, 214.27, 160.0, 120.0)
    indexer = RopeIndexer(8, 0.0625, 0.01285)
    for drone_right_m in (-0.03, 0.0, 0.03):
        found, truth = detections_of_a_row(8, 0.0625, 0.28, drone_right_m, camera)
        prior = GroupPrior(lateral_m=-drone_right_m, distance_m=0.28 * range_error, sigma_m=0.02)
        frame = Frame(image=np.zeros((240, 320, 3), np.uint8), time_s=0.0, seq=0, intrinsics=camera)
        assert [d.index for d in indexer.assign(found, frame, prior)] == truth, drone_right_m


@pytest.mark.parametrize("pose_error_m", [-0.025, -0.02, 0.02, 0.025])
def test_of_numberings_alike_past_the_slip_cost_the_nearest_to_the_pose_wins(pose_error_m):
    """Seven ropes of eight in view, no edge of the group in sight, the pose sure and 2-2.5 cm off: both
    numberings cost ``SLIP_COST``; the tie went to the lowest number, rope 1 was called rope 0."""
    camera = CameraIntrinsics(320, 240, 214.27, 214.27, 160.0, 120.0)
    indexer = RopeIndexer(8, 0.0625, 0.01285)
    for drone_right_m in (-0.03, 0.03):
        found, truth = detections_of_a_row(8, 0.0625, 0.28, drone_right_m, camera)
        assert len(truth) == 7
        prior = GroupPrior(lateral_m=-drone_right_m + pose_error_m, distance_m=0.28, sigma_m=0.006)
        frame = Frame(image=np.zeros((240, 320, 3), np.uint8), time_s=0.0, seq=0, intrinsics=camera)
        assert [d.index for d in indexer.assign(found, frame, prior)] == truth, drone_right_m
