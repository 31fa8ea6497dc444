"""The pose estimate: dead reckoning corrected by rope sightings, with the velocity bias learned, and
misread sightings kept out."""

import numpy as np
import pytest

from mission.state.pose import PoseEstimate
from mission.types import Telemetry

ROPES_AHEAD_M = 0.25
TICK_S = 1 / 30


def telemetry(time_s: float, forward_m_s: float = 0.0, right_m_s: float = 0.0) -> Telemetry:
    return Telemetry(time_s=time_s, armed=True, flying=True, roll_rad=0.0, pitch_rad=0.0, yaw_rad=0.0,
                     velocity_forward_m_s=forward_m_s, velocity_right_m_s=right_m_s, velocity_down_m_s=0.0,
                     height_m=1.0, battery_fraction=1.0, link_age_s=0.0)


def fly(pose: PoseEstimate, seconds: float, true_xy: np.ndarray, bias_m_s=(0.0, 0.0), start_s: float = 0.0,
        sight_every: int = 2, misread_every: int = 0, sightings: bool = True, true_velocity=(0.0, 0.0),
        ropes_ahead_m: float = ROPES_AHEAD_M) -> np.ndarray:
    """Hold (or drift at ``true_velocity``) for ``seconds``, the telemetry reading velocity + bias, the rope seen
    every other tick (a misread rope at 20 cm every ``misread_every``-th sighting)."""
    ticks = round(seconds / TICK_S)
    for k in range(1, ticks + 1):
        t = start_s + k * TICK_S
        true_xy = true_xy + TICK_S * np.array([true_velocity[1], true_velocity[0]])
        pose.integrate_telemetry(telemetry(t, true_velocity[0] + bias_m_s[0], true_velocity[1] + bias_m_s[1]))
        if sightings and k % sight_every == 0:
            distance = ropes_ahead_m - true_xy[1]
            lateral = -true_xy[0]
            if misread_every and (k // sight_every) % misread_every == 0:
                distance = 0.63
            pose.observe_rope(distance, lateral, t)
    return true_xy


def test_sightings_teach_the_velocity_bias_so_a_blind_spell_does_not_drift():
    pose = PoseEstimate((0.0, ROPES_AHEAD_M), fix_within_m=0.32)
    pose.integrate_telemetry(telemetry(0.0))
    true_xy = fly(pose, 20.0, np.zeros(2), bias_m_s=(0.02, -0.015))
    assert pose.bias_m_s == pytest.approx([0.02, -0.015], abs=0.004)
    fly(pose, 10.0, true_xy, bias_m_s=(0.02, -0.015), start_s=20.0, sightings=False)
    assert np.linalg.norm(pose.xy_m - true_xy) < 0.04  # 10 s blind with a 2.5 cm/s bias: 25 cm of raw drift


def test_a_misread_rope_does_not_move_the_estimate():
    """A dim torch reads a rope at 63 cm as 20 cm (issue 10), and the other way round: one such frame in five
    must not move the pose."""
    pose = PoseEstimate((0.0, ROPES_AHEAD_M), fix_within_m=0.32)
    pose.integrate_telemetry(telemetry(0.0))
    true_xy = fly(pose, 10.0, np.zeros(2), misread_every=5)
    assert np.linalg.norm(pose.xy_m - true_xy) < 0.01


def test_misreads_that_keep_coming_are_rejected_and_counted():
    pose = PoseEstimate((0.0, ROPES_AHEAD_M), fix_within_m=0.32)
    pose.integrate_telemetry(telemetry(0.0))
    fly(pose, 5.0, np.zeros(2))
    for k in range(30):  # a run of misreads: the median of them disagrees by 20 cm (5 cm read at 25)
        t = 5.0 + (k + 1) * TICK_S
        pose.integrate_telemetry(telemetry(t))
        pose.observe_rope(0.05, 0.0, t)
    assert abs(pose.xy_m[1]) < 0.01 and pose.rejected > 0


def test_sightings_beyond_the_trusted_range_still_pull_a_wrong_estimate_back():
    """Beyond fix_within_m a sighting counts little, but it counts: a drone that believes itself at the
    stand-off while the rope reads 38 cm must not stay there for good (a dead end seen in prototyping)."""
    pose = PoseEstimate((0.0, 0.40), fix_within_m=0.32)
    pose.integrate_telemetry(telemetry(0.0))
    pose.state[1] = 0.13  # the estimate says 27 cm from the ropes; the drone is at 40 cm
    fly(pose, 30.0, np.zeros(2), ropes_ahead_m=0.40)
    assert abs(pose.xy_m[1]) < 0.04


def test_uncertainty_grows_while_blind_and_shrinks_with_sightings():
    pose = PoseEstimate((0.0, ROPES_AHEAD_M), fix_within_m=0.32)
    pose.integrate_telemetry(telemetry(0.0))
    fly(pose, 5.0, np.zeros(2))
    seen = pose.position_sigma_m()
    fly(pose, 10.0, np.zeros(2), start_s=5.0, sightings=False)
    blind = pose.position_sigma_m()
    fly(pose, 2.0, np.zeros(2), start_s=15.0)
    assert seen < 0.02 < blind and pose.position_sigma_m() < blind / 2


def test_a_bias_that_changed_while_blind_is_caught_when_the_rope_comes_back():
    """docs/safety.md: a bias that changes while the drone is blind is invisible until the rope comes back.
    When it does, sightings that keep disagreeing alike move the estimate to them within two seconds."""
    pose = PoseEstimate((0.0, ROPES_AHEAD_M), fix_within_m=0.32)
    pose.integrate_telemetry(telemetry(0.0))
    true_xy = fly(pose, 5.0, np.zeros(2))
    fly(pose, 10.0, true_xy, bias_m_s=(0.0, 0.06), start_s=5.0, sightings=False)  # reads 6 cm/s right, truly still
    assert abs(pose.xy_m[0] - true_xy[0]) > 0.4
    fly(pose, 2.0, true_xy, bias_m_s=(0.0, 0.06), start_s=15.0)
    assert np.linalg.norm(pose.xy_m - true_xy) < 0.03


def test_a_frozen_link_is_not_dead_reckoned_on_the_one_reading_after_it_but_widens_the_estimate():
    """Three seconds without telemetry while the autopilot held, then a reading taken in a gust (0.15 m/s towards
    the ropes): multiplied over the gap it put the estimate 0.47 m past the rope plane margin in a randomised
    gusts-30m flight (seed 6), and the cage backed the drone into the back wall. The reading stands for its last
    0.2 s only; the rest of the gap is motion nobody measured, so the estimate widens and the next sightings are let in."""
    pose = PoseEstimate((0.0, ROPES_AHEAD_M), fix_within_m=0.32)
    fly(pose, 2.0, np.zeros(2))
    before_sigma_m = pose.position_sigma_m()
    pose.integrate_telemetry(telemetry(2.0 + 3.0, forward_m_s=0.15))
    assert abs(pose.xy_m[1]) < 0.05  # at most 0.2 s of 0.15 m/s, not 3 s of it
    assert pose.position_sigma_m() > 0.25 > before_sigma_m  # 0.1 m/s unmeasured over 2.8 s
    taken = [pose.observe_rope(ROPES_AHEAD_M - 0.2, 0.0, 5.0 + k * TICK_S) for k in range(1, 8)]  # truly 20 cm forward
    assert any(taken) and pose.xy_m[1] > 0.1  # let in, not gated out as a misread


def test_sightings_during_a_frozen_link_do_not_teach_the_bias():
    """The link freezes for 1.8 s while a gust carries the drone back at 0.1 m/s and the rope stays in view: the
    sightings disagree more and more with an estimate nothing moves. Taken for the velocity's bias they taught
    it -4.5 cm/s in a randomised demo flight (seed 15), and the next blackout flew the drone into the back wall.
    They move the position; the bias stays what the dead-reckoned sightings taught it."""
    pose = PoseEstimate((0.0, ROPES_AHEAD_M), fix_within_m=0.32)
    pose.integrate_telemetry(telemetry(0.0))
    true_xy = fly(pose, 10.0, np.zeros(2), bias_m_s=(0.01, 0.0))
    learned = pose.bias_m_s.copy()
    for k in range(1, round(1.8 / TICK_S) + 1):
        true_xy = true_xy + TICK_S * np.array([0.0, -0.1])
        if k % 2 == 0:
            pose.observe_rope(ROPES_AHEAD_M - true_xy[1], -true_xy[0], 10.0 + k * TICK_S)
    assert pose.bias_m_s == pytest.approx(learned, abs=0.002)
    assert pose.xy_m[1] < true_xy[1] / 2 < 0  # the sightings still move it, a median of five behind


def test_a_range_its_plugin_knows_poorly_never_teaches_the_bias_and_moves_the_drone_slowly():
    """A lone thin rope 0.6 m away, ranged from its blurred width, read 25 % short frame after frame (seed 43 of
    the randomised demo shaft): taken as fixes, those readings taught a bias that flew the drone into the back
    wall. Stated with their sigma they count as little as a range beyond ``fix_within_m``; stated without, they
    are fixes."""
    def hold_with_short_readings(sigma_m, seconds):
        pose = PoseEstimate((0.0, 0.56), fix_within_m=0.45)
        pose.integrate_telemetry(telemetry(0.0))
        for k in range(1, round(seconds / TICK_S) + 1):  # holding still at 56 cm, the rope read at 42 cm
            t = k * TICK_S
            pose.integrate_telemetry(telemetry(t))
            if k % 2 == 0:
                pose.observe_rope(0.42, 0.0, t, sigma_m)
        return pose

    told_1s, told_10s = hold_with_short_readings(0.25 * 0.42, 1.0), hold_with_short_readings(0.25 * 0.42, 10.0)
    assert abs(told_1s.xy_m[1]) < 0.03
    assert np.linalg.norm(told_1s.bias_m_s) < 1e-3 and np.linalg.norm(told_10s.bias_m_s) < 1e-3
    untold = hold_with_short_readings(None, 1.0)  # the same readings without a sigma: the case is a real one
    assert untold.xy_m[1] > 0.1 and abs(untold.bias_m_s[0]) > 0.01
