"""The paper's two grids, drone cell D and rope histogram R, on the flight's pose estimate."""

import math

import numpy as np

from mission.state.pose import PoseEstimate
from mission.state.rope_map import RopeMap
from mission.types import Telemetry


def moving(time_s: float, forward: float = 0.0, right: float = 0.0, yaw: float = 0.0) -> Telemetry:
    return Telemetry(time_s, True, True, 0, 0, yaw, forward, right, 0, 1.0, 0.9, 0.0)


def pose() -> PoseEstimate:
    """A pose estimate at the take-off spot, 0.4 m in front of the rope group."""
    return PoseEstimate(rope_group_xy_m=(0.0, 0.4), fix_within_m=0.32)


def test_drone_position_integrates_body_velocity_through_yaw():
    here = pose()
    m = RopeMap(here)
    for tick in range(31):  # telemetry at 30 Hz: a reading stands for its own moment, not a long gap
        here.integrate_telemetry(moving(tick / 30, right=0.1))
    assert np.allclose(m.drone_xy_m, [0.1, 0.0])
    for tick in range(1, 31):
        here.integrate_telemetry(moving(1.0 + tick / 30, forward=0.2, yaw=math.pi / 2))  # facing right: forward is +x
    assert np.allclose(m.drone_xy_m, [0.3, 0.0], atol=0.01)


def test_grid_is_centred_on_the_first_sighting_and_clips_at_the_edge():
    m = RopeMap(pose(), cells=11, cell_m=0.05)
    m.observe_rope(distance_m=0.25, lateral_m=0.0)
    assert m.cell_of(m.pose.rope_xy_m(0.25, 0.0)) == (5, 5)
    assert m.cell_of(np.array([0.05, 0.25])) == (5, 6)
    assert m.cell_of(np.array([5.0, 0.25])) == (5, 10)


def test_search_goes_to_the_most_seen_cell_first():
    m = RopeMap(pose())
    for _ in range(3):
        m.observe_rope(0.25, 0.0)
    for _ in range(7):
        m.observe_rope(0.25, 0.10)
    assert m.likely_rope_cells()[0] == (5, 7)
    assert np.allclose(m.most_likely_rope_m(), [0.10, 0.25])


def test_sizes_are_configurable():
    m = RopeMap(pose(), cells=21, cell_m=0.02)
    assert m.rope_counts.shape == (21, 21)
    m.observe_rope(0.3, 0.0)
    m.observe_rope(0.3, 0.04)
    assert m.likely_rope_cells() == [(10, 10), (10, 12)]


def test_no_sighting_no_target():
    assert RopeMap(pose()).most_likely_rope_m() is None
