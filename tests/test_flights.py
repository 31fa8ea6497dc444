"""Whole flights in the simulator through the command line: outcomes, exit codes, what the report finds."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from mission.tools.cli import main
from mission.load.loader import load_mission
from mission.sim.settings import SimSettings

pytestmark = pytest.mark.slow  # whole flights in the simulator (the quick loop leaves them out)

MISSIONS = Path(__file__).resolve().parent.parent / "missions"
# A module fixture's flight is flown once per xdist worker that runs one of its tests: each fixture's tests are
# one group, so that each flight is flown once.
DEMO_GROUP = pytest.mark.xdist_group("demo-flights")
LOW_BATTERY_GROUP = pytest.mark.xdist_group("low-battery-flight")


def fly(tmp_path: Path, mission: str, *overrides: str) -> tuple[int, dict, Path]:
    """Run ``ropescout run`` in-process; the exit code, the report and the flight folder."""
    args = ["run", str(MISSIONS / mission), "--out", str(tmp_path), "--quiet"]
    for override in overrides:
        args += ["--set", override]
    code = main(args)
    (flight_dir,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    return code, json.loads((flight_dir / "report.json").read_text()), flight_dir


def events(report: dict) -> list[str]:
    return [e["what"] for e in report["events"]]


@pytest.fixture(scope="module", params=["demo.yaml", "demo-paper.yaml"])
def demo(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> tuple[int, dict, Path]:
    """The demo flown with the default plugin set and with the paper's (the baseline)."""
    return fly(tmp_path_factory.mktemp("demo"), request.param)


@DEMO_GROUP
def test_demo_completes_with_full_coverage(demo):
    code, report, flight_dir = demo
    assert code == 0
    assert report["outcome"] == "complete" and report["landed"] is True
    assert report["coverage"]["fraction"] >= 0.95
    for name in ("video.mjpg", "telemetry.jsonl", "tree.jsonl", "detections.jsonl", "mission.yaml", "report.html"):
        assert (flight_dir / name).stat().st_size > 0


@DEMO_GROUP
def test_demo_finds_every_placed_patch_on_its_rope_at_its_height(demo):
    _code, report, _dir = demo
    placed = [p for p in SimSettings.of(load_mission(MISSIONS / "demo.yaml").mission).defects if p.kind in ("rust", "rouge")]
    if report["mission"] == "demo":  # the default set finds the 10% thin section too; the paper's misses it
        placed = SimSettings.of(load_mission(MISSIONS / "demo.yaml").mission).defects
    found = {(rope["index"], d["kind"], d["from_m"], d["to_m"]) for rope in report["ropes"] for d in rope["defects"]}
    for defect in placed:
        matches = [
            f for f in found
            if f[0] == defect.rope and f[1] == defect.kind
            and f[2] <= defect.to_m + 0.5 and f[3] >= defect.from_m - 0.5
            and abs(f[2] - defect.from_m) <= 0.5 and abs(f[3] - defect.to_m) <= 0.5
        ]
        assert matches, f"placed {defect.kind} on rope {defect.rope} at {defect.from_m}-{defect.to_m} m not reported: {found}"


@DEMO_GROUP
def test_demo_reports_nothing_where_nothing_was_placed(demo):
    _code, report, _dir = demo
    placed = SimSettings.of(load_mission(MISSIONS / "demo.yaml").mission).defects
    # the paper's diameters are off by 20 % at the median (benchmarks/perception.py): its under-size calls on a
    # stained rope are noise, scored neither way; its clean ropes must still be called ok, diameter included
    judged = (lambda finding: True) if report["mission"] == "demo" else (lambda finding: finding["kind"] != "undersize")
    for rope in report["ropes"]:
        for finding in filter(judged, rope["defects"]):
            assert any(
                p.rope == rope["index"] and p.kind == finding["kind"]
                and finding["from_m"] <= p.to_m + 0.5 and finding["to_m"] >= p.from_m - 0.5
                for p in placed
            ), f"false finding on rope {rope['index']}: {finding}"
    verdicts = {rope["index"]: rope["verdict"] for rope in report["ropes"]}
    stained = {p.rope for p in placed if p.kind in ("rust", "rouge")}
    clean = set(verdicts) - {p.rope for p in placed}
    assert {verdicts[i] for i in stained} == {"replace"} and {verdicts[i] for i in clean} == {"ok"}


@pytest.fixture(scope="module")
def low_battery(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, dict, Path]:
    """The low-battery mission flown once: it turns back at 8.8 m."""
    return fly(tmp_path_factory.mktemp("low-battery"), "low-battery.yaml")


@LOW_BATTERY_GROUP
def test_a_battery_that_cannot_cover_the_shaft_brings_the_drone_down_early(low_battery):
    code, report, _dir = low_battery
    mission = load_mission(MISSIONS / "low-battery.yaml").mission
    assert code == 3
    assert report["outcome"] == "incomplete" and report["landed"] is True
    assert report["landing_reason"].startswith("battery low")
    assert report["battery_at_landing_pct"] > mission.drone.battery.critical_pct
    assert report["coverage"]["fraction"] < 0.95
    top_m = mission.building.rope_length_m
    for rope in report["ropes"]:  # rope nobody saw is never ok
        assert rope["verdict"] in ("not inspected", "replace") and rope["unseen_m"][-1][1] == pytest.approx(top_m)
    assert "not inspected above" in report["headline"]


@LOW_BATTERY_GROUP
def test_the_flights_report_and_a_later_inspection_of_its_folder_in_a_new_process_read_alike(low_battery, tmp_path):
    """The flight measured the strand pitch (its lay is told only to 3 %, so its ranges lean on what it measured);
    ``ropescout inspect`` in a new process, which has no memory of the flight, reads the same measured pitch from
    ``flight.json`` and so the same diameters, findings and verdicts as the report the flight signed."""
    _code, report, flight_dir = low_battery
    assert report["rope_construction"]["measurements"] >= 50
    done = subprocess.run([sys.executable, "-m", "mission", "inspect", str(flight_dir), "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    again = json.loads((tmp_path / "report.json").read_text())
    assert again["rope_construction"] == report["rope_construction"]
    assert [(r["verdict"], r["diameter_mm"], r["defects"]) for r in again["ropes"]] == [
        (r["verdict"], r["diameter_mm"], r["defects"]) for r in report["ropes"]]


def test_a_budget_shorter_than_the_climb_lands_before_it_ends(tmp_path):
    code, report, _dir = fly(tmp_path, "demo.yaml", "drone.flight_budget_min=1.0")
    assert code == 3
    assert report["landed"] is True and report["landing_reason"].startswith("flight budget")
    assert report["flight_time_s"] < 60.0


def test_a_camera_blackout_mid_climb_is_searched_out_and_the_mission_completes(tmp_path):
    # the demo's shaft and default set, cut to 6 m: the blackout strikes at about 2.5 m of the climb
    code, report, flight_dir = fly(tmp_path, "demo.yaml", "building.rope_length_m=6", "sim.defects=[]",
                                   "sim.faults=[{kind: camera_blackout, at_s: 14, duration_s: 5}]")
    assert code == 0 and report["outcome"] == "complete"
    said = events(report)
    assert any(e.startswith("rope lost") for e in said)
    assert said.index("rope found again") > next(i for i, e in enumerate(said) if e.startswith("searching for the rope"))
    tree_lines = [json.loads(line) for line in (flight_dir / "tree.jsonl").read_text().splitlines()]
    assert any(line["statuses"].get("Search by rope map (Track up)") == "RUNNING" for line in tree_lines)
