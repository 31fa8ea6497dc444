"""The campaign: a seed is a whole flight (``sim.randomise`` draws it), flights run in parallel processes,
one JSON object sums them up against the simulator's truth, and ``run --seed S`` replays a seed exactly."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from mission.flight.executive import Flight
from mission.sim import campaign
from mission.sim.campaign import FlightScore, FlightTask, defect_counts, error_score, missed_ungauged, reason_category, summary_dict
from mission.sim.campaign_engines import LocalEngine
from mission.tools.cli import main
from mission.record.records import TELEMETRY_FILE
from mission.load.loader import load_mission, load_mission_text
from mission.sim.settings import PlacedDefect
from mission.host.manager import load_plugins
from mission.sim.settings import SimSettings
from mission.host.catalogue import plugin_catalogue

ROOT = Path(__file__).resolve().parent.parent
SMALL = """\
mission: small
building: {rope_length_m: 3}
ropes: {count: 3}
stages: [takeoff, acquire_rope, track_up, land, inspect]
sim:
  randomise_ranges: {rope_count: [2, 4], rope_length_m: [4, 6]}
  defects:
    - {rope: 2, kind: rust, from_m: 1.5, to_m: 1.8, severity: 0.8}
"""
SHORT = SMALL.replace("rope_length_m: [4, 6]", "rope_length_m: [2, 2.5]")
"""SMALL in shafts of 2 to 2.5 m: for the tests that fly whole campaigns, whose flights' length tests nothing."""
JSON_KEYS = {"flights", "landed", "complete", "incomplete", "unsafe", "collisions", "battery_at_landing_pct", "defects",
             "failed_seeds", "sim_s", "wall_s"}
PM = load_plugins()


def load(text: str, *overrides: str):
    return load_mission_text(text, Path("small.yaml"), plugin_catalogue(PM), overrides)


def test_a_seed_draws_the_same_mission_every_time_and_seeds_differ() -> None:
    first, again = load(SMALL, "sim.seed=5", "sim.randomise=true"), load(SMALL, "sim.seed=5", "sim.randomise=true")
    assert first.mission == again.mission and first.flown_text == again.flown_text
    drawn = {load(SMALL, f"sim.seed={seed}", "sim.randomise=true").mission.building.shaft for seed in range(6)}
    assert len(drawn) == 6
    assert load(SMALL).mission.building.shaft.width_m == 1.8  # without the switch nothing is drawn


@pytest.mark.slow
def test_the_draw_spans_the_shafts_users_fly_and_stays_valid() -> None:
    """Issue 10's ranges: 1 to 8 ropes of 8 to 16 mm, 10 to 100 m of rope, stand-offs of 15 to 40 cm,
    turbulence up to 1.0 m/s^2 RMS, blackouts of up to 10 s, dim torches, a starting charge from 30 %."""
    drawn = []
    for path in sorted((ROOT / "missions").glob("*.yaml")):
        plain = load_mission(path, plugin_catalogue(PM)).mission
        for seed in range(40):
            mission = load_mission(path, plugin_catalogue(PM), [f"sim.seed={seed}", "sim.randomise=true"]).mission
            sim, plain_sim = SimSettings.of(mission), SimSettings.of(plain)
            assert sorted((d.kind, d.severity) for d in sim.defects) == sorted((d.kind, d.severity) for d in plain_sim.defects)
            assert all(d.rope < mission.ropes.count and d.to_m < mission.building.rope_length_m for d in sim.defects)
            assert sim.faults[: len(plain_sim.faults)] == plain_sim.faults
            assert all(f.duration_s <= 10 for f in sim.faults[len(plain_sim.faults):] if f.kind == "camera_blackout")
            standoffs = [stage.params["standoff_cm"] for stage in mission.stages if "standoff_cm" in stage.params]
            assert standoffs and len(set(standoffs)) == 1
            assert mission.safety.cage.fix_within_m >= standoffs[0] / 100 + 0.05  # the loader would refuse it otherwise
            assert not sim.randomise
            drawn.append((mission.ropes.count, mission.ropes.nominal_diameter_mm, mission.building.rope_length_m,
                          standoffs[0], sim.turbulence.gust_m_s2, mission.drone.battery.start_pct,
                          sim.lighting.torch_power / plain_sim.lighting.torch_power))
    for (low, high), values in zip([(1, 8), (8, 16), (10, 100), (15, 40), (0, 1.0), (30, 100), (0.33, 1.0)], zip(*drawn)):
        assert low <= min(values) and max(values) <= high
        assert max(values) - min(values) > 0.8 * (high - low)  # the whole range, not a corner of it


def test_extreme_missions_still_draw_valid_missions() -> None:
    extreme = SMALL.replace("ropes: {count: 3}", "ropes: {count: 12, nominal_diameter_mm: 40, spacing_mm: 500}") + "  randomise: true\n"
    for seed in range(30):
        mission = load(extreme, f"sim.seed={seed}").mission
        assert mission.ropes.spacing_mm > mission.ropes.nominal_diameter_mm and mission.ropes.count <= 12
    short = SMALL.replace("rope_length_m: [4, 6]", "rope_length_m: [1, 2.5]")  # shorter than the defects' end room
    for seed in range(30):
        mission = load(short, f"sim.seed={seed}", "sim.randomise=true").mission
        (defect,) = SimSettings.of(mission).defects
        assert 0 < defect.from_m < defect.to_m < mission.building.rope_length_m


def test_a_mission_narrows_the_draw_to_its_own_building_and_the_rest_stays_drawn() -> None:
    narrowed = [load(SMALL, f"sim.seed={seed}", "sim.randomise=true").mission for seed in range(12)]
    assert all(4 <= m.building.rope_length_m <= 6 and 2 <= m.ropes.count <= 4 for m in narrowed)
    assert len({SimSettings.of(m).turbulence.gust_m_s2 for m in narrowed}) == 12  # not named, so drawn from its own range
    wide = SMALL.replace("  randomise_ranges: {rope_count: [2, 4], rope_length_m: [4, 6]}\n", "")
    lengths = [load(wide, f"sim.seed={seed}", "sim.randomise=true").mission.building.rope_length_m for seed in range(12)]
    assert min(lengths) >= 10 and max(lengths) > 50


def test_the_flown_text_is_the_mission_as_flown() -> None:
    plain = load(SMALL)
    assert plain.flown_text == SMALL
    drawn = load(SMALL, "sim.seed=3", "sim.randomise=true")
    again = load_mission_text(drawn.flown_text, Path("flight/mission.yaml"), plugin_catalogue(PM))
    assert again.mission == drawn.mission and "randomise: false" in drawn.flown_text


def test_reasons_lose_their_figures() -> None:
    assert reason_category("battery low: 23.1% left, descent needs 12.0%") == "battery low"
    assert reason_category("battery critical (7.9% <= 8%)") == "battery critical"
    assert reason_category("Track up (search on loss): gave up after 3 of 3 recoveries") == "Track up (search on loss)"
    assert reason_category("mission complete") == "mission complete"


def test_defects_are_scored_by_rope_kind_and_height_within_half_a_metre() -> None:
    placed = [PlacedDefect(rope=1, kind="rust", from_m=4.0, to_m=4.4), PlacedDefect(rope=2, kind="rouge", from_m=8.0, to_m=8.3),
              PlacedDefect(rope=0, kind="rust", from_m=11.0, to_m=11.2)]
    covered = {"spans_m": [[0.0, 10.0]]}
    report = {"ropes": [
        {"index": 0, "coverage": covered, "defects": []},  # its defect lies above the inspected stretch
        {"index": 1, "coverage": covered, "defects": [{"kind": "rust", "from_m": 4.7, "to_m": 4.9},
                                                      {"kind": "rust", "from_m": 6.0, "to_m": 6.1}]},
        {"index": 2, "coverage": covered, "defects": [{"kind": "rust", "from_m": 4.0, "to_m": 4.4}]},  # right height, wrong rope
    ]}
    assert defect_counts(report, placed) == (2, 1, 2)


def test_a_finding_of_the_wrong_kind_is_a_miss_and_a_false_finding() -> None:
    """Issue 10: the campaign counted a finding of any kind as found."""
    placed = [PlacedDefect(rope=0, kind="rouge", from_m=4.0, to_m=4.4)]
    covered = {"spans_m": [[0.0, 10.0]]}
    wrong = {"ropes": [{"index": 0, "coverage": covered, "defects": [{"kind": "rust", "from_m": 4.0, "to_m": 4.4}]}]}
    right = {"ropes": [{"index": 0, "coverage": covered, "defects": [{"kind": "rouge", "from_m": 4.1, "to_m": 4.3}]}]}
    assert defect_counts(wrong, placed) == (1, 0, 1)
    assert defect_counts(right, placed) == (1, 1, 0)


def test_missed_under_size_where_the_report_says_it_gauged_no_diameter_is_counted_apart() -> None:
    placed = [PlacedDefect(rope=0, kind="undersize", from_m=2.0, to_m=3.0, severity=0.1),  # missed, not gauged there
              PlacedDefect(rope=0, kind="undersize", from_m=6.0, to_m=7.0, severity=0.1),  # missed where it was gauged
              PlacedDefect(rope=1, kind="undersize", from_m=2.0, to_m=3.0, severity=0.1)]  # found
    covered = {"spans_m": [[0.0, 10.0]]}
    report = {"ropes": [
        {"index": 0, "coverage": covered, "defects": [], "diameter_mm": {"ungauged_m": [[1.8, 2.9], [6.8, 7.2]]}},
        {"index": 1, "coverage": covered, "defects": [{"kind": "undersize", "from_m": 2.1, "to_m": 2.9}],
         "diameter_mm": {"ungauged_m": [[0.0, 10.0]]}},
    ]}
    assert defect_counts(report, placed) == (3, 1, 0) and missed_ungauged(report, placed) == 1


def test_the_summary_counts_outcomes_reasons_and_failures() -> None:
    def score(seed: int, outcome: str, reason: str, allowed: bool = True, collided: bool = False, battery: float | None = 50.0) -> FlightScore:
        return FlightScore(seed, outcome, outcome != "unsafe", reason, reason, collided, battery, allowed, 2, 1, 1, 100.0, "")

    scores = [score(0, "complete", "mission complete", battery=70.0), score(1, "incomplete", "battery low", allowed=False, battery=12.0),
              score(2, "incomplete", "Track up (search on loss)"), score(3, "unsafe", "crashed: left wall", collided=True, battery=None),
              error_score(4, "ValueError: boom")]
    summary = summary_dict(scores, wall_s=12.34)
    assert set(summary) == JSON_KEYS
    assert summary["incomplete"] == {"battery low": 1, "Track up (search on loss)": 1}
    assert summary["unsafe"] == {"crashed: left wall": 1, "executive error": 1}
    assert summary["failed_seeds"] == [2, 3, 4] and summary["collisions"] == 1 and summary["landed"] == 3
    assert summary["battery_at_landing_pct"] == {"min": 12.0, "median": 50.0}
    assert summary["defects"] == {"placed": 8, "found": 4, "missed": 4, "missed_ungauged": 0, "false": 4, "flights_without_false": 0}
    assert campaign.campaign_exit_code(scores) == 4 and campaign.campaign_exit_code(scores[:3]) == 3


def test_a_flight_that_raises_is_an_executive_error_not_a_crash(tmp_path: Path) -> None:
    not_a_folder = tmp_path / "a-file"
    not_a_folder.write_text("")
    score = campaign.fly_seed(FlightTask(SMALL, "small.yaml", str(not_a_folder), 1, 1000.0))
    assert (score.outcome, score.reason, score.seed, score.failed) == ("unsafe", "executive error", 1, True)


def _die(task: FlightTask) -> FlightScore:
    import os

    os._exit(1)


def _die_once(task: FlightTask) -> FlightScore:
    """Kills its worker the first time it flies a seed (a marker file in the campaign folder remembers)."""
    import os

    marker = Path(task.campaign_dir) / f"died-{task.seed}"
    if not marker.exists():
        marker.write_text("")
        os._exit(1)
    return error_score(task.seed, "flown on the second try")  # any score: it is the one that comes back


def _tasks(tmp_path: Path, seeds: list[int]) -> list[FlightTask]:
    return [FlightTask(SMALL, "small.yaml", str(tmp_path), seed, 1000.0) for seed in seeds]


def test_a_flight_whose_worker_dies_is_retried_then_scored_an_executive_error(tmp_path: Path) -> None:
    scores: list[FlightScore] = []
    LocalEngine(jobs=2, retries=1, fly=_die_once).run(_tasks(tmp_path, [0, 1]), scores.append)
    assert sorted((s.seed, s.detail) for s in scores) == [(0, "flown on the second try"), (1, "flown on the second try")]
    scores.clear()
    LocalEngine(jobs=1, retries=1, fly=_die).run(_tasks(tmp_path, [0]), scores.append)
    assert [(s.seed, s.reason) for s in scores] == [(0, "executive error")] and "worker died 2 times" in scores[0].detail


@pytest.mark.slow
def test_a_campaign_flies_in_parallel_and_run_seed_replays_a_flight_exactly(tmp_path: Path) -> None:
    mission = tmp_path / "small.yaml"
    mission.write_text(SHORT)
    command = [sys.executable, "-m", "mission", "campaign", str(mission), "--seeds", "3", "--jobs", "2", "--json", "--flights", str(tmp_path / "c")]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode in (0, 3, 4) and "Traceback" not in done.stderr, done.stderr
    summary = json.loads(done.stdout)
    assert set(summary) == JSON_KEYS and summary["flights"] == 3
    assert summary["landed"] + sum(summary["unsafe"].values()) == 3
    assert summary["defects"]["found"] + summary["defects"]["missed"] == summary["defects"]["placed"]
    assert summary["sim_s"] > 0 and summary["wall_s"] > 0
    flights = sorted((tmp_path / "c").glob("campaign-small-*/small-*-seed*"), key=lambda f: f.name[-5:])  # names start with the time
    assert [f.name[-5:] for f in flights] == ["seed0", "seed1", "seed2"]
    (results,) = (tmp_path / "c").glob("campaign-small-*/results.jsonl")  # one line per flight, the table's source
    assert sorted(json.loads(line)["seed"] for line in results.read_text().splitlines()) == [0, 1, 2]
    replay = subprocess.run([sys.executable, "-m", "mission", "run", str(mission), "--seed", "1", "--set", "sim.randomise=true",
                             "--out", str(tmp_path / "replay"), "--quiet"], capture_output=True, text=True, timeout=300)
    assert "Traceback" not in replay.stderr, replay.stderr
    (replayed,) = (tmp_path / "replay").glob("small-*-seed1")
    assert (replayed / TELEMETRY_FILE).read_bytes() == (flights[1] / TELEMETRY_FILE).read_bytes()
    assert (replayed / "mission.yaml").read_text() == (flights[1] / "mission.yaml").read_text()
    assert json.loads((replayed / "report.json").read_text())["outcome"] == json.loads((flights[1] / "report.json").read_text())["outcome"]


def test_the_table_lists_failed_seeds_with_their_replay_command(tmp_path: Path) -> None:
    scores = [error_score(7, "ValueError: boom")]
    table = campaign.table_text(summary_dict(scores, 1.0), scores, Path("missions/demo.yaml"))
    assert "ropescout run missions/demo.yaml --seed 7 --set sim.randomise=true" in table
    assert "executive error" in table and "unsafe" in table


@pytest.mark.parametrize("args", [["missing.yaml", "--seeds", "2"], [str(ROOT / "missions" / "demo.yaml"), "--seeds", "0"],
                                  [str(ROOT / "missions" / "demo.yaml"), "--seeds", "2", "--jobs", "0"],
                                  [str(ROOT / "missions" / "demo.yaml"), "--seeds", "2", "--address", "tcp://127.0.0.1:8786"],
                                  [str(ROOT / "missions" / "demo.yaml"), "--seeds", "2", "--resume"]])
def test_bad_campaign_input_is_one_line_and_exit_2(args: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["campaign", *args]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_a_flight_stopped_at_once_for_its_budget_is_not_inspected_and_a_stopped_campaign_stops_inspections(tmp_path: Path) -> None:
    """The campaign's watch adds its own stop to the flight's: a flight stopped at once (its simulated-time budget
    spent) skips the inspection as any flight stopped at once does, and a campaign that stops ends inspections."""
    loaded = load(SMALL)
    flight = Flight(loaded.mission, loaded.flown_text, PM, tmp_path / "flight", history=False)
    watch = campaign._FlightWatch(flight, 1000.0)
    wanted = flight.ctx.post_flight.inspection_wanted
    assert wanted()
    watch.over_budget = True
    flight.request_stop(campaign.SIM_BUDGET)
    assert wanted() and not watch.stopped  # one request lands the drone; the inspection is still wanted
    flight.request_stop(campaign.SIM_BUDGET)
    assert not wanted()  # stopped at once
    flight.signals.clear()
    watch.over_budget = False
    flight.request_stop("campaign stopped")
    assert watch.stopped and not wanted()
    flight.drone.close()
