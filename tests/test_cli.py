"""The command line: exit codes and one-line errors for what a user can get wrong."""

import json
import subprocess
import sys
from pathlib import Path

from mission.tools.cli import main

MISSIONS = Path(__file__).resolve().parent.parent / "missions"


def test_every_shipped_mission_validates(capsys):
    for path in sorted(MISSIONS.glob("*.yaml")):
        assert main(["validate", str(path)]) == 0, path


def test_a_bad_mission_is_exit_2_with_file_line_col_and_no_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    text = (MISSIONS / "demo.yaml").read_text().replace("flight_budget_min: 25", "flight_budget_min: -5")
    bad.write_text(text)
    line_no = next(i for i, line in enumerate(text.splitlines(), 1) if "flight_budget_min" in line)
    col_no = text.splitlines()[line_no - 1].index("-5") + 1
    done = subprocess.run([sys.executable, "-m", "mission", "run", str(bad), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    line = done.stderr.strip()
    assert line.startswith(f"{bad}:{line_no}:{col_no}: drone.flight_budget_min")
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "out").exists()


def test_tree_prints_the_failsafes_above_the_stages(capsys):
    assert main(["tree", str(MISSIONS / "demo.yaml")]) == 0
    out = capsys.readouterr().out
    assert out.index("Battery critical") < out.index("Return") < out.index("Track up") < out.index("Inspect recording")


def test_plugins_json_lists_the_built_in_sets_with_their_hooks(capsys):
    assert main(["plugins", "--json"]) == 0
    listing = {entry["name"]: entry for entry in json.loads(capsys.readouterr().out)}
    assert {"ropescout_recognise_ropes", "ropescout_estimate_distance", "ropescout_detect_defects"} <= set(listing["paper"]["hooks"])
    assert listing["sim"]["hooks"] == [
        "ropescout_camera_sources", "ropescout_cli_commands", "ropescout_drone_backends", "ropescout_flight_plugins", "ropescout_options_model"
    ]
    assert listing["builtin"]["hooks"] == ["ropescout_tree_stages"]


def test_schema_is_json_with_the_top_level_sections(capsys):
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert {"mission", "building", "stages", "pipeline", "sim"} <= set(schema["properties"])


def test_inspect_of_a_folder_that_is_not_a_flight_is_exit_2(tmp_path, capsys):
    assert main(["inspect", str(tmp_path)]) == 2
    assert str(tmp_path) in capsys.readouterr().err


def test_a_drone_that_does_not_answer_is_one_line_and_leaves_no_flight_folder(tmp_path, capsys):
    mission = tmp_path / "tello.yaml"
    mission.write_text((MISSIONS / "demo.yaml").read_text().replace("backend: sim", "backend: tello\n  uri: \"127.0.0.1;command_port=9;state_port=0;video=off;connect_timeout_s=0.5\""))
    out = tmp_path / "flights"
    assert main(["run", str(mission), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ropescout: the drone did not connect") and err.count("\n") == 1
    assert not out.exists() or not any(out.iterdir())


FAR_MISSION = """\
mission: far
building: {rope_length_m: 12}
ropes: {count: 4, nominal_diameter_mm: 8.86, spacing_mm: 42}
stages:
  - takeoff: {}
  - acquire_rope: {standoff_cm: 34.4}
  - track_up: {standoff_cm: 34.4}
  - land: {}
"""


def test_validate_says_when_the_stand_off_films_the_ropes_too_narrow_for_a_diameter(tmp_path, capsys):
    """A campaign flight of 8.86 mm ropes at 34.4 cm (5.5 px wide at 320x240) had one diameter reading in
    28,700 and its placed thin section went unseen: validate says so, and how close would do; the demo
    (10 mm at 25 cm, 8.6 px) gets no note."""
    far = tmp_path / "far.yaml"
    far.write_text(FAR_MISSION)
    assert main(["validate", str(far)]) == 0
    ok, note = capsys.readouterr().out.splitlines()
    assert ok.endswith("ok (4 stages, 4 ropes)")
    assert "8.86 mm ropes are 5.5 px wide" in note and "under the 6.5 px" in note and "film within 29 cm" in note
    assert main(["validate", str(MISSIONS / "demo.yaml")]) == 0
    assert "note" not in capsys.readouterr().out


def test_a_stand_off_outside_the_trusted_distances_is_noted() -> None:
    from mission.load.mission_file import Mission
    from mission.tools.preflight import diameter_notes
    from mission.types import TrustEnvelope

    mission = Mission.model_validate({"mission": "m", "building": {"rope_length_m": 12}, "ropes": {"nominal_diameter_mm": 16},
                                      "stages": [{"name": "acquire_rope", "params": {"standoff_cm": 55}}]})
    [note] = diameter_notes(mission, TrustEnvelope(distance_cm=(8.0, 50.0), min_width_px=5.0))
    assert "55 cm is outside the 8 to 50 cm" in note
    assert diameter_notes(mission, TrustEnvelope()) == []


def test_validate_says_when_the_stand_off_sees_less_than_the_whole_rope_row(tmp_path, capsys):
    """Eight 15.8 mm ropes 77.6 mm apart filmed from 20.5 cm: the camera sees 0.31 m of a 0.59 m row, and a
    campaign flight came back with four of the eight ropes not inspected."""
    wide = tmp_path / "wide.yaml"
    wide.write_text(FAR_MISSION.replace("{count: 4, nominal_diameter_mm: 8.86, spacing_mm: 42}",
                                        "{count: 8, nominal_diameter_mm: 15.79, spacing_mm: 77.6}").replace("34.4", "20.5"))
    assert main(["validate", str(wide)]) == 0
    notes = [line for line in capsys.readouterr().out.splitlines() if line.startswith("note:")]
    assert len(notes) == 1
    assert "sees 0.31 m" in notes[0] and "8 ropes span 0.59 m" in notes[0] and "film from 40 cm" in notes[0]


def test_validate_says_which_ropes_lie_too_far_off_the_camera_axis_for_a_diameter(tmp_path, capsys):
    """Eight 11.67 mm ropes filmed from 34.1 cm. 67.3 mm apart, filmed from the row's middle the outer two were
    in view 35 degrees off the camera's axis, past the 30 within which the default set trusts its diameters (a
    campaign flight read them 5 % thin and found six false thin sections on them); filmed from each end of the row,
    they lie 25 degrees off on one pass. 105 mm apart they lie 31 degrees off even so: validate names them, and
    the stand-off that would bring them within it."""
    def notes(spacing_mm: float) -> list[str]:
        row = tmp_path / f"row{spacing_mm:g}.yaml"
        row.write_text(FAR_MISSION.replace("{count: 4, nominal_diameter_mm: 8.86, spacing_mm: 42}",
                                           f"{{count: 8, nominal_diameter_mm: 11.67, spacing_mm: {spacing_mm}}}").replace("34.4", "34.1"))
        assert main(["validate", str(row)]) == 0
        return [line for line in capsys.readouterr().out.splitlines() if line.startswith("note:")]

    assert notes(67.3) == []
    [coverage, bearing] = notes(105)
    assert "filmed on one pass only" in coverage
    assert "ropes 1 and 8 lie up to 31 degrees off the camera's axis, beyond the 30 degrees" in bearing
    assert "film from 64 cm" in bearing
