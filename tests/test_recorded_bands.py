"""Post-flight, the default plugin finds a frame's ropes where the flight recorded them (``plugins.default.recorded``)
instead of searching the whole view: on rendered frames those bands are the search's, and a recorded rope that is
not where it was recorded is never measured there."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from mission.host.manager import load_plugins
from mission.host.pipeline import Pipeline
from mission.types import Frame, RopeDetection
from plugins.default import analysis
from plugins.default.options import settings_for
from plugins.default.profiles import brightest_channel_u8
from plugins.default.recognition import detection_of, find_rope_bands
from plugins.default.recorded import recorded_bands
from test_default_plugins import CAMERA, make_mission, render

EDGE_TOLERANCE_PX = 1e-6
"""How far an edge found on a recorded rope may lie from the search's: nowhere, the lines and the crops are the search's."""


@pytest.fixture(scope="module")
def pipeline() -> Pipeline:
    return Pipeline.from_mission(load_plugins(), make_mission(count=4))


def fresh(frame: Frame) -> Frame:
    """The same pixels as a new frame, as a later inspection decodes them (no analysis of it kept)."""
    return Frame(frame.image.copy(), frame.time_s, frame.seq, frame.intrinsics)


def recorded_of(frame: Frame, pipeline: Pipeline) -> list[RopeDetection]:
    """What a flight records of ``frame``: the search's ropes, numbered left to right."""
    settings = settings_for(pipeline.diameter_options, pipeline.ropes)
    bands = find_rope_bands(frame, brightest_channel_u8(frame.image), settings)
    return [replace(detection_of(band, CAMERA), index=i) for i, band in enumerate(bands)]


@pytest.mark.parametrize("distance_m, camera_x_m, roll_rad", [(0.2, 0.004, 0.0), (0.3, 0.004, 0.05), (0.25, 0.03, -0.1)])
def test_bands_along_the_recorded_ropes_are_the_searchs(pipeline: Pipeline, distance_m: float, camera_x_m: float,
                                                        roll_rad: float) -> None:
    frame, _labels = render(make_mission(count=4), distance_m, camera_x_m=camera_x_m, roll_rad=roll_rad)
    settings = settings_for(pipeline.diameter_options, pipeline.ropes)
    gray = brightest_channel_u8(frame.image)
    searched = find_rope_bands(frame, gray, settings)
    recorded = recorded_of(frame, pipeline)
    found = recorded_bands(frame, gray, recorded, settings)
    assert len(searched) == 4 and found is not None and len(found) == 4
    for mine, theirs in zip(found, searched):
        assert mine.left_px == pytest.approx(theirs.left_px, abs=EDGE_TOLERANCE_PX)
        assert mine.right_px == pytest.approx(theirs.right_px, abs=EDGE_TOLERANCE_PX)
        assert mine.polarity == theirs.polarity
        assert (mine.texture.period_px is None) == (theirs.texture.period_px is None)
        if theirs.texture.period_px is not None:
            assert mine.texture.period_px == pytest.approx(theirs.texture.period_px, rel=1e-9)


def test_a_rope_the_flight_did_not_record_at_a_side_is_found_too(pipeline: Pipeline) -> None:
    """Tracking, the flight records the ropes it tracks: one that came into view at a side since its last search
    is a neighbour all the same (ranging, the wire detector's margin), as the search finds it."""
    frame, _labels = render(make_mission(count=4), 0.3, camera_x_m=0.004, roll_rad=0.05)
    settings = settings_for(pipeline.diameter_options, pipeline.ropes)
    gray = brightest_channel_u8(frame.image)
    searched = find_rope_bands(frame, gray, settings)
    found = recorded_bands(frame, gray, recorded_of(frame, pipeline)[1:], settings)
    assert found is not None and [b.left_px for b in found] == [b.left_px for b in searched]


def test_the_hooks_told_the_recorded_ropes_read_what_a_search_reads_without_searching(
        pipeline: Pipeline, monkeypatch: pytest.MonkeyPatch) -> None:
    frame, _labels = render(make_mission(count=4), 0.25, camera_x_m=0.004, roll_rad=0.03)
    recorded = recorded_of(frame, pipeline)
    searched = fresh(frame)
    by_search = [(pipeline.diameter_mm(searched, d, None), [x.kind for x in pipeline.defects(searched, d, None)]) for d in recorded]
    monkeypatch.setattr(analysis, "find_rope_bands", _no_search)
    told = fresh(frame)
    by_record = [(pipeline.diameter_mm(told, d, None, recorded), [x.kind for x in pipeline.defects(told, d, None, recorded)])
                 for d in recorded]
    assert all(diameter is not None for diameter, _kinds in by_search)
    assert by_record == [(pytest.approx(diameter, rel=1e-9), kinds) for diameter, kinds in by_search]


def _no_search(*_args: object) -> list:
    raise AssertionError("the whole view was searched")


def test_a_recorded_rope_not_where_it_was_recorded_sends_back_to_the_search(pipeline: Pipeline,
                                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    frame, _labels = render(make_mission(count=4), 0.25, camera_x_m=0.004)
    settings = settings_for(pipeline.diameter_options, pipeline.ropes)
    gray = brightest_channel_u8(frame.image)
    recorded = recorded_of(frame, pipeline)
    gap_px = recorded[1].center_x_px - recorded[0].center_x_px
    moved = recorded[:3] + [replace(recorded[3], center_x_px=recorded[3].center_x_px + gap_px / 2,
                                    left_px=recorded[3].left_px + gap_px / 2, right_px=recorded[3].right_px + gap_px / 2)]
    assert recorded_bands(frame, gray, moved, settings) is None  # the wall between ropes: no rope along that line
    nudged = recorded[:3] + [replace(recorded[3], center_x_px=recorded[3].center_x_px + recorded[3].width_px,
                                     left_px=recorded[3].left_px + recorded[3].width_px,
                                     right_px=recorded[3].right_px + recorded[3].width_px)]
    assert recorded_bands(frame, gray, nudged, settings) is None  # a rope found there, but off the recorded axis
    # through the hooks: the view is searched, its ropes are measured, and nothing where the record wrongly put rope 3
    searches = []
    monkeypatch.setattr(analysis, "find_rope_bands", lambda *args: searches.append(args[0].seq) or find_rope_bands(*args))
    assert pipeline.diameter_mm(fresh(frame), moved[3], None, moved) is None and searches
    assert pipeline.defects(fresh(frame), moved[3], None, moved) == []
    kept = pipeline.diameter_mm(fresh(frame), moved[0], None, moved)
    assert kept == pytest.approx(pipeline.diameter_mm(fresh(frame), recorded[0], None), rel=1e-9)


def test_no_record_of_the_frame_means_a_search(pipeline: Pipeline) -> None:
    frame, _labels = render(make_mission(count=4), 0.25, camera_x_m=0.004)
    settings = settings_for(pipeline.diameter_options, pipeline.ropes)
    assert recorded_bands(frame, brightest_channel_u8(frame.image), [], settings) is None
    recorded = recorded_of(frame, pipeline)
    assert pipeline.diameter_mm(fresh(frame), recorded[1], None, []) == pytest.approx(
        pipeline.diameter_mm(fresh(frame), recorded[1], None), rel=1e-9)


def test_a_band_spanning_two_recorded_ropes_is_neither(pipeline: Pipeline) -> None:
    """A recorded rope is measured only on a band that can be it (``recorded.found_as_recorded``). A whole-view
    search of a view leaning 18 degrees found one 81 px band over two 12 px ropes (campaign seed 481); matched to
    whichever band's axis lay within half the *band's* width, both ropes had the same broken wires read off it."""
    frame, _labels = render(make_mission(count=4), 0.25, camera_x_m=0.004)
    settings = settings_for(pipeline.diameter_options, pipeline.ropes)
    gray = brightest_channel_u8(frame.image)
    bands = find_rope_bands(frame, gray, settings)
    recorded = recorded_of(frame, pipeline)
    found = analysis.FrameAnalysis(settings, tuple(bands), tuple(None for _ in bands), gray)
    assert [found.band_of(d) for d in recorded] == list(range(len(bands)))
    left, right = bands[1], bands[2]
    spanning = replace(left, right_px=right.right_px, center_px=(left.left_px + right.right_px) / 2)
    wide = analysis.FrameAnalysis(settings, (bands[0], spanning, bands[3]), (None, None, None), gray)
    assert [wide.band_of(d) for d in recorded] == [0, None, None, 2]
