"""The ``landing_doors`` stage: its parameters, and a flight that stops at a door."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

import ropescout_example_plugin
from mission.testing import small_shaft
from ropescout_example_plugin.doors import LandingDoorsParams


def test_door_heights_must_be_given_and_above_the_take_off_point() -> None:
    assert LandingDoorsParams(heights_m=[3.0, 1.5]).hold_s == 2.0
    for bad in ({}, {"heights_m": []}, {"heights_m": [-1.0]}, {"heights_m": [2.0], "doors": 2}):
        with pytest.raises(ValidationError):
            LandingDoorsParams.model_validate(bad)


def test_the_drone_holds_at_each_door_and_the_report_says_so(fly_mission) -> None:  # type: ignore[no-untyped-def]
    stages = small_shaft()["stages"]
    stages.insert(3, {"landing_doors": {"heights_m": [1.5, 2.5], "hold_s": 1.0}})
    exit_code, report, _ = fly_mission(small_shaft(stages=stages), plugins={"example": ropescout_example_plugin})
    doors = [event["what"] for event in report["events"] if event["what"].startswith("landing door")]
    assert exit_code == 0
    assert [what.split(":")[0] for what in doors] == ["landing door at 2.5 m", "landing door at 1.5 m"]
