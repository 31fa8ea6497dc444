"""The mission-file loader: every problem as FILE:LINE:COL: message, all at once, sorted by line."""

from __future__ import annotations

import textwrap
from dataclasses import replace
from pathlib import Path

import pluggy
import pytest
from pydantic import BaseModel, ConfigDict, Field

from mission.drone import DroneBackend
from mission import PROJECT, hookimpl
from mission.host import hookspecs
from mission.host.catalogue import plugin_catalogue
from mission.host.manager import load_plugins, stage_specs
from mission.load.loader import Catalogue, MissionError, Problem, apply_overrides, load_mission, load_mission_text
from mission.load.schema import mission_json_schema
from mission.stages import StageParams, StageSpec
from mission.sim.settings import SimSettings

MISSIONS = sorted((Path(__file__).resolve().parent.parent / "missions").glob("*.yaml"))

DEMO = """\
mission: demo
building:
  rope_length_m: 12
  shaft: {width_m: 1.8, depth_m: 1.6}
ropes: {count: 4, nominal_diameter_mm: 10, spacing_mm: 45, lay_length_mm: 65}
drone:
  backend: sim
  flight_budget_min: 25
stages:
  - takeoff: {height_m: 1.0}
  - acquire_rope: {timeout_s: 20}
  - track_up
  - land
  - inspect
pipeline: {recognition: paper, distance: paper, diameter: paper, defects: [paper], options: {paper: {distance_a: -3.1, distance_b: 38.6}}}
sim:
  seed: 1
  defects:
    - {rope: 1, kind: rust, from_m: 4.0, to_m: 4.4, severity: 0.8}
"""


class TakeoffParams(StageParams):
    height_m: float = Field(1.0, gt=0)


class AcquireParams(StageParams):
    timeout_s: float = Field(30.0, gt=0)


class NoParams(StageParams):
    pass


def _stage(name: str, params: type[StageParams]) -> StageSpec:
    return StageSpec(name=name, params_model=params, build=lambda ctx, p: None, description=f"test {name}")


STAGES = {
    spec.name: spec
    for spec in [
        _stage("takeoff", TakeoffParams),
        _stage("acquire_rope", AcquireParams),
        _stage("track_up", NoParams),
        _stage("land", NoParams),
        _stage("inspect", NoParams),
    ]
}


class PaperOptions(BaseModel):
    model_config = ConfigDict(extra="forbid")
    distance_a: float = -3.1
    distance_b: float = Field(38.6, gt=0)


class FakePaper:
    """Stands in for the perception plugins and the simulator backend."""

    @hookimpl
    def ropescout_options_model(self) -> type[BaseModel]:
        return PaperOptions

    @hookimpl
    def ropescout_recognise_ropes(self, frame, telemetry, options):
        return []

    @hookimpl
    def ropescout_estimate_distance(self, frame, detection, telemetry, options):
        return None

    @hookimpl
    def ropescout_measure_diameter(self, frame, detection, distance_cm, options):
        return None

    @hookimpl
    def ropescout_detect_defects(self, frame, detection, distance_cm, ropes, options):
        return []

    @hookimpl
    def ropescout_drone_backends(self):
        return {"sim": DroneBackend(make=lambda mission, clock: None)}


@pytest.fixture
def pm() -> pluggy.PluginManager:
    manager = pluggy.PluginManager(PROJECT)
    manager.add_hookspecs(hookspecs)
    manager.register(FakePaper(), name="paper")
    return manager


@pytest.fixture(autouse=True)
def in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # problems then name the file as "m.yaml"


def write(text: str | bytes, name: str = "m.yaml") -> Path:
    path = Path(name)
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def catalogue(stages: dict | None = None, pm: pluggy.PluginManager | None = None) -> Catalogue:
    """What the loader checks against: ``pm``'s plugins and the simulator's settings, and ``stages`` (if any)."""
    if pm is None:
        return Catalogue(stages=stages, options_model=lambda name: SimSettings if name == "sim" else None)
    plugins = plugin_catalogue(pm)
    assert plugins.options_model is not None
    options = plugins.options_model
    return replace(plugins, stages=stages, options_model=lambda name: SimSettings if name == "sim" else options(name))


def problems(text: str | bytes, stages: dict | None = None, pm: pluggy.PluginManager | None = None) -> list[str]:
    """The problem lines of loading ``text``, which must fail."""
    with pytest.raises(MissionError) as caught:
        load_mission(write(text), catalogue(stages, pm))
    lines = str(caught.value).splitlines()
    assert lines == [str(problem) for problem in caught.value.problems]
    return lines


def demo_with(old: str, new: str) -> str:
    assert old in DEMO
    return DEMO.replace(old, new)


# -- a valid file ------------------------------------------------------------------------------------


def test_valid_file_loads(pm: pluggy.PluginManager) -> None:
    loaded = load_mission(write(DEMO), catalogue(STAGES, pm))
    mission = loaded.mission
    assert mission.mission == "demo"
    assert [(stage.name, stage.params) for stage in mission.stages] == [
        ("takeoff", {"height_m": 1.0}),
        ("acquire_rope", {"timeout_s": 20}),
        ("track_up", {}),
        ("land", {}),
        ("inspect", {}),
    ]
    assert loaded.stage_params[0] == TakeoffParams(height_m=1.0)
    assert loaded.stage_params[1] == AcquireParams(timeout_s=20)
    assert SimSettings.of(mission).defects[0].kind == "rust"
    assert loaded.text == DEMO


def test_without_stage_specs_any_stage_name_loads() -> None:
    loaded = load_mission(write(demo_with("  - track_up", "  - some_plugin_stage: {speed: 3}")))
    assert loaded.mission.stages[2].name == "some_plugin_stage"
    assert loaded.stage_params == ()


def test_null_parameters_and_aliases_are_fine() -> None:
    text = (
        demo_with("  - land", "  - land:\n  - track_up: null").replace(
            "  defects:\n    - {rope: 1", "  defects:\n    - &rust {rope: 1"
        )
        + "    - *rust\n"
    )
    mission = load_mission(write(text), Catalogue(stages=STAGES)).mission
    assert [stage.name for stage in mission.stages] == ["takeoff", "acquire_rope", "track_up", "land", "track_up", "inspect"]
    assert SimSettings.of(mission).defects[0] == SimSettings.of(mission).defects[1]


def test_load_mission_text_names_the_given_path() -> None:
    with pytest.raises(MissionError) as caught:
        load_mission_text("mission: x\n", Path("flight/mission.yaml"))
    assert str(caught.value) == "flight/mission.yaml:1:1: missing required keys 'building', 'stages'"


# -- model errors at their line and column -----------------------------------------------------------


def test_unknown_key_is_reported_at_the_key() -> None:
    (line,) = problems(demo_with("  flight_budget_min: 25", "  flight_budget: 25"))
    assert line.startswith(
        "m.yaml:8:3: unknown key 'flight_budget' in drone (did you mean 'flight_budget_min'?); known: backend, uri, camera,"
    )


def test_unknown_top_level_key() -> None:
    (line,) = problems(DEMO + "simulator: {seed: 3}\n")
    assert line.startswith(
        "m.yaml:20:1: unknown key 'simulator' at the top level; known: mission, building, ropes, drone, stages"
    )


def test_wrong_type_is_reported_at_the_value() -> None:
    assert problems(demo_with("count: 4,", "count: four,")) == ["m.yaml:5:16: ropes.count: must be a whole number (got 'four')"]


def test_section_of_the_wrong_type() -> None:
    assert problems(demo_with("drone:\n  backend: sim\n  flight_budget_min: 25", "drone: sim")) == [
        "m.yaml:6:8: drone: must be a section of 'key: value' lines (got 'sim')"
    ]


def test_out_of_range_is_reported_at_the_value() -> None:
    assert problems(demo_with("flight_budget_min: 25", "flight_budget_min: -5")) == [
        "m.yaml:8:22: drone.flight_budget_min: must be greater than 0 (got -5)"
    ]


def test_missing_required_key_is_reported_at_its_section() -> None:
    assert problems(demo_with("  rope_length_m: 12\n", "")) == ["m.yaml:3:3: building: missing required key 'rope_length_m'"]


def test_error_inside_a_list_names_the_entry() -> None:
    assert problems(demo_with("kind: rust", "kind: rusty")) == [
        "m.yaml:19:23: sim.defects[0].kind: must be 'rust', 'rouge', 'undersize' or 'broken_wire' (got 'rusty')"
    ]


def test_model_rule_is_reported_at_its_section() -> None:
    assert problems(demo_with("to_m: 4.4", "to_m: 3.0")) == ["m.yaml:19:7: sim.defects[0]: to_m must not be below from_m"]


def test_several_problems_are_all_reported_sorted_by_line() -> None:
    text = demo_with("flight_budget_min: 25", "flight_budget_min: -5").replace("rope_length_m: 12", "rope_length_m: lots")
    text = text.replace("  seed: 1", "  seed: 1\n  sed: 2").replace("count: 4,", "count: 40,")
    assert problems(text) == [
        "m.yaml:3:18: building.rope_length_m: must be a number (got 'lots')",
        "m.yaml:5:16: ropes.count: must be less than or equal to 12 (got 40)",
        "m.yaml:8:22: drone.flight_budget_min: must be greater than 0 (got -5)",
        "m.yaml:18:3: unknown key 'sed' in sim (did you mean 'seed'?); known: seed, randomise, randomise_ranges, turbulence, lighting, "
        "camera_noise, jpeg_quality, faults, defects, start_distance_m, start_offset_m",
    ]


@pytest.mark.parametrize(
    ("written", "expected"),
    [
        (".nan", "must be less than or equal to 500 (got nan)"),
        (".inf", "must be less than or equal to 500 (got inf)"),
        ("-.inf", "must be greater than 0.5 (got -inf)"),
        ("1.0e+999", "must be less than or equal to 500 (got inf)"),
        ("9" * 60, f"must be less than or equal to 500 (got {'9' * 37}...)"),
        ("9" * 5000, f"cannot read '{'9' * 36}... as int"),
    ],
)
def test_odd_numbers_are_range_errors(written: str, expected: str) -> None:
    assert problems(demo_with("rope_length_m: 12", f"rope_length_m: {written}")) == [
        f"m.yaml:3:18: building.rope_length_m: {expected}"
    ]


# -- YAML itself ------------------------------------------------------------------------------------


def test_yaml_syntax_error_at_the_parser_mark() -> None:
    assert problems(demo_with("mission: demo", "mission: demo: 2")) == ["m.yaml:1:14: YAML: mapping values are not allowed here"]


def test_unclosed_bracket_names_where_it_opened() -> None:
    assert problems(demo_with("defects: [paper]", "defects: [paper")) == [
        "m.yaml:15:137: YAML: while parsing a flow sequence at line 15, column 75, expected ',' or ']', but got '}'"
    ]


def test_tab_indentation() -> None:
    assert problems("mission: x\nbuilding:\n\trope_length_m: 3\n") == [
        "m.yaml:3:1: YAML: found character '\\t' that cannot start any token; indent with spaces, not tabs"
    ]


def test_duplicate_key_is_an_error_at_the_second_key() -> None:
    assert problems(demo_with("  backend: sim\n", "  backend: sim\n  backend: tello\n")) == [
        "m.yaml:8:3: drone: duplicate key 'backend' (first at line 7)"
    ]


def test_non_string_key() -> None:
    assert problems(DEMO + "no: 3\n") == [
        "m.yaml:20:1: key 'no' is read as bool, not a name; put it in quotes if you mean the text"
    ]


def test_unsafe_tag_is_refused() -> None:
    assert problems(demo_with("mission: demo", "mission: !!python/object/apply:os.system [ls]")) == [
        "m.yaml:1:10: mission: the YAML tag !!python/object/apply:os.system is not allowed here"
    ]


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        ("!!bool maybe", "cannot read 'maybe' as bool"),
        ("!!float ''", "cannot read '' as float"),
        ("!!set {a, b}", "the YAML tag !!set is not allowed here"),
    ],
)
def test_explicit_tags_that_do_not_fit(value: str, expected: str) -> None:
    assert problems(demo_with("mission: demo", f"mission: {value}")) == [f"m.yaml:1:10: mission: {expected}"]


@pytest.mark.slow
def test_any_text_gives_problems_not_a_traceback() -> None:
    hypothesis = pytest.importorskip("hypothesis")
    strategies = hypothesis.strategies

    @hypothesis.settings(max_examples=300, deadline=None)
    @hypothesis.given(strategies.data())
    def mangled(data) -> None:
        at = data.draw(strategies.integers(0, len(DEMO)))
        cut = data.draw(strategies.integers(0, 5))
        insert = data.draw(strategies.text(alphabet=" :-{}[],&*!|>'\"#\t\n0123456789.abc\x00\xe9", max_size=4))
        text = DEMO[:at] + insert + DEMO[at + cut :]
        try:
            load_mission_text(text, Path("f.yaml"), Catalogue(stages=STAGES))
        except MissionError as exc:
            assert all(line.startswith("f.yaml:") for line in str(exc).splitlines())

    mangled()


def test_two_documents() -> None:
    assert problems(DEMO + "---\nmission: other\n") == [
        "m.yaml:20:1: YAML: expected a single document in the stream at line 1, column 1, but found another document"
    ]


# -- files that are not missions at all ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        ("", "m.yaml:1:1: the file is empty; a mission needs at least mission, building and stages"),
        ("# nothing yet\n", "m.yaml:1:1: the file is empty; a mission needs at least mission, building and stages"),
        (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "m.yaml:1:1: this is a binary file, not a YAML mission file"),
        (b"mission: caf\xe9\n", "m.yaml:1:13: not UTF-8 text (byte 0xe9); save the file as UTF-8"),
        (b"mission: x\x07\n", "m.yaml:1:11: YAML: character #x0007 is not allowed in a mission file"),
        (
            "- takeoff\n- land\n",
            "m.yaml:1:1: a mission file is a mapping of sections (mission:, building:, stages:, ...), not a single value or a list",
        ),
        (
            "just words",
            "m.yaml:1:1: a mission file is a mapping of sections (mission:, building:, stages:, ...), not a single value or a list",
        ),
        ("a: &a [*a]\n", "m.yaml:1:1: the file is nested too deeply (or an alias refers to itself)"),
    ],
)
def test_not_a_mission(content: str | bytes, expected: str) -> None:
    assert problems(content) == [expected]


def test_missing_file_and_folder(tmp_path: Path) -> None:
    for path, expected in [
        (Path("nope.yaml"), "nope.yaml:1:1: no such file"),
        (Path("."), ".:1:1: this is a folder, not a mission file"),
    ]:
        with pytest.raises(MissionError) as caught:
            load_mission(path)
        assert str(caught.value) == expected


def test_problem_outside_the_file_has_no_line() -> None:
    assert (
        str(Problem("--set sim.seed=x", 0, 0, "sim.seed: must be a whole number"))
        == "--set sim.seed=x: sim.seed: must be a whole number"
    )


# -- stages ----------------------------------------------------------------------------------------


def test_unknown_stage_lists_the_known_ones() -> None:
    assert problems(demo_with("  - track_up", "  - trak_up"), stages=STAGES) == [
        "m.yaml:12:5: stages[2]: unknown stage 'trak_up' (did you mean 'track_up'?); known: acquire_rope, inspect, land, takeoff, track_up"
    ]


def test_unknown_stage_with_parameters_is_reported_at_its_name() -> None:
    assert problems(demo_with("  - acquire_rope: {timeout_s: 20}", "  - find_rope: {timeout_s: 20}"), stages=STAGES) == [
        "m.yaml:11:5: stages[1]: unknown stage 'find_rope'; known: acquire_rope, inspect, land, takeoff, track_up"
    ]


def test_bad_stage_parameter_points_at_its_line() -> None:
    text = demo_with("  - takeoff: {height_m: 1.0}", "  - takeoff:\n      height_m: -1\n      hight_m: 2")
    assert problems(text, stages=STAGES) == [
        "m.yaml:11:17: stages[0].takeoff.height_m: must be greater than 0 (got -1)",
        "m.yaml:12:7: unknown key 'hight_m' in stages[0].takeoff (did you mean 'height_m'?); known: height_m",
    ]


def test_stage_problems_come_with_the_other_problems() -> None:
    text = demo_with("  - land", "  - lnad").replace("flight_budget_min: 25", "flight_budget_min: 0")
    assert problems(text, stages=STAGES) == [
        "m.yaml:8:22: drone.flight_budget_min: must be greater than 0 (got 0)",
        "m.yaml:13:5: stages[3]: unknown stage 'lnad' (did you mean 'land'?); known: acquire_rope, inspect, land, takeoff, track_up",
    ]


@pytest.mark.parametrize(
    ("entry", "expected"),
    [
        (
            "  - takeoff:\n    height_m: 1",
            "m.yaml:10:5: stages[0]: one stage per entry, with its parameters indented under its name (found keys: takeoff, height_m)",
        ),
        ("  - 3", "m.yaml:10:5: stages[0]: write a stage name, or 'name: {parameters}' (got 3)"),
        ("  - [takeoff]", "m.yaml:10:5: stages[0]: write a stage name, or 'name: {parameters}' (got a list)"),
        ("  - takeoff: 2", "m.yaml:10:5: stages[0]: the parameters of 'takeoff' must be 'key: value' lines (got 2)"),
    ],
)
def test_malformed_stage_entry(entry: str, expected: str) -> None:
    assert problems(demo_with("  - takeoff: {height_m: 1.0}", entry), stages=STAGES) == [expected]


def test_stages_must_not_be_empty() -> None:
    text = demo_with("  - takeoff: {height_m: 1.0}\n  - acquire_rope: {timeout_s: 20}\n  - track_up\n  - land\n  - inspect\n", "")
    assert problems(text.replace("stages:", "stages: []")) == ["m.yaml:9:9: stages: must have at least 1 item, not 0"]


# -- checks of the whole mission ---------------------------------------------------------------------


def test_budget_too_short_for_the_rope() -> None:
    text = demo_with("rope_length_m: 12", "rope_length_m: 300").replace("flight_budget_min: 25", "flight_budget_min: 15")
    assert problems(text) == [
        "m.yaml:8:22: drone.flight_budget_min: 15 min is too short; climbing 300 m at 0.5 m/s and coming down at "
        "0.5 m/s needs at least 20 min with no stops"
    ]


def test_budget_check_uses_the_drone_speeds() -> None:
    text = demo_with("flight_budget_min: 25", "flight_budget_min: 1\n  max_climb_m_s: 1\n  max_descent_m_s: 2")
    assert load_mission(write(text)).mission.drone.flight_budget_min == 1  # 12 m up and down: 18 s
    assert problems(text.replace("rope_length_m: 12", "rope_length_m: 60")) == [
        "m.yaml:8:22: drone.flight_budget_min: 1 min is too short; climbing 60 m at 1 m/s and coming down at "
        "2 m/s needs at least 1.5 min with no stops"
    ]


def test_a_stand_off_beyond_the_fix_distance_is_rejected_at_the_stand_off() -> None:
    """Issue 10: a 40 cm stand-off with fix_within_m 0.32 blinded the cage (it drifted 0.59 m, 7 false holds)."""
    pm = load_plugins()
    text = demo_with("  - track_up\n", "  - track_up: {standoff_cm: 45}\n")
    assert problems(text, stage_specs(pm), pm) == [
        "m.yaml:12:29: stages[2].track_up.standoff_cm: a stand-off of 45 cm is beyond where rope sightings correct the "
        "position: safety.cage.fix_within_m is 0.45 m, which allows at most 43 cm; lower the stand-off, or raise "
        "fix_within_m as far as the distance plugin is trusted"
    ]
    trusted = text.replace("  flight_budget_min: 25\n", "  flight_budget_min: 25\nsafety: {cage: {fix_within_m: 0.5}}\n")
    assert load_mission(write(trusted), plugin_catalogue(pm)).mission.safety.cage.fix_within_m == 0.5


def test_a_default_stand_off_beyond_a_lowered_fix_distance_is_rejected_at_its_stage() -> None:
    pm = load_plugins()
    text = demo_with("  flight_budget_min: 25\n", "  flight_budget_min: 25\nsafety: {cage: {fix_within_m: 0.2}}\n")
    found = problems(text, stage_specs(pm), pm)
    assert [line.split(": a stand-off")[0] for line in found] == [
        "m.yaml:12:19: stages[1].acquire_rope.standoff_cm", "m.yaml:13:5: stages[2].track_up.standoff_cm"
    ]


HARD_SHAFTS = sorted((Path(__file__).resolve().parent.parent / "missions" / "hard-shafts").glob("*.yaml"))


@pytest.mark.parametrize("path", HARD_SHAFTS, ids=lambda path: path.name)
def test_the_hard_shafts_of_issue_10_load(path: Path) -> None:
    pm = load_plugins()
    assert load_mission(path, plugin_catalogue(pm)).mission.stages


def test_the_40_cm_stand_off_loads_only_with_a_fix_distance_that_covers_it() -> None:
    pm = load_plugins()
    (path,) = [p for p in HARD_SHAFTS if p.name == "standoff-40cm.yaml"]
    text = path.read_text().replace("safety: {cage: {fix_within_m: 0.45}}\n", "safety: {cage: {fix_within_m: 0.32}}\n")
    with pytest.raises(MissionError, match=r"stages\[1\].acquire_rope.standoff_cm: a stand-off of 40 cm is beyond"):
        load_mission_text(text, path, plugin_catalogue(pm))


@pytest.mark.parametrize(("tilt", "gust", "accepted"), [(25, 1.0, True), (25, 1.6, False), (12, 0.8, False), (45, 3.0, True)])
def test_turbulence_must_be_one_the_drones_tilt_can_hold_against(tilt: float, gust: float, accepted: bool) -> None:
    """Issue 10: validation accepted turbulence up to 20 m/s^2 RMS. A 3-sigma gust may take all the drone's
    sideways thrust, g tan(max tilt), and no more."""
    text = demo_with("  flight_budget_min: 25\n", f"  flight_budget_min: 25\n  max_tilt_deg: {tilt}\n")
    text = text.replace("sim:\n  seed: 1\n", f"sim:\n  seed: 1\n  turbulence: {{gust_m_s2: {gust}}}\n")
    if accepted:
        assert SimSettings.of(load_mission(write(text), catalogue()).mission).turbulence.gust_m_s2 == gust
    else:
        (line,) = problems(text)
        assert line.startswith(f"m.yaml:19:27: sim.turbulence.gust_m_s2: {gust:g} m/s^2 RMS is more than a drone tilting "
                               f"at most {tilt} deg (drone.max_tilt_deg) can hold against")


def test_defect_above_the_rope_length() -> None:
    assert problems(demo_with("to_m: 4.4", "to_m: 14.4")) == [
        "m.yaml:19:48: sim.defects[0].to_m: 14.4 m is above the rope to inspect (building.rope_length_m: 12)"
    ]


def test_unknown_plugin_and_backend(pm: pluggy.PluginManager) -> None:
    text = demo_with("recognition: paper", "recognition: papr").replace("backend: sim", "backend: tello")
    text = text.replace("options: {paper:", "options: {papr:")
    assert problems(text, pm=pm) == [
        "m.yaml:7:12: drone.backend: unknown drone backend 'tello'; installed: sim",
        "m.yaml:15:25: pipeline.recognition: unknown recognition plugin 'papr' (did you mean 'paper'?); installed: paper",
    ]


def test_unknown_plugin_names_come_with_every_other_problem(pm: pluggy.PluginManager) -> None:
    text = demo_with("recognition: paper", "recognition: papr").replace("flight_budget_min: 25", "flight_budget: 25")
    found = problems(text, pm=pm)
    assert any("unknown key 'flight_budget' in drone" in line for line in found)
    assert any("unknown recognition plugin 'papr' (did you mean 'paper'?)" in line for line in found)


def test_plugin_options_are_checked_by_the_plugin(pm: pluggy.PluginManager) -> None:
    assert problems(demo_with("distance_b: 38.6", "distance_b: -1, distance_c: 2"), pm=pm) == [
        "m.yaml:15:132: pipeline.options.paper.distance_b: must be greater than 0 (got -1)",
        "m.yaml:15:136: unknown key 'distance_c' in pipeline.options.paper (did you mean 'distance_b'?); known: distance_a, distance_b",
    ]


def test_options_for_a_plugin_the_pipeline_does_not_use() -> None:
    assert problems(demo_with("options: {paper:", "options: {papers:")) == [
        "m.yaml:15:94: pipeline.options.papers: plugin 'papers' is not in this pipeline (did you mean 'paper'?); used: paper"
    ]


# -- --set overrides --------------------------------------------------------------------------------


def test_overrides_are_applied_before_validation() -> None:
    loaded = load_mission(
        write(DEMO), catalogue(STAGES), overrides=["drone.flight_budget_min=3", "sim.seed=7", "stages.0.takeoff.height_m=2"]
    )
    assert loaded.mission.drone.flight_budget_min == 3
    assert SimSettings.of(loaded.mission).seed == 7
    assert loaded.stage_params[0] == TakeoffParams(height_m=2)


def test_override_creates_missing_sections_and_reads_yaml_values() -> None:
    loaded = load_mission(
        write(DEMO), overrides=["sim.turbulence.gust_m_s2=0.5", "pipeline.defects=[paper, paper]", "mission=2024-05-01"]
    )
    assert SimSettings.of(loaded.mission).turbulence.gust_m_s2 == 0.5
    assert loaded.mission.pipeline.defects == ["paper", "paper"]
    assert loaded.mission.mission == "2024-05-01"


def test_override_errors_name_the_override() -> None:
    with pytest.raises(MissionError) as caught:
        load_mission(
            write(DEMO),
            catalogue(STAGES),
            overrides=["drone.flight_budget_min=-3", "drone.flight_budget=3", "stages.1.acquire_rope.timeout_s=0"],
        )
    assert str(caught.value).splitlines() == [
        "--set drone.flight_budget_min=-3: drone.flight_budget_min: must be greater than 0 (got -3)",
        "--set drone.flight_budget=3: unknown key 'flight_budget' in drone (did you mean 'flight_budget_min'?); known: "
        + str(caught.value).split("known: ", 1)[1].splitlines()[0],
        "--set stages.1.acquire_rope.timeout_s=0: stages[1].acquire_rope.timeout_s: must be greater than 0 (got 0)",
    ]


def test_override_that_breaks_the_budget_is_blamed() -> None:
    with pytest.raises(MissionError) as caught:
        load_mission(write(DEMO), overrides=["drone.flight_budget_min=0.5"])
    assert str(caught.value).startswith("--set drone.flight_budget_min=0.5: drone.flight_budget_min: 0.5 min is too short;")


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("drone.flight_budget_min", "write it as key.path=value, e.g. drone.flight_budget_min=20"),
        ("drone..backend=sim", "write it as key.path=value, e.g. drone.flight_budget_min=20"),
        ("mission.name=x", "mission is a value, not a section, so it has no key 'name'"),
        ("sim.defects.3.to_m=1", "sim.defects is a list of 1; '3' is not an index below 1"),
        (
            "sim.seed=[1",
            "the value is not valid YAML (while parsing a flow sequence at line 1, column 1, expected ',' or ']', but got '<stream end>')",
        ),
    ],
)
def test_bad_override_is_a_clear_error(override: str, expected: str) -> None:
    with pytest.raises(MissionError) as caught:
        apply_overrides({"mission": "demo", "sim": {"defects": [{"rope": 0}]}}, [override])
    assert str(caught.value) == f"--set {override}: {expected}"


def test_apply_overrides_leaves_its_input_alone() -> None:
    data = {"drone": {"backend": "sim"}}
    assert apply_overrides(data, ["drone.backend=tello", "sim.seed=7"]) == {"drone": {"backend": "tello"}, "sim": {"seed": 7}}
    assert data == {"drone": {"backend": "sim"}}


# -- JSON Schema ------------------------------------------------------------------------------------


def _validator(stages: dict[str, StageSpec] | None):
    jsonschema = pytest.importorskip("jsonschema")
    schema = mission_json_schema(stages)
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_schema_accepts_the_demo_and_describes_it() -> None:
    import yaml

    schema = mission_json_schema(STAGES)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["properties"]["mission"]["description"]
    assert _validator(STAGES).is_valid(yaml.safe_load(DEMO))
    assert _validator(None).is_valid(yaml.safe_load(DEMO))


def test_schema_checks_stage_parameters_when_stages_are_given() -> None:
    import yaml

    data = yaml.safe_load(demo_with("height_m: 1.0", "height_m: -1.0"))
    assert not _validator(STAGES).is_valid(data)
    assert _validator(None).is_valid(data)
    unknown = yaml.safe_load(demo_with("  - land", "  - lnad"))
    assert not _validator(STAGES).is_valid(unknown)


def test_schema_rejects_unknown_keys() -> None:
    import yaml

    assert not _validator(None).is_valid(yaml.safe_load(demo_with("flight_budget_min", "flight_budget")))


@pytest.mark.skipif(not MISSIONS, reason="no missions/*.yaml yet")
@pytest.mark.parametrize("path", MISSIONS, ids=[path.name for path in MISSIONS])
def test_example_missions_validate_against_the_schema(path: Path) -> None:
    import yaml

    from mission.host.manager import load_plugins, stage_specs

    validator = _validator(stage_specs(load_plugins()))
    errors = [
        f"{'/'.join(map(str, error.absolute_path))}: {error.message}"
        for error in validator.iter_errors(yaml.safe_load(path.read_text()))
    ]
    assert errors == []
