"""Readings with their uncertainty, envelopes of trust, and how the inspection uses them: weighting, the
envelope's cut, frames chosen by quality not closeness."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mission.host.pipeline import as_reading, overlap, rope_geometry
from mission.load.mission_file import Mission
from mission.post_flight.evidence import EvidenceSite
from mission.post_flight.inspection import (DiameterProfile, DiameterReading, Finding, HeightSampler, _Collector, diameter_profile, frame_quality,
                                           held_minimum, local_thinning_findings, median_sigma_mm, one_finding_per_section,
                                           view_error_removed, profile_wander_mm,
                                           undersize_findings, weighted_median_mm)
from mission.record.records import detection_dict, detection_from_dict
from mission.types import CameraIntrinsics, Reading, RopeDetection, TrustEnvelope

CAMERA = CameraIntrinsics.ardrone_front()


def detection(left_px: float, right_px: float, blur_px: float | None = None) -> RopeDetection:
    return RopeDetection((left_px + right_px) / 2, left_px, right_px, 1.0, (int(left_px), 0, int(right_px - left_px) + 1, 240),
                         edge_blur_px=blur_px)


def test_a_plain_number_is_a_reading_of_unknown_uncertainty() -> None:
    assert as_reading(12.5) == Reading(12.5, None)
    assert as_reading(Reading(12.5, 0.3)) == Reading(12.5, 0.3)
    assert as_reading(None) is None


def test_an_envelope_admits_ropes_inside_each_bound_and_lets_unknowns_pass() -> None:
    envelope = TrustEnvelope(distance_cm=(10.0, 40.0), min_width_px=5.0, whole_rope=True, max_edge_blur_px=4.0)
    sharp = detection(100, 110, 2.0)
    assert envelope.admits(sharp, 25.0, CAMERA)
    assert not envelope.admits(sharp, 45.0, CAMERA) and not envelope.admits(sharp, 8.0, CAMERA)
    assert not envelope.admits(detection(100, 103, 2.0), 25.0, CAMERA)  # 3 px wide
    assert envelope.admits(detection(100, 103, 2.0), 25.0, CAMERA, nominal_mm=10.0)  # a 10 mm rope shows 8.6 px there
    assert not envelope.admits(sharp, 25.0, CAMERA, nominal_mm=5.0)  # and a 5 mm one 4.3 px, however wide it looks
    assert not envelope.admits(detection(-4, 6, 2.0), 25.0, CAMERA) and not envelope.admits(detection(314, 324, 2.0), 25.0, CAMERA)
    assert not envelope.admits(detection(100, 110, 7.0), 25.0, CAMERA)  # smeared across
    assert envelope.admits(detection(100, 110, None), None, CAMERA)  # what the plugin does not say passes
    assert TrustEnvelope().admits(detection(-50, 400, 30.0), 500.0, CAMERA)


def test_an_envelope_bounds_how_far_off_the_camera_axis_a_rope_may_lie() -> None:
    """30 degrees off the AR.Drone camera's axis is 124 px from its middle column (fx 214 px): a rope whose axis
    is at column 30 (31 degrees) or 290 is outside, one at column 40 (29 degrees) inside, whatever its width."""
    envelope = TrustEnvelope(max_bearing_deg=30.0)
    assert CAMERA.bearing_deg(160 + CAMERA.fx_px * math.tan(math.radians(30))) == pytest.approx(30.0)
    assert envelope.admits(detection(35, 45), 25.0, CAMERA) and envelope.admits(detection(275, 285), 25.0, CAMERA)
    assert not envelope.admits(detection(25, 35), 25.0, CAMERA) and not envelope.admits(detection(285, 295), 25.0, CAMERA)
    assert overlap(envelope, TrustEnvelope(max_bearing_deg=20.0)).max_bearing_deg == 20.0
    assert overlap(envelope, None).max_bearing_deg == 30.0


def test_two_plugins_envelopes_overlap_to_the_tighter_bounds() -> None:
    first = TrustEnvelope(distance_cm=(8.0, 50.0), min_width_px=4.0)
    second = TrustEnvelope(distance_cm=(12.0, 60.0), whole_rope=True, max_edge_blur_px=6.0)
    assert overlap(first, second) == TrustEnvelope((12.0, 50.0), 4.0, True, 6.0)
    assert overlap(None, None) == TrustEnvelope()


def test_the_weighted_median_follows_the_sure_readings_where_they_agree() -> None:
    """Three unsure readings (sigma 0.5) and a sure one at 10 mm (0.1), all within their sigmas of each other: the
    sure one's weight (1/0.1^2) outweighs the three; without sigmas every reading counts alike. The profile's
    points are weighted medians too: around 1.1 m only unsure readings, around 1.2 m the sure one joins them."""
    site = EvidenceSite((0, 0, 10, 8), 0.0, 10.0, 1.0)
    readings = [DiameterReading(h, mm, seq, site, sigma) for seq, (h, mm, sigma) in
                enumerate([(1.0, 9.0, 0.5), (1.1, 9.4, 0.5), (1.2, 9.8, 0.5), (1.3, 10.0, 0.1)])]
    assert weighted_median_mm(readings) == 10.0
    assert weighted_median_mm([DiameterReading(r.height_m, r.diameter_mm, r.seq, site) for r in readings]) == pytest.approx(9.6)
    profile = diameter_profile(readings, lay_m=0.0)  # any stretch holds: the points' own minimum
    assert profile.median_mm == 10.0
    assert dict((round(h, 2), mm) for h, mm in profile.points) == {1.1: 9.4, 1.2: 10.0}
    assert (profile.min_mm, round(profile.min_at_m, 2)) == (9.4, 1.1)


def test_one_overconfident_reading_does_not_outvote_readings_that_agree() -> None:
    """A lone thin reading that claims a fifth of the others' sigma (a range locked onto the wrong strand pitch in a
    gust, seen in the gusts-30m shaft: 6.7 mm among 7.8-8.5 mm) disagrees with them far beyond what any of their
    sigmas allow: the weights even out and the median stays with the three that agree."""
    site = EvidenceSite((0, 0, 10, 8), 0.0, 10.0, 1.0)
    readings = [DiameterReading(1.0 + i / 20, mm, i, site, sigma)
                for i, (mm, sigma) in enumerate([(10.0, 0.5), (10.1, 0.5), (9.9, 0.5), (8.4, 0.1)])]
    assert weighted_median_mm(readings) == 9.9
    assert diameter_profile(readings, lay_m=0.0).min_mm == 9.9


def test_the_smallest_diameter_and_an_undersize_finding_hold_over_a_lay_length() -> None:
    """One profile point dipping across the discard line (9.0 mm among 10 mm points 5 cm apart) is the readings'
    noise at the line: in a 9-flight campaign over issue 10's shafts, 10 of the 13 false under-size findings
    spanned less than a lay (the true ones 0.75 m or more). A stretch thin over a lay length (65 mm: three
    points) is the rope's minimum and a finding."""
    site = EvidenceSite((0, 0, 10, 8), 0.0, 10.0, 1.0)
    heights = [round(1.0 + 0.05 * i, 2) for i in range(16)]

    def profile_and_readings(thin_m: tuple[float, float]) -> tuple[DiameterProfile, list[DiameterReading]]:
        points = tuple((h, 9.0 if thin_m[0] <= h <= thin_m[1] else 10.0) for h in heights)
        return DiameterProfile(10.0, points=points), [DiameterReading(h, mm, seq, site) for seq, (h, mm) in enumerate(points)]

    for thin_m, held_mm, spans_m in [((1.2, 1.2), 10.0, []), ((1.2, 1.25), 10.0, []), ((1.4, 1.5), 9.0, [(1.4, 1.5)])]:
        profile, readings = profile_and_readings(thin_m)
        assert held_minimum(profile.points, 0.065)[1] == held_mm
        found = undersize_findings(0, readings, profile, 9.4, 10.0, merge_gap_m=0.3, min_frames=2, lay_m=0.065)
        assert [(f.from_m, f.to_m) for f in found] == spans_m
    assert held_minimum(profile_and_readings((1.2, 1.2))[0].points, 0.0) == (1.2, 9.0)  # any point is a stretch
    assert held_minimum(((1.0, 9.0), (1.3, 9.0)), 0.065) is None  # readings 10 cm either side do not meet: no stretch
    dips = tuple((h, 9.0 if h in (1.2, 1.3) else 10.0) for h in heights)  # two lone dips, a point back at 10 mm between
    found = undersize_findings(0, [DiameterReading(h, mm, seq, site) for seq, (h, mm) in enumerate(dips)], DiameterProfile(10.0, points=dips),
                               9.4, 10.0, merge_gap_m=0.3, min_frames=2, lay_m=0.065)
    assert held_minimum(dips, 0.065)[1] == 10.0 and found == []  # the findings and the rope's minimum agree


@pytest.mark.parametrize("thin_mm, sigma_mm, found", [(9.35, 0.5, False), (9.0, 0.5, True), (9.35, 0.1, True)])
def test_a_stretch_just_under_the_line_is_a_finding_only_beyond_its_readings_uncertainty(thin_mm: float, sigma_mm: float,
                                                                                        found: bool) -> None:
    """30 cm of a 10 mm rope read 9.35 mm by 16 frames of sigma 0.5 mm: 0.05 mm under the 9.4 mm line, within the
    median's standard error (0.16 mm), as the two false findings of a 12-seed campaign were. Read 9.0 mm, or
    9.35 mm by frames five times as sure, it is a finding."""
    site = EvidenceSite((0, 0, 10, 8), 0.0, 10.0, 1.0)
    heights = [round(1.0 + 0.02 * i, 2) for i in range(51)]
    readings = [DiameterReading(h, thin_mm if 1.3 <= h <= 1.6 else 10.0, seq, site, sigma_mm if 1.3 <= h <= 1.6 else 0.5)
                for seq, h in enumerate(heights)]
    profile = diameter_profile(readings, lay_m=0.065)
    assert profile.min_mm == thin_mm  # the profile itself is under the line in every case
    within = [r for r in readings if 1.3 <= r.height_m <= 1.6]
    assert median_sigma_mm(within) == pytest.approx((math.pi / 2 / (len(within) / sigma_mm ** 2)) ** 0.5)
    findings = undersize_findings(0, readings, profile, 9.4, 10.0, merge_gap_m=0.3, min_frames=2, lay_m=0.065)
    assert [(f.from_m, f.to_m) for f in findings] == ([(pytest.approx(1.3, abs=0.06), pytest.approx(1.6, abs=0.06))] if found else [])


@pytest.mark.parametrize("wander_mm, found", [(0.05, True), (0.4, False)])
def test_a_dip_is_a_finding_only_beyond_the_profiles_own_wander_along_the_rope(wander_mm: float, found: bool) -> None:
    """30 cm of a 10 mm rope read 9.25 mm by frames sure to 0.3 mm: 0.15 mm under the 9.4 mm line, beyond the
    median's standard error (0.1 mm). Along a rope read steadily (+-0.05 mm) that is a thin section; along one
    whose profile wanders +-0.4 mm elsewhere (errors that repeat from frame to frame, as a narrow rope's edges
    placed by its shading: seed 84 of the demo campaign) it is within what the readings do anyway."""
    site = EvidenceSite((0, 0, 10, 8), 0.0, 10.0, 1.0)
    heights = [round(0.02 * i, 2) for i in range(301)]
    readings = [DiameterReading(h, 9.25 if 1.3 <= h <= 1.6 else 10.0 + wander_mm * math.sin(2 * math.pi * h), seq, site, 0.3)
                for seq, h in enumerate(heights)]
    profile = diameter_profile(readings, lay_m=0.065)
    assert profile_wander_mm(profile.points) == pytest.approx(1.4826 * wander_mm * math.sin(math.pi / 4), rel=0.15)
    within = [r for r in readings if 1.3 <= r.height_m <= 1.6]
    assert 9.25 + median_sigma_mm(within) < 9.4  # its own standard error alone would make it a finding
    findings = undersize_findings(0, readings, profile, 9.4, 10.0, merge_gap_m=0.3, min_frames=2, lay_m=0.065)
    assert [(f.from_m, f.to_m) for f in findings] == ([(pytest.approx(1.3, abs=0.06), pytest.approx(1.6, abs=0.06))] if found else [])


def test_readings_alike_split_evenly_have_the_mean_of_the_middle_two_as_median_not_the_thinner() -> None:
    site = EvidenceSite((0, 0, 10, 8), 0.0, 10.0, 1.0)
    readings = [DiameterReading(1.0, mm, seq, site) for seq, mm in enumerate([10.8, 9.0, 10.6, 9.2])]
    assert weighted_median_mm(readings) == pytest.approx(float(np.median([10.8, 9.0, 10.6, 9.2])))


def test_frames_are_chosen_by_quality_inside_the_envelope_not_by_closeness() -> None:
    """At one height the closest frame (10 cm, its ropes smeared) loses to a sharp one at 24 cm, and at the
    next height a frame with two ropes inside the envelope beats one with one."""
    envelope = TrustEnvelope(distance_cm=(15.0, 40.0), max_edge_blur_px=4.0)

    def record(video_index: int, height_m: float, distance_cm: float, ropes: list[RopeDetection]) -> dict:
        return {"video_index": video_index, "height_m": height_m, "distance_cm": distance_cm, "detections": [detection_dict(d) for d in ropes]}

    records = [record(0, 1.00, 10.0, [detection(100, 130, 7.0)]), record(1, 1.004, 24.0, [detection(110, 125, 2.0)]),
               record(2, 1.50, 26.0, [detection(100, 112, 2.0)]), record(3, 1.502, 27.0, [detection(100, 112, 2.0), detection(150, 162, 3.0)])]
    sampler = HeightSampler(records, 0.02, CAMERA, envelope)
    assert [sampler(r) for r in records] == [False, True, False, True]
    assert frame_quality(records[1], envelope, CAMERA) > frame_quality(records[0], envelope, CAMERA)
    # without an envelope, of two frames as sharp the closer one wins, as before
    alike = [record(0, 1.00, 18.0, [detection(100, 120, 2.0)]), record(1, 1.004, 24.0, [detection(110, 125, 2.0)])]
    assert [HeightSampler(alike, 0.02, CAMERA)(r) for r in alike] == [True, False]


def test_a_detection_keeps_its_edge_blur_through_the_flight_record() -> None:
    assert detection_from_dict(detection_dict(detection(10, 20, 5.0))).edge_blur_px == 5.0
    assert detection_from_dict({k: v for k, v in detection_dict(detection(10, 20)).items() if k != "edge_blur_px"}).edge_blur_px is None


@pytest.mark.parametrize("ropes, told", [
    ({"count": 4}, (None, None)),
    ({"count": 4, "lay_length_mm": 72}, (72.0, None)),
    ({"count": 4, "lay_length_mm": 72, "strands": 6}, (72.0, 6)),
])
def test_perception_is_told_the_lay_and_strands_only_where_the_mission_states_them(ropes: dict, told: tuple) -> None:
    mission = Mission.model_validate({"mission": "m", "building": {"rope_length_m": 10}, "stages": [{"name": "takeoff"}], "ropes": ropes})
    geometry = rope_geometry(mission.ropes)
    assert (geometry.lay_length_mm, geometry.strands) == told
    assert mission.ropes.lay_length_mm == (told[0] or 65.0)  # the simulator still draws the file's default


def narrow_rope_readings(thin_m: tuple[float, float] | None, seed: int = 3) -> list[DiameterReading]:
    """12 m of a 10 mm rope filmed too narrow to gauge, one reading per 2 cm: every reading 6 % thin (its edges
    placed inward by the shading), scattered 3 % and stating 9 % (campaign seed 120's 5.6 px ropes: 6 % thin,
    2 % scatter about their running median, 9 % stated), and ``thin_m`` 10 % thinner than the rest."""
    rng = np.random.default_rng(seed)
    site = EvidenceSite((0, 0, 6, 8), 0.0, 6.0, 1.0)
    readings = []
    for seq, h in enumerate(np.arange(0.0, 12.0, 0.02)):
        loss = 0.10 if thin_m is not None and thin_m[0] <= h <= thin_m[1] else 0.0
        mm = 10.0 * 0.94 * (1 - loss) * (1 + 0.03 * rng.standard_normal())
        readings.append(DiameterReading(round(float(h), 2), mm, seq, site, 0.09 * mm))
    return readings


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_a_rope_too_narrow_to_gauge_shows_a_thin_section_against_the_rope_either_side(seed: int) -> None:
    """Read 6 % thin all along, the rope's profile would be under the 9.4 mm line everywhere: against its own
    readings 0.6 to 3 m either side, only the 10 % thin metre is, found at its height, to be measured by hand."""
    ungauged = DiameterProfile()  # nothing gauged it
    found = local_thinning_findings(0, narrow_rope_readings((6.0, 7.0), seed), ungauged, 9.4, 10.0, merge_gap_m=0.3,
                                    min_frames=2, lay_m=0.065, rope_length_m=12.0)
    assert [(f.kind, f.local, f.verdict) for f in found] == [("undersize", True, "monitor")]
    assert found[0].from_m == pytest.approx(6.0, abs=0.15) and found[0].to_m == pytest.approx(7.0, abs=0.15)
    assert found[0].severity == pytest.approx(0.10, abs=0.03)
    assert local_thinning_findings(0, narrow_rope_readings(None, seed), ungauged, 9.4, 10.0, merge_gap_m=0.3, min_frames=2,
                                   lay_m=0.065, rope_length_m=12.0) == []  # read thin all along: no section is


def two_pass_readings(descent_only_m: tuple[float, float], thin_m: tuple[float, float] | None) -> list[DiameterReading]:
    """``narrow_rope_readings`` as two passes saw them (campaign seed 136's outer rope): 15 % of them, and all
    of ``descent_only_m``, from the descent, 16 degrees off the camera's axis and reading 10 % under the climb's
    frames at 28 degrees."""
    rng = np.random.default_rng(7)
    readings = []
    for r in narrow_rope_readings(thin_m):
        descent = descent_only_m[0] <= r.height_m <= descent_only_m[1] or rng.random() < 0.15
        readings.append(dataclasses.replace(r, diameter_mm=r.diameter_mm * (0.9 if descent else 1.0),
                                            bearing_deg=16.0 if descent else 28.0, nominal_px=5.5))
    return readings


def test_a_reading_error_that_follows_the_view_is_not_a_thin_section() -> None:
    """Where the inspection's frames of a height all came from the pass that reads the rope thinner, the rope is
    not thin there; a true 10 % section is still found among readings of both passes."""
    args = dict(merge_gap_m=0.3, min_frames=2, lay_m=0.065, rope_length_m=12.0)
    assert local_thinning_findings(0, two_pass_readings((5.9, 6.3), None), DiameterProfile(), 9.4, 10.0, **args) == []
    found = local_thinning_findings(0, two_pass_readings((5.9, 6.3), (8.0, 9.0)), DiameterProfile(), 9.4, 10.0, **args)
    assert [(round(f.from_m), round(f.to_m)) for f in found] == [(8, 9)]


def test_a_plugins_zero_or_nan_diameter_is_left_out_of_the_view_fit() -> None:
    readings = two_pass_readings((5.9, 6.3), None)
    readings[10] = dataclasses.replace(readings[10], diameter_mm=0.0)
    readings[20] = dataclasses.replace(readings[20], diameter_mm=float("nan"))
    corrected = view_error_removed(readings)
    assert corrected[10].diameter_mm == 0.0 and math.isnan(corrected[20].diameter_mm)
    others = [r for i, r in enumerate(corrected) if i not in (10, 20)]
    assert all(math.isfinite(r.diameter_mm) for r in others)
    descent, climb = ([r.diameter_mm for r in others if r.bearing_deg == b] for b in (16.0, 28.0))
    assert np.median(descent) == pytest.approx(np.median(climb), rel=0.02)  # the passes' 10 % fitted out


def test_a_local_thinning_must_hold_over_three_lays() -> None:
    """Loose readings' errors repeat over the frames a disturbance lasts: 12 cm read thin (two lays of 6.5 cm)
    is not a thin section found against the rope either side; 20 cm is."""
    args = dict(merge_gap_m=0.3, min_frames=2, lay_m=0.065, rope_length_m=12.0)
    assert local_thinning_findings(0, narrow_rope_readings((6.0, 6.12)), DiameterProfile(), 9.4, 10.0, **args) == []
    assert len(local_thinning_findings(0, narrow_rope_readings((6.0, 6.22)), DiameterProfile(), 9.4, 10.0, **args)) == 1


def test_a_rope_is_judged_thin_only_against_readings_on_both_sides_of_it() -> None:
    """Campaign seed 136: the last 20 cm of a rope filmed, in the landing with the pit floor behind, read 8 % under
    the rope above it. With no rope filmed below it to compare with, a stretch there is not a thin section."""
    assert local_thinning_findings(0, narrow_rope_readings((0.0, 0.25)), DiameterProfile(), 9.4, 10.0, merge_gap_m=0.3,
                                   min_frames=2, lay_m=0.065, rope_length_m=12.0) == []


def test_a_section_gauged_over_part_of_its_length_is_one_finding() -> None:
    site = EvidenceSite((0, 0, 10, 8), 0.0, 10.0, 1.0)
    gauged = Finding(3, "undersize", 12.46, 12.61, 0.127, 5, 1, site, verdict="replace")
    local = Finding(3, "undersize", 11.75, 12.8, 0.11, 48, 2, site, verdict="monitor", local=True)
    elsewhere = dataclasses.replace(local, from_m=30.0, to_m=31.0)
    joined = one_finding_per_section([gauged], [local, elsewhere])
    assert [(f.from_m, f.to_m, f.verdict, f.local) for f in joined] == [(11.75, 12.8, "replace", False), (30.0, 31.0, "monitor", True)]
    assert joined[0].severity == 0.127  # the measured loss


def test_a_local_thinning_is_not_reported_where_the_rope_was_gauged() -> None:
    """Where the trusted readings gauge the rope, they alone judge its diameter (and report a thin section in mm)."""
    site = EvidenceSite((0, 0, 10, 8), 0.0, 10.0, 1.0)
    gauged = diameter_profile([DiameterReading(round(0.02 * i, 2), 10.0, i, site, 0.3) for i in range(600)], lay_m=0.065)
    assert local_thinning_findings(0, narrow_rope_readings((6.0, 7.0)), gauged, 9.4, 10.0, merge_gap_m=0.3, min_frames=2,
                                   lay_m=0.065, rope_length_m=12.0) == []


def test_a_reading_looser_than_the_envelope_allows_does_not_gauge_the_rope() -> None:
    envelope = TrustEnvelope(max_relative_sigma=0.08)
    assert envelope.gauges(Reading(10.0, 0.7)) and not envelope.gauges(Reading(10.0, 0.9))
    assert envelope.gauges(Reading(10.0, None)) and TrustEnvelope().gauges(Reading(10.0, 5.0))
    assert overlap(envelope, TrustEnvelope(max_relative_sigma=0.05)).max_relative_sigma == 0.05


def test_the_inspection_gauges_with_tight_readings_and_keeps_loose_ones_apart() -> None:
    """Readings of ropes that a 10 mm rope's width at their distance puts under the envelope's 6.5 px (5.4 px at
    40 cm), and one stated 12 % loose, do not gauge their ropes; they are kept to compare with the same rope
    either side. Tight readings at 30 cm (7.1 px) gauge, the one of a rope seen 5 px wide there too: a thin
    section must not take its own readings out of the envelope (campaign seeds 121, 122 and 152: 10 % sections
    on ropes gauged either side read under 6.5 px, went ungauged, and were missed). Beyond the range: dropped."""
    sigmas_mm = {5: 0.3, 10: 1.2, 12: 0.3}
    collector = _Collector(CAMERA, 10.0, [], lambda frame, rope, cm, ropes: Reading(10.0, sigmas_mm[round(rope.width_px)]), set(),
                           TrustEnvelope(distance_cm=(10.0, 40.0), min_width_px=6.5, max_relative_sigma=0.08))
    ropes = [dataclasses.replace(detection(x, x + w), index=i) for i, (x, w) in enumerate([(50, 5), (100, 10), (200, 12)])]
    image = np.zeros((240, 320, 3), np.uint8)
    for seq, distance_cm in enumerate([30.0, 40.0, 45.0]):
        collector.add_frame({"height_m": 2.0, "distance_cm": distance_cm, "detections": [detection_dict(d) for d in ropes],
                             "t_s": float(seq), "seq": seq}, image)
    assert {rope: len(r) for rope, r in collector.diameters.items() if r} == {0: 1, 2: 1}
    assert {rope: len(r) for rope, r in collector.loose_diameters.items() if r} == {0: 1, 1: 2, 2: 1}
