"""Verdicts by the lift-rope discard criteria: diameter, broken wires per 6 d and 30 d (ISO 4309), extent rules,
coverage, and the headline that states the action."""

import pytest

from mission.load.mission_file import Construction
from mission.types import ExtentRule
from mission.post_flight.verdicts import (
    MONITOR, NOT_INSPECTED, OK, REPLACE, BrokenWireCount, Reason, WireSighting,
    broken_wire_reason, combine, count_broken_wires, diameter_reason, extent_reason, headline, iso_4309_limits,
    spans_text, unseen_spans_m,
)


@pytest.mark.parametrize(("construction", "per_6d", "per_30d"), [
    ("6x7", 2, 4),            # n = 42: category 01
    ("8x19 Seale", 5, 10),    # n = 152, Seale of 19 wires: two categories above 06, so 04
    ("8x19S", 5, 10),
    ("6x19 Seale", 3, 6),     # n = 114 -> 04, Seale -> 02
    ("8x19 Filler", 6, 13),   # n = 152 -> 06
    ("6x36 WS", 9, 18),       # n = 216 -> 09
])
def test_iso_4309_limits_follow_the_rope_category(construction, per_6d, per_30d):
    limits = iso_4309_limits(Construction.parse(construction))
    assert (limits.per_6d, limits.per_30d) == (per_6d, per_30d)
    assert "ISO 4309" in limits.source


def test_lang_lay_halves_the_numbers_and_big_ropes_use_a_fraction_of_n():
    assert (iso_4309_limits(Construction.parse("8x19 Filler"), lang_lay=True).per_6d) == 3
    huge = iso_4309_limits(Construction.parse("8x50"))  # n = 400: 0.04 n and 0.08 n
    assert (huge.per_6d, huge.per_30d) == (16, 32)


@pytest.mark.parametrize("bad", ["nineteen", "x19", "1x19", "8x1"])
def test_a_construction_that_is_not_strands_by_wires_is_refused(bad):
    with pytest.raises(ValueError, match="construction"):
        Construction.parse(bad)


def test_broken_wires_are_counted_once_however_many_frames_see_them():
    d_m = 0.01
    # three wires at 2.00, 2.02 and 2.04 m, each seen in 5 frames; one stray stroke at 5 m in one frame
    sightings = [WireSighting(h, seq) for seq in range(5) for h in (2.001, 2.021, 2.041)] + [WireSighting(5.0, 99)]
    count = count_broken_wires(sightings, d_m, min_frames=2)
    assert count.per_6d == 3 and count.per_30d == 3
    assert count.per_6d_from_m == pytest.approx(2.0)


def test_wires_further_apart_than_6d_count_towards_30d_only():
    sightings = [WireSighting(h, seq) for seq in range(4) for h in (1.005, 1.105, 1.205)]
    count = count_broken_wires(sightings, 0.01, min_frames=2)
    assert (count.per_6d, count.per_30d) == (1, 3)


def test_broken_wire_verdicts_at_and_below_the_limits():
    limits = iso_4309_limits(Construction.parse("8x19 Seale"))  # 5 in 6 d, 10 in 30 d
    assert broken_wire_reason(BrokenWireCount(5, 2.0, 5, 2.0), limits).verdict == REPLACE
    assert broken_wire_reason(BrokenWireCount(3, 2.0, 10, 1.9), limits).verdict == REPLACE
    assert broken_wire_reason(BrokenWireCount(2, 2.0, 4, 1.9), limits).verdict == MONITOR
    assert broken_wire_reason(BrokenWireCount(), limits).verdict == OK


def test_diameter_is_judged_against_the_reference_with_the_rule_named():
    assert diameter_reason(9.39, 6.5, 10, 10, 3, 6).verdict == REPLACE
    assert diameter_reason(9.65, 6.5, 10, 10, 3, 6).verdict == MONITOR
    assert diameter_reason(9.9, 6.5, 10, 10, 3, 6).verdict == OK
    reason = diameter_reason(8.77, 3.2, 10, 10, 3, 6)
    assert reason.verdict == REPLACE and "8.77 mm" in reason.text and "12.3 %" in reason.text and "EN 12385-5" in reason.text
    unmeasured = diameter_reason(None, None, 10, 10, 3, 6)  # seen, never measured: not signed off as ok
    assert unmeasured.verdict == MONITOR and "not measured" in unmeasured.text


def test_a_minimum_past_the_line_that_its_uncertainty_reaches_back_over_asks_to_monitor_not_replace():
    """A campaign flight's rope held 10.94 mm over a lay against a 10.97 mm discard line, and no under-size
    finding (its readings' standard error reached back over the line): the rope is to be measured by hand, not
    discarded on noise, and the report says why."""
    noise = diameter_reason(9.39, 6.5, 10, 10, 3, 6, significant=False)
    assert noise.verdict == MONITOR and "within its readings' uncertainty of the discard line" in noise.text
    assert diameter_reason(9.39, 6.5, 10, 10, 3, 6, significant=True).verdict == REPLACE
    assert diameter_reason(9.9, 6.5, 10, 10, 3, 6, significant=False).verdict == OK


def test_extent_rules_monitor_a_light_patch_and_replace_a_heavy_long_one():
    rule = ExtentRule(monitor_severity=0.0, replace_severity=0.5, replace_extent_d=6)
    assert extent_reason("rust", 0.8, 4.0, 4.4, rule, 10).verdict == REPLACE
    assert extent_reason("rust", 0.8, 4.0, 4.03, rule, 10).verdict == MONITOR  # 3 d is short of 6 d
    assert extent_reason("rust", 0.3, 4.0, 5.0, rule, 10).verdict == MONITOR
    assert ExtentRule(monitor_severity=0.4).judge(0.2, 1.0, 10) == OK


def test_rope_nobody_saw_is_never_ok():
    unseen = unseen_spans_m([(0.0, 9.0)], 12.0)
    assert unseen == [(9.0, 12.0)]
    verdict = combine([Reason(OK, "diameter", "fine")], unseen)
    assert verdict.verdict == NOT_INSPECTED and verdict.text == "not inspected over 9.0 to 12.0 m"
    assert combine([Reason(REPLACE, "diameter", "thin")], unseen).verdict == REPLACE


def test_tiny_gaps_between_views_are_not_unseen_rope():
    assert unseen_spans_m([(-0.1, 5.0), (5.005, 12.2)], 12.0) == []
    assert unseen_spans_m([], 12.0) == [(0.0, 12.0)]


def test_the_headline_states_the_action():
    partly = (1, NOT_INSPECTED, [(29.9, 40.0)])
    assert headline([partly, (2, REPLACE, []), (3, REPLACE, []), (4, REPLACE, [])], 40.0) == \
        "Replace ropes 2, 3 and 4; rope 1 not inspected above 29.9 m"
    assert headline([(1, OK, []), (2, OK, [])], 12.0) == "All 2 ropes ok"
    assert headline([(1, OK, []), (2, MONITOR, [])], 12.0) == "Monitor rope 2; rope 1 ok"
    assert headline([(1, NOT_INSPECTED, [(0.0, 12.0)])], 12.0) == "Rope 1 not inspected over its whole length"


def test_a_short_span_is_written_with_the_decimals_that_show_it():
    assert spans_text([(36.10, 36.13), (43.3, 43.4)]) == "over 36.10 to 36.13 m and over 43.3 to 43.4 m"
    assert spans_text([(0.0, 2.0), (9.0, 12.0)], 12.0) == "below 2.0 m and above 9.0 m"
