"""``ropescout new``: the interview writes a commented mission that loads, and bad answers are asked again."""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

import pytest
import yaml
from pydantic import Field

from mission.load.loader import load_mission
from mission.tools.cli import main
from mission.tools.new_mission import new_mission
from mission.load.schema import mission_json_schema
from mission.stages import StageParams, StageSpec
from mission.load.loader import Catalogue


class TakeoffParams(StageParams):
    height_m: float = Field(1.0, gt=0)


class NoParams(StageParams):
    pass


STAGES = {
    name: StageSpec(name=name, params_model=params, build=lambda ctx, p: None, description=f"test {name}")
    for name, params in [
        ("takeoff", TakeoffParams),
        ("acquire_rope", NoParams),
        ("track_up", NoParams),
        ("land", NoParams),
        ("inspect", NoParams),
    ]
}


class Technician:
    """Answers the questions in order from a script and remembers what was asked."""

    def __init__(self, answers: Iterable[str]) -> None:
        self.answers = iter(answers)
        self.asked: list[tuple[str, str]] = []

    def __call__(self, question: str, default: str) -> str:
        self.asked.append((question, default))
        return next(self.answers)


def interview(answers: Iterable[str], tmp_path: Path) -> tuple[Technician, Path]:
    technician = Technician(answers)
    path = tmp_path / "new.yaml"
    path.write_text(new_mission(technician), encoding="utf-8")
    return technician, path


QUESTIONS = 12  # building, lift, mission, count, diameter, construction, lay, spacing, length, width, depth, output


def test_scripted_answers_give_a_mission_that_loads(tmp_path: Path) -> None:
    technician, path = interview(
        ["Tower B", "lift 2", "", "6", "13", "6x19 Filler", "", "", "40", "2.2", "1.9", "out/flights"], tmp_path)
    mission = load_mission(path, Catalogue(stages=STAGES)).mission
    assert mission.mission == "tower-b-lift-2"  # from the building and the lift
    assert (mission.building.name, mission.building.lift) == ("Tower B", "lift 2")
    assert (mission.ropes.count, mission.ropes.nominal_diameter_mm) == (6, 13)
    assert (mission.ropes.construction, mission.ropes.strands) == ("6x19 Filler", 6)
    assert (mission.ropes.lay_length_mm, mission.ropes.spacing_mm) == (84, 60)  # 6.5 d and 4.5 d, rounded
    assert mission.building.rope_length_m == 40
    assert (mission.building.shaft.width_m, mission.building.shaft.depth_m) == (2.2, 1.9)
    assert mission.output.dir == "out/flights"
    assert [stage.name for stage in mission.stages] == ["takeoff", "acquire_rope", "track_up", "land", "inspect"]
    assert len(technician.asked) == QUESTIONS


def test_it_flies_the_default_set_not_the_baseline(tmp_path: Path) -> None:
    _technician, path = interview([""] * QUESTIONS, tmp_path)
    pipeline = load_mission(path, Catalogue(stages=STAGES)).mission.pipeline
    assert (pipeline.recognition, pipeline.distance, pipeline.diameter, pipeline.defects) == ("default", "default", "default", ["default"])


def test_defaults_follow_the_diameter(tmp_path: Path) -> None:
    technician, _path = interview(["", "", "", "", "8", "", "", "", "", "", "", ""], tmp_path)
    defaults = [default for _question, default in technician.asked]
    assert defaults[6:8] == ["52", "35"]  # lay 6.5 d; spacing 4.5 d, to 5 mm


def test_every_question_shows_a_default_and_empty_answers_take_it(tmp_path: Path) -> None:
    technician, path = interview([""] * QUESTIONS, tmp_path)
    assert all(default for _question, default in technician.asked)
    mission = load_mission(path, Catalogue(stages=STAGES)).mission
    assert (mission.ropes.count, mission.building.rope_length_m, mission.ropes.construction) == (4, 12, "8x19 Seale")


def test_a_bad_answer_is_asked_again_with_the_reason(tmp_path: Path) -> None:
    technician, path = interview(["", "", "", "four", "40", "3"] + [""] * 9, tmp_path)
    questions = [question for question, _default in technician.asked]
    assert questions[3] == "Number of hoist ropes"
    assert questions[4] == "That will not do: must be a whole number (got 'four').\nNumber of hoist ropes"
    assert questions[5] == "That will not do: must be less than or equal to 12 (got '40').\nNumber of hoist ropes"
    assert load_mission(path, Catalogue(stages=STAGES)).mission.ropes.count == 3


def test_a_construction_that_is_not_strands_by_wires_and_touching_ropes_are_asked_again(tmp_path: Path) -> None:
    technician, path = interview(["", "", "", "", "", "nineteen", "8x19 Seale", "", "9", "50"] + [""] * 5, tmp_path)
    questions = [question for question, _default in technician.asked]
    assert questions[6].startswith("That will not do: construction 'nineteen' is not STRANDSxWIRES")
    assert questions[9].startswith("That will not do: ropes 9 mm apart centre to centre would touch")
    assert load_mission(path, Catalogue(stages=STAGES)).mission.ropes.spacing_mm == 50


def test_a_rope_too_long_for_one_flight_is_asked_again(tmp_path: Path) -> None:
    technician, path = interview([""] * 8 + ["400", "300"] + [""] * 4, tmp_path)
    assert technician.asked[9][0].startswith(
        "That will not do: one 25-minute flight can climb and come down at most 375 m of rope"
    )
    assert load_mission(path, Catalogue(stages=STAGES)).mission.building.rope_length_m == 300


def test_names_that_need_quoting_survive(tmp_path: Path) -> None:
    _technician, path = interview(['Büro "A"', "lift #2", 'Büro "A": lift #2'] + [""] * 8 + ["C:\\flights"], tmp_path)
    mission = load_mission(path, Catalogue(stages=STAGES)).mission
    assert mission.mission == 'Büro "A": lift #2' and mission.building.lift == "lift #2"
    assert mission.output.dir == "C:\\flights"


def test_the_file_explains_each_section(tmp_path: Path) -> None:
    _technician, path = interview([""] * QUESTIONS, tmp_path)
    lines = path.read_text(encoding="utf-8").splitlines()
    for section in ["building", "ropes", "drone", "stages", "pipeline", "inspection", "sim"]:
        index = lines.index(f"{section}:")
        assert lines[index - 1].startswith("#"), f"no comment above {section}"


def test_the_file_validates_against_the_schema(tmp_path: Path) -> None:
    jsonschema = pytest.importorskip("jsonschema")
    _technician, path = interview([""] * QUESTIONS, tmp_path)
    jsonschema.validate(yaml.safe_load(path.read_text(encoding="utf-8")), mission_json_schema(STAGES))


@pytest.mark.slow
def test_a_mission_it_writes_flies_a_clean_shaft_and_calls_every_rope_ok(tmp_path: Path) -> None:
    _technician, path = interview([""] * 8 + ["4"] + [""] * 3, tmp_path)  # 4 m of rope, everything else as offered
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    (report_path,) = (tmp_path / "out").glob("*/report.json")
    report = json.loads(report_path.read_text())
    assert [rope["verdict"] for rope in report["ropes"]] == ["ok"] * 4, report["headline"]
    assert report["headline"] == "All 4 ropes ok" and report["record"]["simulated"] is True
