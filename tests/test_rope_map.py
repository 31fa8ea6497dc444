"""The paper's two grids: dead-reckoned drone cell D and rope histogram R."""

import math

import numpy as np

from mission.state.rope_map import RopeMap
from mission.types import Telemetry


def moving(time_s: float, forward: float = 0.0, right: float = 0.0, yaw: float = 0.0) -> Telemetry:
    return Telemetry(time_s, True, True, 0, 0, yaw, forward, right, 0, 1.0, 0.9, 0.0)


def test_drone_position_integrates_body_velocity_through_yaw():
    m = RopeMap()
    m.integrate_telemetry(moving(0.0, right=0.1))
    m.integrate_telemetry(moving(1.0, right=0.1))
    assert np.allclose(m.drone_xy_m, [0.1, 0.0])
    m.integrate_telemetry(moving(1.0, forward=0.2, yaw=math.pi / 2))  # facing right: forward is +x
    m.integrate_telemetry(moving(2.0, forward=0.2, yaw=math.pi / 2))
    assert np.allclose(m.drone_xy_m, [0.3, 0.0], atol=1e-9)


def test_grid_is_centred_on_the_first_sighting_and_clips_at_the_edge():
    m = RopeMap(cells=11, cell_m=0.05)
    m.observe_rope(distance_m=0.25, lateral_m=0.0)
    assert m.cell_of(m.rope_xy_m(0.25, 0.0)) == (5, 5)
    assert m.cell_of(np.array([0.05, 0.25])) == (5, 6)
    assert m.cell_of(np.array([5.0, 0.25])) == (5, 10)


def test_search_goes_to_the_most_seen_cell_first():
    m = RopeMap()
    for _ in range(3):
        m.observe_rope(0.25, 0.0)
    for _ in range(7):
        m.observe_rope(0.25, 0.10)
    assert m.likely_rope_cells()[0] == (5, 7)
    assert np.allclose(m.most_likely_rope_m(), [0.10, 0.25])


def test_sizes_are_configurable():
    m = RopeMap(cells=21, cell_m=0.02)
    assert m.rope_counts.shape == (21, 21)
    m.observe_rope(0.3, 0.0)
    m.observe_rope(0.3, 0.04)
    assert m.likely_rope_cells() == [(10, 10), (10, 12)]


def test_no_sighting_no_target():
    assert RopeMap().most_likely_rope_m() is None
