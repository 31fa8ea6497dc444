"""A simulated flight does not depend on how busy the machine is: the same seed flies the same flight when a
perception call takes longer than ``safety.perception_timeout_s`` of wall time (what a loaded machine does to
an ordinary frame), and the simulator's injected ``plugin_hang`` costs the same frames either way."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Generator

import pytest
import yaml

from mission import hookimpl
from mission.flight.executive import Flight
from mission.flight.perception import WALL_BACKSTOP_S
from mission.host.catalogue import plugin_catalogue
from mission.host.manager import load_plugins
from mission.load.loader import load_mission_text

MISSION = {
    "mission": "load", "building": {"rope_length_m": 3}, "ropes": {"count": 3},
    "stages": ["takeoff", "acquire_rope", "track_up", "land", "inspect"],
    "sim": {"seed": 5,
            "defects": [{"rope": 2, "kind": "rust", "from_m": 1.5, "to_m": 1.8, "severity": 0.8}],
            "faults": [{"kind": "plugin_hang", "at_s": 8, "duration_s": 0.5, "magnitude": 1.0}]},
}
SLOW_FRAMES = {40, 41, 200}
"""Frames whose recognition takes 0.7 s of wall time in the slowed flight: during the acquisition and the climb."""


class SlowOnTheWallClock:
    """A hook wrapper that makes recognition take 0.7 s of wall time on ``SLOW_FRAMES``, past the 0.5 s limit."""

    @hookimpl(wrapper=True)
    def ropescout_recognise_ropes(self, frame) -> Generator[None, list | None, list | None]:  # type: ignore[no-untyped-def]
        if frame.seq in SLOW_FRAMES:
            time.sleep(0.7)
        return (yield)


def flown(flight_dir: Path, slowed: bool, realtime: bool = False) -> Flight:
    pm = load_plugins()
    if slowed:
        pm.register(SlowOnTheWallClock(), name="slow on the wall clock")
    loaded = load_mission_text(yaml.safe_dump(MISSION), Path("load.yaml"), plugin_catalogue(pm))
    return Flight(loaded.mission, loaded.text, pm, flight_dir, realtime=realtime, history=False)


def findings(report: dict) -> list[tuple]:
    return [(rope["number"], rope["verdict"], [(d["kind"], round(d["from_m"], 3), round(d["to_m"], 3)) for d in rope["defects"]])
            for rope in report["ropes"]]


@pytest.mark.slow
def test_a_seed_flies_the_same_flight_when_perception_is_slow_on_the_wall_clock(tmp_path: Path) -> None:
    quiet = flown(tmp_path / "quiet", slowed=False).run()
    busy = flown(tmp_path / "busy", slowed=True).run()
    assert busy.report["outcome"] == quiet.report["outcome"] == "complete"
    ticks = [len((result.flight_dir / "telemetry.jsonl").read_text().splitlines()) for result in (quiet, busy)]
    assert ticks[0] == ticks[1]
    assert findings(busy.report) == findings(quiet.report) and ("rust" in str(findings(quiet.report)))
    assert busy.report["events"] == quiet.report["events"]
    assert (busy.flight_dir / "detections.jsonl").read_text() == (quiet.flight_dir / "detections.jsonl").read_text()
    hang = [e["what"] for e in quiet.report["events"] if e["what"].startswith("perception:")]
    assert len(hang) == 2 and "did not answer within 0.5 s" in hang[0]  # the injected hang, given up on simulated time
    assert "took longer than 0.5 s on 1 frames, 18 frames skipped" in hang[1]  # 1 s of an 18 fps camera


@pytest.mark.parametrize(("realtime", "wall_backstop_s"), [(False, WALL_BACKSTOP_S), (True, None)])
def test_only_a_simulated_flight_not_paced_to_the_wall_clock_judges_perception_on_simulated_time(
    tmp_path: Path, realtime: bool, wall_backstop_s: float | None,
) -> None:
    """With --realtime the mission's limit stays wall time (None: no backstop), as on a real drone."""
    flight = flown(tmp_path / "flight", slowed=False, realtime=realtime)
    try:
        assert flight.perceive.wall_backstop_s == wall_backstop_s
    finally:
        flight.drone.close()
        flight.recorder.close()
