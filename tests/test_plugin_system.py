"""Plugin loading, listing, tracing and plugin-contributed stages, through the CLI and ``mission.testing``.

Third-party plugins are real distributions written into a temporary folder on ``sys.path`` (a
``.dist-info`` with ``entry_points.txt`` beside the plugin's module), so discovery is exercised as pip
would leave it.
"""

from __future__ import annotations

import json
import re
import textwrap
from pathlib import Path
from typing import Callable

import pytest
from py_trees.common import Status

from mission import hookimpl
from mission.tree.behaviours import TakeOff
from mission.tools.cli import main
from mission.tools.labelled_frames import read_camera, read_labels
from mission.host.manager import (
    BLOCK_ENV,
    LOAD_ENV,
    TRACE_ENV,
    PluginError,
    load_plugins,
    plugin_listing,
    stage_specs,
    trace_hook_calls,
)
from mission.testing import LABELLED_FRAME_COUNT, Flown, SimShaft, mission_text, plugin_manager, small_shaft

BUILTIN_PLUGINS = {
    "builtin": ["ropescout_tree_stages"],
    "paper": ["ropescout_cli_commands", "ropescout_detect_defects", "ropescout_estimate_distance", "ropescout_measure_diameter",
              "ropescout_options_model", "ropescout_recognise_ropes"],
    "sim": ["ropescout_camera_sources", "ropescout_cli_commands", "ropescout_drone_backends", "ropescout_flight_plugins", "ropescout_options_model"],
}

HOVER_PLUGIN = '''
"""A third-party stage: hover in place for a while and say so in the report."""
from py_trees.common import Status
from pydantic import Field

from mission import hookimpl
from mission.api import Command, FlightBehaviour, StageParams, StageSpec

__version__ = "2.5.0"


class HoverParams(StageParams):
    seconds: float = Field(2.0, gt=0, le=60)


class Hover(FlightBehaviour):
    def __init__(self, ctx, seconds):
        super().__init__("Hover", ctx)
        self.seconds = seconds
        self.since_s = 0.0

    def initialise(self):
        self.since_s = self.ctx.clock.now()

    def update(self):
        self.command(Command.hold())
        if self.ctx.clock.now() - self.since_s < self.seconds:
            return Status.RUNNING
        self.ctx.event(f"hovered {self.seconds:g} s at {self.telemetry.height_m:.1f} m")
        return Status.SUCCESS


@hookimpl
def ropescout_tree_stages():
    return [StageSpec("hover", HoverParams, lambda ctx, p: Hover(ctx, p.seconds), "Hover in place")]
'''


@pytest.fixture(autouse=True)
def _no_plugin_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each test starts without the plugin environment variables."""
    for variable in (LOAD_ENV, BLOCK_ENV, TRACE_ENV):
        monkeypatch.delenv(variable, raising=False)


@pytest.fixture
def site(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty folder on ``sys.path`` to install fake distributions into."""
    folder = tmp_path / "site"
    folder.mkdir()
    monkeypatch.syspath_prepend(str(folder))
    return folder


def install(site: Path, dist: str, entry_points: dict[str, str], modules: dict[str, str], version: str = "1.0") -> None:
    """Write a distribution with ``ropescout`` entry points and its modules into ``site``."""
    info = site / f"{dist.replace('-', '_')}-{version}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n")
    lines = "".join(f"{name} = {target}\n" for name, target in entry_points.items())
    (info / "entry_points.txt").write_text(f"[ropescout]\n{lines}")
    for module, code in modules.items():
        (site / f"{module}.py").write_text(textwrap.dedent(code))


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``ropescout ARGV`` run in-process."""
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def small_mission_file(folder: Path) -> str:
    """The path of the small shaft's mission, written into ``folder``."""
    path = folder / "small.yaml"
    path.write_text(mission_text(small_shaft()))
    return str(path)


def listing(capsys: pytest.CaptureFixture[str]) -> dict[str, dict]:
    """``ropescout plugins --json`` by plugin name."""
    code, out, err = run_cli(capsys, "plugins", "--json")
    assert code == 0, err
    return {entry["name"]: entry for entry in json.loads(out)}


# -- listing ------------------------------------------------------------------------------------------


def test_plugins_json_lists_every_builtin_plugin_with_its_hooks(capsys: pytest.CaptureFixture[str]) -> None:
    plugins = listing(capsys)
    for name, hooks in BUILTIN_PLUGINS.items():
        assert plugins[name] == {"name": name, "version": "0.1.0", "source": "ropescout", "hooks": hooks}


def test_plugins_json_gives_a_third_party_plugins_distribution_and_version(site: Path, capsys: pytest.CaptureFixture[str]) -> None:
    install(site, "ropescout-hover", {"hover": "hover_listed"}, {"hover_listed": HOVER_PLUGIN}, version="2.5.0")
    assert listing(capsys)["hover"] == {"name": "hover", "version": "2.5.0", "source": "ropescout-hover", "hooks": ["ropescout_tree_stages"]}


def test_plugins_text_names_each_plugin_its_source_and_hooks(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(capsys, "plugins")
    assert code == 0
    assert "paper 0.1.0 (ropescout)\n    hooks: ropescout_cli_commands, ropescout_detect_defects, " in out
    assert "not loaded" not in out


# -- selecting and blocking ---------------------------------------------------------------------------


def test_load_plugins_empty_loads_no_third_party_plugin_but_keeps_the_builtins(
    site: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    install(site, "ropescout-hover", {"hover": "hover_empty"}, {"hover_empty": HOVER_PLUGIN})
    monkeypatch.setenv(LOAD_ENV, "")
    plugins = listing(capsys)
    assert set(BUILTIN_PLUGINS) <= set(plugins) and "hover" not in plugins
    assert "not loaded (ROPESCOUT_LOAD_PLUGINS, ROPESCOUT_BLOCK_PLUGINS): hover" in run_cli(capsys, "plugins")[1]


def test_load_plugins_names_the_third_party_plugins_to_load(site: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    install(site, "ropescout-hover", {"hover": "hover_chosen", "other": "other_unchosen"},
            {"hover_chosen": HOVER_PLUGIN, "other_unchosen": "raise ImportError('must not be imported')"})
    monkeypatch.setenv(LOAD_ENV, " hover ,")
    plugins = listing(capsys)
    assert "hover" in plugins and "other" not in plugins and set(BUILTIN_PLUGINS) <= set(plugins)


def test_block_plugins_blocks_third_party_and_builtin_plugins(site: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    install(site, "ropescout-hover", {"hover": "hover_blocked"}, {"hover_blocked": HOVER_PLUGIN})
    monkeypatch.setenv(BLOCK_ENV, "hover,paper")
    plugins = listing(capsys)
    assert "hover" not in plugins and "paper" not in plugins and {"builtin", "sim"} <= set(plugins)


def test_a_blocked_builtin_plugin_is_an_unknown_name_to_a_mission(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    monkeypatch.setenv(BLOCK_ENV, "paper")
    code, _, err = run_cli(capsys, "validate", small_mission_file(tmp_path))
    assert code == 2 and "pipeline.recognition: unknown recognition plugin 'paper'; installed: " in err


@pytest.mark.parametrize("variable", [LOAD_ENV, BLOCK_ENV])
def test_an_unknown_name_in_the_environment_is_one_line_listing_the_installed(
    variable: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv(variable, "papr")
    code, out, err = run_cli(capsys, "plugins")
    assert code == 2 and out == ""
    assert err.startswith(f"ropescout: {variable} names 'papr', not an installed plugin; installed: ") and "paper" in err
    assert err.count("\n") == 1


# -- errors -------------------------------------------------------------------------------------------


def only_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    """The one line ``ropescout plugins`` prints on stderr when loading fails (exit code 2, no traceback)."""
    code, out, err = run_cli(capsys, "plugins")
    assert code == 2 and out == "" and err.count("\n") == 1 and "Traceback" not in err
    return err


def test_a_plugin_that_fails_to_import_is_named_with_its_distribution(site: Path, capsys: pytest.CaptureFixture[str]) -> None:
    install(site, "ropescout-broken", {"broken": "broken_import"}, {"broken_import": "import no_such_module_here\n"}, version="0.3")
    err = only_error_line(capsys)
    assert "plugin 'broken' failed to import (entry point broken = broken_import from ropescout-broken 0.3)" in err
    assert "ModuleNotFoundError: No module named 'no_such_module_here'" in err


def test_a_misspelt_hook_is_named_with_its_plugin(site: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = """
        from mission import hookimpl

        @hookimpl
        def ropescout_detect_defect(frame, detection):
            return []
    """
    install(site, "ropescout-typo", {"typo": "typo_hook"}, {"typo_hook": code})
    err = only_error_line(capsys)
    assert "plugin 'typo' implements ropescout_detect_defect, which is not a ropescout hook (did you mean ropescout_detect_defects?)" in err


def test_a_hook_argument_the_specification_lacks_is_named_with_plugin_and_hook(site: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = """
        from mission import hookimpl

        @hookimpl
        def ropescout_detect_defects(frame, detection, colour):
            return []
    """
    install(site, "ropescout-args", {"args": "bad_args"}, {"bad_args": code})
    err = only_error_line(capsys)
    assert "plugin 'args' (entry point args = bad_args from ropescout-args 1.0)" in err
    assert "for hook 'ropescout_detect_defects'" in err and "{'colour'}" in err


def test_two_distributions_claiming_one_name_is_an_error(site: Path, capsys: pytest.CaptureFixture[str]) -> None:
    install(site, "ropescout-one", {"twin": "twin_one"}, {"twin_one": ""})
    install(site, "ropescout-two", {"twin": "twin_two"}, {"twin_two": ""})
    assert "plugin name 'twin' is claimed by both" in only_error_line(capsys)


def test_a_stage_name_offered_twice_is_an_error(site: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    clashing = HOVER_PLUGIN.replace('StageSpec("hover"', 'StageSpec("takeoff"')
    install(site, "ropescout-clash", {"clash": "clash_stage"}, {"clash_stage": clashing})
    code, _, err = run_cli(capsys, "validate", small_mission_file(tmp_path))
    assert code == 2 and "stage 'takeoff' is offered by both plugin 'builtin' and plugin 'clash'" in err


# -- tracing ------------------------------------------------------------------------------------------


def test_trace_plugins_logs_each_hook_call_with_its_plugin_and_time(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(capsys, "validate", small_mission_file(tmp_path), "--trace-plugins")
    assert code == 0
    assert "ropescout trace: loaded plugin paper (entry point paper = plugins.paper from ropescout 0.1.0)" in err
    lines = [line for line in err.splitlines() if "ropescout_tree_stages [builtin]" in line]
    assert lines and all(line.endswith(" ms") for line in lines)


def test_the_trace_environment_variable_turns_tracing_on(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv(TRACE_ENV, "1")
    assert "ropescout trace: loaded plugin sim" in run_cli(capsys, "plugins")[2]
    monkeypatch.setenv(TRACE_ENV, "0")
    assert run_cli(capsys, "plugins")[2] == ""


def test_a_traced_hook_that_raises_says_so() -> None:
    class Failing:
        @hookimpl
        def ropescout_drone_backends(self) -> dict:
            raise ValueError("no radio")

    pm = load_plugins()
    pm.register(Failing(), name="failing")
    lines: list[str] = []
    trace_hook_calls(pm, lines.append)
    with pytest.raises(ValueError):
        pm.hook.ropescout_drone_backends(cameras={})
    assert lines[-1].startswith("ropescout_drone_backends [") and "failing" in lines[-1] and lines[-1].endswith("ms raised ValueError")


# -- plugin-contributed stages ------------------------------------------------------------------------


def hover_mission(params: str) -> str:
    """The small shaft's mission text with a ``hover`` stage (``params`` as written in YAML) after ``track_up``."""
    text = mission_text(small_shaft())
    return text.replace("- land\n", f"- hover: {params}\n- land\n")


def position_of(text: str, needle: str, after: str) -> tuple[int, int]:
    """1-based (line, column) of the first ``needle`` in ``text`` after ``after``."""
    before = text[: text.index(needle, text.index(after))]
    return before.count("\n") + 1, len(before) - before.rfind("\n")


def test_a_plugin_stage_is_listed_validated_and_shown_in_the_tree(site: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    install(site, "ropescout-hover", {"hover": "hover_tree"}, {"hover_tree": HOVER_PLUGIN})
    path = tmp_path / "hover.yaml"
    path.write_text(hover_mission("{seconds: 1.5}"))
    assert run_cli(capsys, "validate", str(path))[0] == 0
    code, out, _ = run_cli(capsys, "tree", str(path))
    assert code == 0 and "Hover" in out
    assert "hover" in json.dumps(json.loads(run_cli(capsys, "schema")[1])["properties"]["stages"])


@pytest.mark.parametrize(
    ("params", "needle", "message", "module"),
    [
        ("{seconds: -1}", "-1", "stages[3].hover.seconds: must be greater than 0 (got -1)", "hover_negative"),
        ("{secs: 1}", "secs", "unknown key 'secs' in stages[3].hover (did you mean 'seconds'?); known: seconds", "hover_misspelt"),
    ],
)
def test_a_plugin_stages_bad_parameter_is_reported_at_its_line_and_column(
    params: str, needle: str, message: str, module: str, site: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    install(site, "ropescout-hover", {"hover": module}, {module: HOVER_PLUGIN})
    path = tmp_path / "hover.yaml"
    text = hover_mission(params)
    path.write_text(text)
    line, col = position_of(text, needle, after="- hover:")
    code, _, err = run_cli(capsys, "validate", str(path))
    assert code == 2 and err == f"{path}:{line}:{col}: {message}\n"


@pytest.mark.slow
def test_a_plugin_stage_flies_and_its_event_reaches_the_report(site: Path, fly_mission: Callable[..., Flown]) -> None:
    install(site, "ropescout-hover", {"hover": "hover_flown"}, {"hover_flown": HOVER_PLUGIN})
    stages = small_shaft()["stages"]
    stages.insert(3, {"hover": {"seconds": 1.5}})
    exit_code, report, flight_dir = fly_mission(small_shaft(stages=stages))
    assert exit_code == 0 and report["outcome"] == "complete"
    assert any(event["what"].startswith("hovered 1.5 s at 3.") for event in report["events"])
    assert json.loads((flight_dir / "report.json").read_text()) == report


def test_a_stage_that_is_not_a_stage_spec_is_an_error() -> None:
    class Wrong:
        @hookimpl
        def ropescout_tree_stages(self) -> list:
            return [{"name": "hover"}]

    with pytest.raises(PluginError, match=re.escape("ropescout_tree_stages returned {'name': 'hover'}, not a mission.api.StageSpec")):
        stage_specs(plugin_manager({"wrong": Wrong()}))


# -- mission.testing fixtures -------------------------------------------------------------------------


def test_plugin_listing_names_an_in_process_plugin_by_its_module() -> None:
    class Quiet:
        @hookimpl
        def ropescout_drone_backends(self) -> dict:
            return {}

    entry = {e["name"]: e for e in plugin_listing(plugin_manager({"quiet": Quiet()}))}["quiet"]
    assert entry == {"name": "quiet", "version": None, "source": "Quiet", "hooks": ["ropescout_drone_backends"]}


def test_sim_drone_takes_off_in_the_small_shaft(sim_drone: SimShaft) -> None:
    assert sim_drone.mission.building.rope_length_m == 3.0 and sim_drone.drone.frame() is None
    takeoff = TakeOff("Take off", sim_drone.context, 1.0, 20.0)
    status = Status.INVALID
    for _ in range(int(15 / sim_drone.period_s)):
        status = sim_drone.tick(takeoff)
        if status == Status.SUCCESS:
            break
    assert status == Status.SUCCESS and sim_drone.events[0][1] == "take-off"
    frame = sim_drone.drone.frame()
    assert frame is not None and frame.image.shape == (240, 320, 3)
    assert sim_drone.advance(1.0).flying


def test_labelled_frames_is_a_folder_in_the_design_format(labelled_frames: Path) -> None:
    labels = read_labels(labelled_frames)
    assert len(labels) == LABELLED_FRAME_COUNT
    assert read_camera(labelled_frames) is not None
    assert all((labelled_frames / label.image).is_file() for label in labels)
    assert any(label.ropes for label in labels) and any(label.ropes == () for label in labels)


def test_the_fixtures_are_offered_by_the_pytest11_entry_point(pytestconfig: pytest.Config) -> None:
    assert pytestconfig.pluginmanager.hasplugin("ropescout")
