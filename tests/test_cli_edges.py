"""The rough edges a newcomer hit: closed pipes, prompts in the output file, the annotated tree, plugin options
in the schema, and the history of a lift."""

import json
import subprocess
import sys
from datetime import datetime, timedelta, timezone
from pathlib import Path

import pytest

from mission.tools.cli import EXIT_CLOSED_PIPE, main
from mission.post_flight.history import history_of, history_table

MISSIONS = Path(__file__).resolve().parent.parent / "missions"


def test_a_closed_pipe_ends_a_command_quietly():
    process = subprocess.Popen([sys.executable, "-m", "mission", "schema"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    process.stdout.close()  # the reader went away before the command wrote: `ropescout schema | head -0`
    stderr = process.stderr.read().decode()
    assert process.wait(timeout=120) == EXIT_CLOSED_PIPE
    assert stderr == ""  # no "the drone did not connect: [Errno 32] Broken pipe", no traceback


def test_new_asks_on_stderr_so_that_stdout_is_only_the_mission(tmp_path):
    answers = "Tower B\nlift 2\n\n\n\n\n\n\n\n\n\n\n"
    done = subprocess.run([sys.executable, "-m", "mission", "new"], input=answers, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "Number of hoist ropes [4]:" in done.stderr and "[" not in done.stdout.split("\n", 1)[0]
    written = tmp_path / "lift.yaml"
    written.write_text(done.stdout)
    assert main(["validate", str(written)]) == 0
    assert "recognition: default" in done.stdout and 'name: "Tower B"' in done.stdout


def test_tree_annotates_each_node_and_prints_each_stage_with_its_parameters(capsys):
    assert main(["tree", str(MISSIONS / "demo.yaml")]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert max(len(line) for line in lines) <= 110  # notes wrap, into a pipe at 110 columns
    at = next(i for i, line in enumerate(lines) if line.strip("│├└─ ").startswith("Track up (search on loss)"))
    track_up = " ".join(line.split("  ")[-1].strip() for line in lines[at:at + 3])  # the note and its next lines
    assert "stage track_up:" in track_up and "standoff_cm=25.0" in track_up and "climb_m_s=0.3" in track_up
    at = next(i for i, line in enumerate(lines) if line.strip("│├└─ ").startswith("Battery critical "))
    assert "-> Land now" in " ".join(lines[at:at + 2])  # a failsafe: its condition, then its action
    assert lines[1].startswith("├── ") or lines[1].startswith("└── ")


def test_the_schema_has_each_plugins_options(capsys):
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    options = schema["$defs"]["PipelineSettings"]["properties"]["options"]
    assert {"default", "paper"} <= set(options["properties"]) and options["additionalProperties"] is False
    ref = options["properties"]["paper"]["$ref"].rsplit("/", 1)[-1]
    assert "distance_b" in schema["$defs"][ref]["properties"]


def report(started: datetime, smallest_mm: list[float], findings: list[list[dict]], lift: str = "lift 1", simulated: bool = False) -> dict:
    return {
        "record": {"started_at": started.isoformat(), "building": "Tower", "lift": lift, "simulated": simulated,
                   "thresholds": {"diameter": {"replace_below_mm": 9.4}}},
        "action": "ok",
        "ropes": [{"index": i, "number": i + 1, "verdict": "ok", "diameter_mm": {"min": mm}, "defects": defects}
                  for i, (mm, defects) in enumerate(zip(smallest_mm, findings))],
    }


def write_reports(folder: Path, reports: list[dict]) -> None:
    for i, content in enumerate(reports):
        (folder / f"flight{i}").mkdir(parents=True)
        (folder / f"flight{i}" / "report.json").write_text(json.dumps(content))


RUST = {"kind": "rust", "from_m": 4.0, "to_m": 4.4}
ROUGE = {"kind": "rouge", "from_m": 8.0, "to_m": 8.3}


def test_history_gives_the_rate_of_loss_and_the_date_it_reaches_the_limit(tmp_path):
    start = datetime(2025, 1, 1, 9, 0)
    earlier = [report(start, [10.0, 9.9], [[], [RUST]]), report(start + timedelta(days=365.25), [9.9, 9.9], [[], [RUST]])]
    other_lift = report(start, [8.0, 8.0], [[], []], lift="lift 2")
    simulated = report(start, [7.0, 7.0], [[], []], simulated=True)
    write_reports(tmp_path, [*earlier, other_lift, simulated])
    now = report(start + timedelta(days=2 * 365.25), [9.8, 9.9], [[], [RUST, ROUGE]])
    history = history_of(now, tmp_path)
    assert len(history["inspections"]) == 2  # not the other lift's, not the simulated flight
    rope_1, rope_2 = history["ropes"]
    assert rope_1["loss_mm_per_year"] == pytest.approx(0.1)
    assert rope_1["limit_reached_on"].startswith("2031")  # 0.4 mm left at 0.1 mm a year, from 2027
    assert rope_2["loss_mm_per_year"] == pytest.approx(0.0) and rope_2["limit_reached_on"] is None
    assert [f["kind"] for f in rope_2["new_findings"]] == ["rouge"]  # the rust was there before


def test_history_mixes_reports_with_and_without_a_time_zone(tmp_path):
    """ropescout writes its start times with their zone; one written without (by hand, or another tool) beside
    them raised TypeError in `ropescout inspect`, whose history reads every report in the folder around it."""
    start = datetime(2025, 1, 1, 9, 0)
    write_reports(tmp_path, [report(start, [10.0], [[]]), report(start.astimezone(timezone.utc) + timedelta(days=365.25), [9.9], [[]])])
    history = history_of(report(start + timedelta(days=2 * 365.25), [9.8], [[]]), tmp_path)
    assert len(history["inspections"]) == 2 and history["ropes"][0]["loss_mm_per_year"] == pytest.approx(0.1, rel=0.01)


def test_inspections_on_one_day_give_no_rate(tmp_path):
    start = datetime(2025, 1, 1, 9, 0)
    write_reports(tmp_path, [report(start, [10.0], [[]])])
    history = history_of(report(start + timedelta(hours=2), [9.0], [[]]), tmp_path)
    assert history["ropes"][0]["loss_mm_per_year"] is None and "days apart" in history["ropes"][0]["rate_text"]


def test_history_command_prints_a_table_per_lift(tmp_path, capsys):
    start = datetime(2025, 1, 1, 9, 0)
    write_reports(tmp_path, [report(start, [10.0, 9.9], [[], []]), report(start + timedelta(days=400), [9.9, 9.9], [[], [RUST]]),
                             report(start, [9.5], [[]], lift="lift 2")])
    assert main(["history", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "Tower, lift 1" in out and "Tower, lift 2" in out
    assert "2025-01-01 09:00" in out and "rope 2: " in out and "new findings: rust at 4.00 m" in out
    assert history_table(tmp_path / "flight0").startswith("Tower, lift 1")
