"""The compiled tree on a scripted drone and a fake clock: failsafes preempt, recoveries recover."""

from __future__ import annotations

import numpy as np
import pytest
from py_trees.common import Status

from mission.types import Telemetry
from tree_harness import Harness, flying


def test_tracking_climbs_while_the_rope_is_centred():
    h = Harness()
    h.climb_to_tracking()
    h.tick(flying(3.0, 0.9, 0))
    _, forward, right, down, _yaw = h.last("set_velocity")
    assert down < -0.2 and abs(forward) < 1e-6 and abs(right) < 1e-6


def test_low_battery_preempts_the_climb_and_descends():
    h = Harness()
    h.climb_to_tracking()
    for _ in range(60):  # 2 s of a battery that no longer covers the descent from 10 m plus the 10% reserve
        h.tick(flying(10.0, 0.105, 0))
    assert h.node("Return and land").status == Status.RUNNING
    assert h.node("Track up").status == Status.INVALID
    assert h.last("set_velocity")[3] > 0  # going down
    assert h.ctx.state.landing_reason.startswith("battery low")
    assert any(e.startswith("failsafe: battery low") for e in h.events)


def test_battery_return_waits_for_the_hysteresis():
    h = Harness()
    h.climb_to_tracking()
    h.tick(flying(10.0, 0.105, 0))  # one low reading is a dip, not a trigger
    h.tick(flying(10.0, 0.9, 0))
    assert h.node("Track up").status == Status.RUNNING


def test_critical_battery_outranks_the_return():
    h = Harness()
    h.climb_to_tracking()
    for _ in range(60):
        h.tick(flying(10.0, 0.105, 0))
    for _ in range(60):
        h.tick(flying(9.0, 0.05, 0))
    assert h.node("Land now").status == Status.RUNNING
    assert h.node("Return and land").status == Status.INVALID
    assert h.drone.commands[-1][0] in ("land", "set_velocity") and ("land",) in h.drone.commands


def test_budget_guard_fires_on_a_fake_clock_with_the_descent_time_counted():
    h = Harness(drone={"flight_budget_min": 2.0})
    h.climb_to_tracking()
    height_m = 6.0  # descent at 0.5 m/s + 5 s landing, times the 1.3 margin: 22.1 s
    h.clock.advance(120 - 22.1 - 5 - h.ctx.flight_time_s())
    h.tick(flying(height_m, 0.9, 0))
    assert h.node("Track up").status == Status.RUNNING  # 5 s of budget still spare
    h.clock.advance(6.0)
    for _ in range(40):
        h.tick(flying(height_m, 0.9, 0))
    assert h.node("Return and land").status == Status.RUNNING
    assert h.ctx.state.landing_reason.startswith("flight budget")


def test_lost_rope_is_searched_for_and_tracking_resumes():
    h = Harness()
    h.climb_to_tracking()
    for _ in range(45):  # 1.5 s without the rope: lost after 1 s
        h.tick(flying(4.0, 0.9, 0), rope=False)
    assert h.node("Search by rope map (Track up)").status == Status.RUNNING
    for _ in range(20):
        h.tick(flying(4.0, 0.9, 0))
    assert h.node("Track up").status == Status.RUNNING
    assert "rope found again" in h.events


def test_a_search_that_times_out_gives_up_and_lands():
    h = Harness(safety={"rope_lost": {"search_timeout_s": 2.0, "retries": 2}})
    h.climb_to_tracking()
    for _ in range(30 * 5):
        h.tick(flying(4.0, 0.9, 0), rope=False)
    assert h.events.count("search timed out") == 1
    assert h.node("Abort and land").status == Status.RUNNING
    assert "Track up" in h.ctx.state.landing_reason and "gave up" in h.ctx.state.landing_reason


def test_the_rope_may_be_lost_only_retries_times():
    h = Harness(safety={"rope_lost": {"retries": 2}})
    h.climb_to_tracking()
    for _loss in range(3):
        for _ in range(45):
            h.tick(flying(4.0, 0.9, 0), rope=False)
        for _ in range(20):
            h.tick(flying(4.0, 0.9, 0))
    assert h.events.count("rope found again") == 2
    assert h.node("Abort and land").status == Status.RUNNING


def lose_and_find(h: Harness, tracked_s: float) -> None:
    """Lose the rope long enough to start a search, find it again, then track for ``tracked_s``."""
    for _ in range(45):
        h.tick(flying(4.0, 0.9, 0), rope=False)
    for _ in range(round(30 * tracked_s)):
        h.tick(flying(4.0, 0.9, 0))


def test_retries_count_per_loss_a_long_climb_with_losses_far_apart_goes_on():
    """Issue 10: three losses re-acquired at once, then a fourth ended a 30 m climb with 77 % battery left.
    A stretch of good tracking gives a retry back, so losses far apart never exhaust the budget."""
    h = Harness(safety={"rope_lost": {"retries": 2, "regain_after_s": 5}})
    h.climb_to_tracking()
    for _loss in range(5):
        lose_and_find(h, tracked_s=6)
    assert h.events.count("rope found again") == 5
    assert h.node("Track up").status == Status.RUNNING
    assert h.node("Abort and land").status == Status.INVALID


def test_losses_in_quick_succession_still_end_the_climb():
    h = Harness(safety={"rope_lost": {"retries": 2, "regain_after_s": 5}})
    h.climb_to_tracking()
    lose_and_find(h, tracked_s=6)  # one retry in use, given back after 5 s
    for _loss in range(3):
        lose_and_find(h, tracked_s=1)  # no time to give one back
    assert h.events.count("rope found again") == 3
    assert h.node("Abort and land").status == Status.RUNNING
    assert "gave up: 2 of 2 recoveries in use" in h.ctx.state.landing_reason


def test_post_flight_inspection_runs_after_landing_whatever_happened():
    h = Harness()
    h.climb_to_tracking()
    for _ in range(60):
        h.tick(flying(0.5, 0.05, 0))
    landed = Telemetry(0, False, False, 0, 0, 0, 0, 0, 0, 0.0, 0.05, 0.0)
    for _ in range(3):
        h.tick(landed)
        if h.root.status != Status.RUNNING:
            break
    assert h.root.status == Status.SUCCESS
    assert h.post_flight_runs == 1
    assert not h.ctx.state.mission_complete


def test_the_search_starts_where_the_rope_was_last_seen_not_where_it_was_seen_most():
    """Issue 10: after a 5 s blackout the search flew to the rope map's most-sighted cell, 19 cm off; searching
    around where the rope was last seen, on the pose the cage checks, completed the same flight."""
    h = Harness()
    h.climb_to_tracking()
    h.ticks(3.0, flying(4.0))  # the rope seen most in front of the take-off spot
    assert h.ctx.rope_map.most_likely_rope_m() == pytest.approx(h.ctx.pose.rope_group_xy_m, abs=0.03)
    h.ctx.rope_map.last_seen_xy_m = h.ctx.pose.rope_group_xy_m + np.array([0.12, 0.0])  # last seen 12 cm right
    for _ in range(45):
        h.tick(flying(4.0), rope=False)
    assert h.node("Search by rope map (Track up)").status == Status.RUNNING
    assert "searching for the rope (17 waypoints around where it was last seen)" in h.events
    h.ticks(0.5, flying(4.0), rope=False)
    _name, _forward, right, _down, *_ = h.last("set_velocity")
    assert right > 0.05  # on its way to the stand-off point in front of the last sighting


def test_after_a_long_blind_spell_the_search_rings_reach_as_far_as_the_pose_may_have_drifted_inside_the_cage():
    """Issue 10's partial view: an 8 s blackout with an unseen sideways velocity bias left the drone 0.3 to 0.6 m
    from where its estimate said, and the search's 5 to 15 cm rings never brought a rope into view (2 of 6 seeds
    flew into the wall). The rings are spaced by the estimate's uncertainty, each kept inside the cage by it."""
    h = Harness()
    h.climb_to_tracking()
    for _ in range(45):
        h.tick(flying(4.0), rope=False)
    search = h.node("Search by rope map (Track up)")
    assert search.status == Status.RUNNING
    sure_rings = [np.linalg.norm(search._waypoint_m(w) - search._centre_m) for w in search._waypoints[1:16]]
    assert max(sure_rings) == pytest.approx(3 * search.SWEEP_STEP_M * np.sqrt(2), abs=1e-6)  # sure: the fine rings
    h.ctx.pose.covariance[:2, :2] = np.diag([0.25**2, 0.25**2])  # what 15 s blind with the bias unseen leaves
    wide = [search._waypoint_m(w) for w in search._waypoints[1:16]]
    assert max(np.linalg.norm(w - search._centre_m) for w in wide) >= 0.45
    assert all(h.ctx.cage.nearest_bound(w)[1] >= min(0.25, 0.8 * h.ctx.cage.deepest_inset_m()) - 1e-9 for w in wide)
