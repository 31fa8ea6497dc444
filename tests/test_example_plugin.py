"""examples/ropescout-example-plugin, installed into a fresh virtual environment: listed, flown, tested.

Its broken-wire detector and its ``landing_doors`` stage must change the report of the mission it ships
with: the same shaft flown without the plugin reports no broken wire and no landing door.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml

from fresh_venv import REPO, FreshVenv, make_fresh_venv

# a fresh venv and whole flights (the quick loop leaves them out); one xdist group, so that the venv is made once
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("example-plugin-venv")]

EXAMPLE = REPO / "examples" / "ropescout-example-plugin"


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> tuple[FreshVenv, Path]:
    """A fresh environment with ropescout and the example plugin installed, and the plugin's copied folder."""
    root = tmp_path_factory.mktemp("example-plugin")
    venv = make_fresh_venv(root)
    return venv, venv.install(EXAMPLE, root / "ropescout-example-plugin")


def fly(venv: FreshVenv, mission: Path, out: Path, **env: str) -> dict[str, Any]:
    """``ropescout run MISSION`` in the environment; the report, after checking the flight completed."""
    result = venv.run(["ropescout", "run", str(mission), "--out", str(out), "--quiet"], cwd=mission.parent, **env)
    assert result.returncode == 0, result.stdout + result.stderr
    (report,) = out.glob("*/report.json")
    return json.loads(report.read_text())


def without_the_plugin(mission: Path) -> Path:
    """The example mission with the plugin's stage and detector taken out, beside it."""
    data = yaml.safe_load(mission.read_text())
    data["stages"] = [stage for stage in data["stages"] if not (isinstance(stage, dict) and "landing_doors" in stage)]
    data["pipeline"]["defects"] = ["paper"]
    del data["pipeline"]["options"]["example"]
    baseline = mission.with_name("baseline.yaml")
    baseline.write_text(yaml.safe_dump(data, sort_keys=False))
    return baseline


def test_ropescout_plugins_lists_the_example_plugin(installed: tuple[FreshVenv, Path]) -> None:
    venv, folder = installed
    result = venv.run(["ropescout", "plugins", "--json"], cwd=folder)
    assert result.returncode == 0, result.stderr
    plugins = {entry["name"]: entry for entry in json.loads(result.stdout)}
    assert plugins["example"] == {
        "name": "example", "version": "0.1.0", "source": "ropescout-example-plugin",
        "hooks": ["ropescout_detect_defects", "ropescout_options_model", "ropescout_tree_stages"],
    }
    assert {"builtin", "paper", "sim"} <= set(plugins)


def test_the_plugin_changes_the_report_of_its_mission(installed: tuple[FreshVenv, Path], tmp_path: Path) -> None:
    venv, folder = installed
    with_plugin = fly(venv, folder / "mission.yaml", tmp_path / "with")
    baseline = fly(venv, without_the_plugin(folder / "mission.yaml"), tmp_path / "without", ROPESCOUT_BLOCK_PLUGINS="example")
    wires = [d for d in with_plugin["ropes"][1]["defects"] if d["kind"] == "broken_wire"]
    assert len(wires) == 1 and 1.9 <= wires[0]["from_m"] <= wires[0]["to_m"] <= 2.3
    assert with_plugin["ropes"][1]["verdict"] == "monitor" and baseline["ropes"][1]["verdict"] == "ok"  # 1 wire: below ISO 4309's 5 in 6 d
    assert not any(d["kind"] == "broken_wire" for rope in baseline["ropes"] for d in rope["defects"])
    doors = [e["what"].split(":")[0] for e in with_plugin["events"] if e["what"].startswith("landing door")]
    assert doors == ["landing door at 3 m", "landing door at 1.5 m"]
    assert not any(e["what"].startswith("landing door") for e in baseline["events"])


def test_the_example_plugins_own_tests_pass_with_the_installed_fixtures(installed: tuple[FreshVenv, Path]) -> None:
    venv, folder = installed
    result = venv.run(["python", "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests"], cwd=folder)
    assert result.returncode == 0, result.stdout + result.stderr
