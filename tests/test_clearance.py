"""Issue 10, never hit a rope: the gust estimate, the distances it sets (the cage's rope margin from the
stopping distance, the hold stand-off, the approach speed), and the Turbulence failsafe that lands the drone
when the gusts need more room than sightings can correct."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from py_trees.common import Status

from mission.load.mission_file import Mission
from mission.state.clearance import Clearance, row_end_aim_m
from mission.state.gusts import RESPONSE_S, GustEstimate
from mission.state.pose import PoseEstimate
from mission.tree.compiler import filming_standoff_cm
from tree_harness import Harness, flying

TICK_S = 1 / 30


def pushed(gusts: GustEstimate, seconds: float, push_rms_m_s: float, start_s: float = 0.0, seed: int = 0,
           commanded=lambda t: (0.0, 0.0)) -> None:
    """Feed ``gusts`` a drone that follows ``commanded`` with the modelled lag, plus a random push of
    ``push_rms_m_s`` RMS per axis (a first-order random walk lasting about 1 s)."""
    rng = np.random.default_rng(seed)
    push, response = np.zeros(2), np.zeros(2)
    keep = math.exp(-TICK_S / 1.0)
    for k in range(round(seconds / TICK_S)):
        t = start_s + k * TICK_S
        push = keep * push + math.sqrt(1 - keep**2) * push_rms_m_s * rng.standard_normal(2)
        command = np.array(commanded(t))
        gusts.sent(t, tuple(command))
        response += (command - response) * TICK_S / RESPONSE_S
        gusts.add(t, tuple(response + push))


def mission(**overrides: object) -> Mission:
    raw = {"mission": "unit", "building": {"rope_length_m": 10, "takeoff": {"distance_m": 0.25}}, "stages": [{"name": "takeoff"}]}
    raw.update(overrides)
    return Mission.model_validate(raw)


@pytest.mark.parametrize("push_rms_m_s", [0.02, 0.05, 0.1, 0.2])
def test_the_gust_estimate_reads_the_push_beyond_the_response_to_commands(push_rms_m_s: float) -> None:
    gusts = GustEstimate()
    pushed(gusts, 40.0, push_rms_m_s, commanded=lambda t: (0.2 * math.sin(t), 0.1 if int(t) % 4 < 2 else -0.1))
    assert gusts.rms_m_s() == pytest.approx(push_rms_m_s, rel=0.35)
    assert gusts.settled()


def test_commands_followed_in_calm_air_are_not_gusts() -> None:
    gusts = GustEstimate()
    pushed(gusts, 20.0, 0.0, commanded=lambda t: (0.3 if int(t) % 6 < 3 else -0.3, 0.0))  # steps of 0.6 m/s
    assert gusts.rms_m_s() < 0.015


def test_commands_followed_over_a_delayed_link_are_not_gusts() -> None:
    """Readings 0.27 s late (a telemetry delay; seed 18 of the demo campaign) answer the setpoint sent when they
    were taken, not the newest one, which read the stand-off loop's corrections as 19 cm/s of gusts."""
    gusts, delay_s = GustEstimate(), 0.27
    readings: list[tuple[float, np.ndarray]] = []
    response = np.zeros(2)
    for k in range(round(20.0 / TICK_S)):
        t = k * TICK_S
        command = np.array((0.2 * math.sin(2 * t), 0.15 if int(t) % 2 else -0.15))
        gusts.sent(t, tuple(command))
        response = response + (command - response) * TICK_S / RESPONSE_S
        readings.append((t, response.copy()))
        while readings and readings[0][0] <= t - delay_s:
            taken_s, velocity = readings.pop(0)
            gusts.add(taken_s, tuple(velocity))
    assert gusts.settled() and gusts.rms_m_s() < 0.015


def test_the_estimate_is_not_settled_before_most_of_its_window() -> None:
    gusts = GustEstimate()
    pushed(gusts, 3.0, 0.2)
    assert not gusts.settled() and gusts.rms_m_s() > 0.1


def test_the_cages_rope_margin_grows_with_the_stopping_distance() -> None:
    clearance = Clearance(mission(), PoseEstimate((0.0, 0.25), 0.32), GustEstimate())
    authority_m_s2 = 9.81 * math.tan(math.radians(25))
    assert clearance.rope_margin_m(0.0) == pytest.approx(0.12)
    assert clearance.rope_margin_m(-0.3) == pytest.approx(0.12)  # moving away: no more room needed
    expected = 0.12 + 0.5 * 0.15 + 0.5**2 / (2 * 0.5 * authority_m_s2)
    assert clearance.rope_margin_m(0.5) == pytest.approx(expected)
    tilted = Clearance(mission(drone={"max_tilt_deg": 10}), PoseEstimate((0.0, 0.25), 0.32), GustEstimate())
    assert tilted.rope_margin_m(0.5) > clearance.rope_margin_m(0.5) + 0.02  # less tilt, longer stop


def test_the_hold_stand_off_widens_with_the_gusts_but_never_past_the_fix_distance() -> None:
    gusts = GustEstimate()
    clearance = Clearance(mission(), PoseEstimate((0.0, 0.25), 0.32), gusts)
    assert clearance.hold_standoff_m(0.20) == pytest.approx(0.20, abs=0.03)  # calm: the stage's own, give or take its uncertainty
    pushed(gusts, 20.0, 0.06)
    widened = clearance.hold_standoff_m(0.20)
    assert widened > 0.12 + 1.6 * 0.04 and widened <= 0.43 + 1e-9
    pushed(gusts, 20.0, 0.3, start_s=20.0)
    assert clearance.hold_standoff_m(0.20) == pytest.approx(0.43)  # fix_within_m less 2 cm
    assert clearance.cannot_hold()


def test_the_approach_stops_before_the_rope_margin() -> None:
    pose = PoseEstimate((0.0, 0.60), 0.32)  # the ropes 60 cm ahead
    clearance = Clearance(mission(), pose, GustEstimate())
    far = clearance.approach_limit_m_s()
    pose.xy_m = np.array([0.0, 0.45])  # 15 cm ahead: 3 cm of room before the margin
    near = clearance.approach_limit_m_s()
    assert far == pytest.approx(0.2) and 0 < near < far
    assert clearance.stopping_m(near) == pytest.approx(0.03, abs=1e-6)
    pose.xy_m = np.array([0.0, 0.50])  # 10 cm ahead: inside the margin
    assert clearance.approach_limit_m_s() == 0.0


def test_in_gusts_it_cannot_hold_against_the_drone_backs_away_from_the_ropes_and_lands() -> None:
    h = Harness()
    h.climb_to_tracking()
    start_s = h.clock.now()
    pushed(h.ctx.gusts, 12.0, 0.25, start_s=start_s)  # about 1 m/s^2 RMS of 1 s gusts
    h.ticks(2.0, flying(4.0))
    assert h.node("Back off and land").status == Status.RUNNING
    assert h.ctx.state.landing_reason.startswith("turbulence: gusts of")
    assert "safety.cage.fix_within_m" in h.ctx.state.landing_reason
    # to the mm, so that a landing at the boundary never reads "a stand-off of 30 cm, beyond the 30 cm"
    needed_cm, holdable_cm = re.search(r"stand-off of (\d+\.\d) cm, beyond the (\d+\.\d) cm", h.ctx.state.landing_reason).groups()
    assert float(needed_cm) > float(holdable_cm)
    _name, forward, _right, down, *_ = h.last("set_velocity")
    assert forward < 0 and down > 0  # away from the rope plane, on the way down


def test_moderate_gusts_widen_the_stand_off_and_the_climb_goes_on() -> None:
    h = Harness()
    h.climb_to_tracking()
    pushed(h.ctx.gusts, 12.0, 0.08, start_s=h.clock.now())  # needs 12 + 1.6 x 8 + 2 = 27 cm
    h.ticks(1.0, flying(4.0))
    assert h.node("Track up").status == Status.RUNNING and h.node("Back off and land").status == Status.INVALID
    assert h.ctx.clearance.hold_standoff_m(0.25) > 0.25


def test_every_descent_flies_the_missions_filming_stand_off() -> None:
    """Issue 10: descents flew 25 cm whatever the mission said; with eight ropes the outer ones sat on the
    image border on the way down and read thin (6 false findings in a 100 m shaft)."""
    stages = [{"name": "takeoff"}, {"name": "acquire_rope", "params": {"standoff_cm": 30}},
              {"name": "track_up", "params": {"standoff_cm": 30}}, {"name": "land"}, {"name": "inspect"}]
    h = Harness(stages=stages)
    assert filming_standoff_cm(h.mission) == 30
    for name in ("Descend and land", "Return and land", "Abort and land", "Stop and land", "Back off and land"):
        assert h.node(name).standoff_m == pytest.approx(0.30), name


def test_the_climb_after_take_off_keeps_the_drone_over_its_spot() -> None:
    """Issue 10 (gusts, seed 1): a zero velocity while climbing let a gust carry the drone 17 cm back in 2 s,
    into the back wall."""
    h = Harness()
    h.ticks(0.2, flying(0.05))
    h.ctx.pose.xy_m = np.array([0.0, -0.12])  # pushed back towards the back wall
    h.ticks(0.1, flying(0.3))
    _name, forward, right, down, *_ = h.last("set_velocity")
    assert forward == pytest.approx(0.24, abs=0.03) and abs(right) < 0.02 and down < 0


def test_a_back_off_from_a_wall_outruns_the_gusts() -> None:
    h = Harness()
    h.climb_to_tracking()
    pushed(h.ctx.gusts, 12.0, 0.08, start_s=h.clock.now())
    h.ctx.pose.xy_m = np.array([0.0, h.ctx.cage.y_min_m - 0.05])  # past the back wall's margin
    h.ticks(0.3, flying(3.0))
    assert h.node("Back off into the cage").status == Status.RUNNING
    _name, forward, _right, _down, *_ = h.last("set_velocity")
    assert forward > 0.2  # about 3 x 8 cm/s, not the 18 cm/s its distance asks for in calm air


def test_the_whole_row_is_seen_from_where_its_ends_and_a_spacing_beyond_fit_the_lens() -> None:
    """Eight ropes 5 cm apart through the AR.Drone's 73.5 degree lens: 9 spacings (0.45 m) fill the view at
    0.30 m; twelve ropes 8 cm apart need 0.70 m, past where sightings correct the position (0.45 m)."""
    def clearance(count: int, spacing_mm: float) -> Clearance:
        m = mission(ropes={"count": count, "spacing_mm": spacing_mm})
        return Clearance(m, PoseEstimate.from_mission(m), GustEstimate())

    assert clearance(8, 50).whole_row_standoff_m() == pytest.approx(0.45 / 2 / math.tan(math.radians(73.5 / 2)))
    assert clearance(8, 50).whole_row_standoff_m() == pytest.approx(0.301, abs=0.001)
    assert clearance(12, 80).whole_row_standoff_m() is None


def test_a_wide_row_is_aimed_at_so_that_its_end_rope_lies_within_25_degrees() -> None:
    """Eight ropes 6 cm apart, 0.42 m between the end ropes' axes, filmed centred from 30 cm: the end ropes lie 35
    degrees off the camera's axis. Aimed 7 cm from the row's middle, rope 1 lies 25 degrees off; from 20 cm the aim
    stops at 9.3 cm, where the row's middle lies 25 degrees off on either pass. A row that fits is not aimed."""
    def aim_m(count: int, spacing_mm: float, standoff_m: float) -> float:
        return row_end_aim_m(mission(ropes={"count": count, "spacing_mm": spacing_mm}), standoff_m)

    def reach_m(standoff_m: float) -> float:
        return standoff_m * math.tan(math.radians(25))

    assert aim_m(8, 60, 0.3) == pytest.approx(0.21 - reach_m(0.3))
    assert aim_m(8, 60, 0.2) == pytest.approx(reach_m(0.2))
    assert aim_m(8, 60, 0.5) == 0.0  # from 50 cm rope 1 lies 23 degrees off, centred
    assert aim_m(4, 40, 0.2) == 0.0
    narrow = mission(ropes={"count": 8, "spacing_mm": 60}, drone={"camera": {"hfov_deg": 40, "vfov_deg": 30}})
    assert row_end_aim_m(narrow, 0.4) == pytest.approx(0.21 - 0.4 * 0.75 * math.tan(math.radians(20)))


def test_the_climb_films_rope_1s_end_of_a_wide_row_and_the_descent_the_last_ropes() -> None:
    """Campaign seed 17: eight ropes 7.8 cm apart filmed from 20 cm, the outer ropes off the view's edges; ropes
    1 and 8 were inspected over 3 % and 2 % of their length. The climb now aims along the row at rope 1's end
    (climbing slowly until it is there), the planned descent at rope 8's."""
    h = Harness(ropes={"count": 8, "spacing_mm": 60}, building={  # filmed from 25 cm, seeing 0.37 m of the 0.43
        "rope_length_m": 12, "takeoff": {"distance_m": 0.25}, "shaft": {"width_m": 1.2, "depth_m": 1.6}})
    h.climb_to_tracking()
    aim_m = row_end_aim_m(h.mission, h.node("Track up").standoff_now_m())
    assert aim_m > 0.06
    group_x_m = float(h.ctx.pose.rope_group_xy_m[0])
    assert h.node("Track up").standoff_point_m()[0] == pytest.approx(group_x_m - aim_m)
    assert h.node("Descend and land").standoff_point_m()[0] == pytest.approx(group_x_m + aim_m)
    for name in ("Acquire rope", "Return and land", "Back off and land"):
        assert h.node(name).standoff_point_m()[0] == pytest.approx(group_x_m), name
    h.ticks(0.2, flying(2.0))  # the group centred in view: the point aimed at lies left of it
    _name, _forward, right, down, *_ = h.last("set_velocity")
    assert right < -0.05 and -down < 0.3 / 4  # a quarter of the climb rate or less


def test_the_descent_of_a_wide_row_films_at_the_climbs_speed_while_the_battery_covers_it() -> None:
    """Campaign seed 98: a thin section on rope 7 of 7, filmed only by the descent, was missed; the descent had
    come down at 0.5 m/s against the climb's 0.3, so with fewer frames a metre. It now films at the climb's
    speed while the charge covers that descent, and comes down at the drone's from the moment it does not."""
    h = Harness(ropes={"count": 8, "spacing_mm": 60}, building={
        "rope_length_m": 12, "takeoff": {"distance_m": 0.25}, "shaft": {"width_m": 1.2, "depth_m": 1.6}})
    h.climb_to_tracking()
    h.ticks(1.0, flying(12.5))  # the top of the rope: the mission's own descent begins
    assert h.node("Descend and land").status == Status.RUNNING
    assert h.last("set_velocity")[3] == pytest.approx(0.3)
    budget = h.ctx.descent_budget
    between = (budget.charge_needed(12.0, 0.3) + budget.charge_needed(12.0, 0.5)) / 2
    h.ticks(0.5, flying(12.0, battery=between))  # covers the descent at 0.5 m/s, not at 0.3
    assert h.last("set_velocity")[3] == pytest.approx(0.5)
    assert any(e.startswith("descending at 0.5 m/s, not the filming 0.3: battery low") for e in h.events)
    assert h.node("Descend and land").status == Status.RUNNING and h.ctx.state.landing_reason == "mission complete"
    h.ticks(0.5, flying(11.8, battery=0.9))  # a charge that reads higher again does not slow it down again
    assert h.last("set_velocity")[3] == pytest.approx(0.5)


def test_a_row_that_fits_the_view_is_filmed_from_its_centre_up_and_down() -> None:
    h = Harness()
    h.climb_to_tracking()
    group_x_m = float(h.ctx.pose.rope_group_xy_m[0])
    assert h.node("Track up").aim_m() == 0.0 and h.node("Descend and land").aim_m() == 0.0
    assert h.node("Descend and land").filming_m_s is None  # it comes down at the drone's speed
    assert h.node("Track up").standoff_point_m()[0] == group_x_m
