"""Bad mission files, made by mutating good ones (hypothesis): each loads, or fails with a MissionError whose
every line is ``FILE:LINE:COL: message``; through the real command line, exit 2 and never a traceback.

Mutations: values of the wrong type, out of range, huge, nan/inf, deeply nested; keys unknown, misspelt or
deleted; YAML syntax damage; cut-off, empty and binary files; alias bombs. Over 1000 examples in all.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mission.load.loader import LoadedMission, MissionError, load_mission, load_mission_text
from mission.host.manager import load_plugins, stage_specs
from mission.sim.settings import SimSettings
from mission.host.catalogue import plugin_catalogue

ROOT = Path(__file__).resolve().parent.parent
SAMPLE = """\
mission: fuzz sample
building:
  name: Sample tower
  rope_length_m: 20
  shaft: {width_m: 2.0, depth_m: 1.7}
ropes: {count: 5, nominal_diameter_mm: 11, reference_diameter_mm: 11.2, spacing_mm: 50, lay_length_mm: 70, strands: 6}
drone:
  backend: sim
  camera: {width_px: 320, height_px: 240, hfov_deg: 73.5, vfov_deg: 58.5, fps: 18}
  control_hz: 30
  flight_budget_min: 20
  battery: {critical_pct: 8, reserve_pct: 12, start_pct: 90, hover_minutes: 22}
  max_climb_m_s: 0.5
stages:
  - takeoff: {height_m: 1.2, timeout_s: 30}
  - acquire_rope: {standoff_cm: 25, tolerance_cm: 3}
  - track_up: {standoff_cm: 25, climb_m_s: 0.25, top_m: 18}
  - land: {descent_m_s: 0.4}
  - inspect
pipeline:
  recognition: paper
  distance: paper
  defects: [paper]
  options:
    paper: {distance_a: -5.751, distance_b: 61.443}
inspection: {undersize_pct: 6, merge_gap_m: 0.3, min_frames: 2}
safety:
  rope_lost: {lost_after_s: 1.0, search_timeout_s: 20, retries: 3}
  descent_margin: 1.3
rope_map: {cells: 11, cell_cm: 5}
output: {dir: flights}
sim:
  seed: 7
  randomise: true
  turbulence: {gust_m_s2: 0.2, correlation_s: 1.5}
  lighting: {torch_power: 1.0, ambient: 0.02}
  faults:
    - {kind: camera_blackout, at_s: 12, duration_s: 1.5}
  defects:
    - {rope: 1, kind: rust, from_m: 4.0, to_m: 4.4, severity: 0.8}
    - {rope: 4, kind: undersize, from_m: 9.0, to_m: 9.5, severity: 0.1}
"""
BASES = [SAMPLE] + [path.read_text(encoding="utf-8") for path in sorted((ROOT / "missions").glob("*.yaml"))]
PROBLEM_LINE = re.compile(r"^(?P<file>.+?):\d+:\d+: .+")
PM = load_plugins()
STAGES = stage_specs(PM)
_WORK_FOLDER = tempfile.TemporaryDirectory(prefix="ropescout-fuzz-")  # removed as the test process exits
WORK = Path(_WORK_FOLDER.name)

SYNTAX = [":", ": ", "-", "- ", "[", "]", "{", "}", ",", "'", '"', "\t", "  ", "\n", "#", "&a", "*a", "*b", "!!python/object:os.system",
          "!!binary", "!!set", "<<: *a", "? ", "|", ">", "%YAML 1.1\n", "---\n", "...\n", "@", "`", "\x00", "\x85", "\ufeff", "\u2028"]
HUGE = st.sampled_from([10**400, -(10**400), 1e308, -1e308, 1.7976931348623157e308, 2**63, "9" * 5000, "x" * 100_000])
WEIRD_FLOATS = st.sampled_from([math.nan, math.inf, -math.inf, -0.0, 5e-324])
SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True), HUGE, WEIRD_FLOATS,
    st.text(max_size=30), st.sampled_from(["yes", "no", "on", "off", "~", "null", "0x1F", "1e3", "1_000", "2024-05-01", ".inf", ".nan"]),
)
VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4), max_leaves=12)


def deep(levels: int) -> Any:
    """A value nested ``levels`` deep."""
    value: Any = 1
    for _ in range(levels):
        value = [value] if levels % 2 else {"a": value}
    return value


def problem_lines_match(error: MissionError, file: str) -> None:
    """Every line of the error is ``FILE:LINE:COL: message`` with the file as given."""
    lines = str(error).splitlines()
    assert lines
    for line in lines:
        match = PROBLEM_LINE.match(line)
        assert match and match["file"] == file, line


def check_text(text: str) -> LoadedMission | None:
    """Load ``text``: a mission, or None after checking the MissionError's lines."""
    try:
        return load_mission_text(text, Path("fuzz.yaml"), plugin_catalogue(PM))
    except MissionError as error:
        problem_lines_match(error, "fuzz.yaml")
        return None


def places(data: Any, path: tuple = ()) -> list[tuple]:
    """Every path into ``data`` (mapping keys and list indices)."""
    found = [path]
    if isinstance(data, dict):
        for key, value in data.items():
            found += places(value, path + (key,))
    elif isinstance(data, list):
        for index, value in enumerate(data):
            found += places(value, path + (index,))
    return found


def parent_and_key(data: Any, path: tuple) -> tuple[Any, Any]:
    container = data
    for part in path[:-1]:
        container = container[part]
    return container, path[-1]


def misspell(name: str, where: int) -> str:
    """``name`` with one letter dropped, doubled or swapped with its neighbour."""
    if len(name) < 2:
        return name + "x"
    i = where % (len(name) - 1)
    return [name[:i] + name[i + 1:], name[:i] + name[i] * 2 + name[i + 1:], name[:i] + name[i + 1] + name[i] + name[i + 2:]][where % 3]


@st.composite
def data_mutations(draw: st.DrawFn) -> str:
    """A base mission with one to three changes to its values and keys, written back as YAML."""
    data = yaml.safe_load(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(places(data)[1:]))
        parent, key = parent_and_key(data, path)
        action = draw(st.sampled_from(["value", "value", "delete", "unknown", "misspell", "deep", "number"]))
        if action == "value":
            parent[key] = draw(VALUES)
        elif action == "number" and isinstance(parent[key], (int, float)) and not isinstance(parent[key], bool):
            factor, offset = draw(st.sampled_from([-1, 0, 0.5, 2, 10, 1000, 1e9])), draw(st.sampled_from([0, -1, 1, 0.001]))
            try:
                parent[key] = parent[key] * factor + offset
            except OverflowError:  # an int past any float (HUGE, drawn by an earlier change): scaled as an int
                parent[key] = parent[key] * 1000 + 1
        elif action == "delete":
            del parent[key]
        elif action == "unknown" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=12))] = draw(SCALARS)
        elif action == "misspell" and isinstance(parent, dict) and isinstance(key, str):
            parent[misspell(key, draw(st.integers(0, 100)))] = parent.pop(key)
        elif action == "deep":
            parent[key] = deep(draw(st.integers(5, 60)))
        if not isinstance(data, dict):
            break
    return yaml.safe_dump(data, allow_unicode=True, width=draw(st.sampled_from([80, 10_000])))


@st.composite
def text_mutations(draw: st.DrawFn) -> str:
    """A base mission's text with YAML syntax damage: characters inserted, deleted or replaced, or cut off."""
    text = draw(st.sampled_from(BASES))
    for _ in range(draw(st.integers(1, 4))):
        at = draw(st.integers(0, len(text)))
        action = draw(st.sampled_from(["insert", "delete", "replace", "cut", "indent"]))
        piece = draw(st.sampled_from(SYNTAX) | st.text(max_size=5))
        if action == "insert":
            text = text[:at] + piece + text[at:]
        elif action == "delete":
            text = text[:at] + text[at + draw(st.integers(1, 20)):]
        elif action == "replace":
            text = text[:at] + piece + text[at + len(piece):]
        elif action == "cut":
            text = text[:at]
        else:
            line_start = text.rfind("\n", 0, at) + 1
            text = text[:line_start] + draw(st.sampled_from([" ", "   ", "\t", ""])) + text[line_start:]
    return text


ODD_FILES = st.sampled_from([
    "", " ", "\n\n", "# only a comment\n", "---\n", "---\n---\n", "~\n", "[]\n", "{}\n", "42\n", "mission\n", "- a\n- b\n",
    "mission: x\nmission: y\n", "a: &a [*a]\n", "x: &x\n  - *x\n", "[" * 3000, "{a: " * 2000, "- " * 3000 + "x",
    "a: &a ['x','x','x','x','x','x','x','x']\n" + "".join(f"{c}: &{c} [{', '.join([f'*{p}'] * 8)}]\n" for p, c in zip("abcdefgh", "bcdefghi")),
    "mission: demo\nbuilding: {rope_length_m: 12}\nstages: [takeoff]\n" + "  " * 10 + "x: 1\n",
    "\ufeffmission: bom\nbuilding: {rope_length_m: 3}\nstages: [takeoff, land]\n",
    "mission: !!python/object/apply:os.system ['echo hi']\n",
    "mission: x\n<<: {a: 1}\n", "!!set\nmission: x\n", "!tagged\n" + SAMPLE, "--- !!map\n" + SAMPLE, "? [a, b]\n: c\n", "1: one\n", "null: x\n", "true: x\n",
])


@st.composite
def binary_files(draw: st.DrawFn) -> bytes:
    """Junk bytes, a base mission with junk bytes spliced in, or a base mission in another encoding."""
    base = draw(st.sampled_from(BASES))
    choice = draw(st.integers(0, 3))
    junk = draw(st.binary(min_size=1, max_size=200))
    if choice == 0:
        return junk
    if choice == 1:
        at = draw(st.integers(0, len(base)))
        return base[:at].encode() + junk + base[at:].encode()
    if choice == 2:
        return base.encode(draw(st.sampled_from(["utf-16", "utf-32", "latin-1", "cp1252"])), errors="replace")
    return b"\x89PNG\r\n\x1a\n" + junk


FUZZ = settings(deadline=None, max_examples=450, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def test_the_bases_are_valid_missions() -> None:
    assert all(check_text(text) is not None for text in BASES)


@pytest.mark.slow
@FUZZ
@given(data_mutations())
def test_mutated_values_and_keys_load_or_fail_with_file_line_col(text: str) -> None:
    check_text(text)


@pytest.mark.slow
@settings(FUZZ, max_examples=400)
@given(text_mutations())
def test_damaged_yaml_syntax_loads_or_fails_with_file_line_col(text: str) -> None:
    check_text(text)


@pytest.mark.slow
@settings(FUZZ, max_examples=150)
@given(binary_files() | ODD_FILES.map(str.encode))
def test_odd_and_binary_files_fail_with_file_line_col(raw: bytes) -> None:
    path = WORK / "fuzz-file.yaml"
    path.write_bytes(raw)
    try:
        load_mission(path, plugin_catalogue(PM))
    except MissionError as error:
        problem_lines_match(error, str(path))


@pytest.mark.slow
@settings(FUZZ, max_examples=8)  # each a whole process; the loader's own fuzz above has the breadth
@given(st.one_of(data_mutations().map(str.encode), text_mutations().map(str.encode), binary_files()))
def test_the_command_line_says_file_line_col_and_exits_2(raw: bytes) -> None:
    path = WORK / "cli-fuzz.yaml"
    path.write_bytes(raw)
    done = subprocess.run([sys.executable, "-m", "mission", "validate", str(path)], capture_output=True, text=True, timeout=60)
    assert "Traceback" not in done.stderr
    assert done.returncode in (0, 2), done.stderr
    if done.returncode == 2:
        for line in done.stderr.splitlines():
            assert PROBLEM_LINE.match(line) and line.startswith(f"{path}:"), line


@pytest.mark.parametrize("seed", range(3))
def test_a_randomised_sample_loads_for_any_seed(seed: int) -> None:
    loaded = load_mission_text(SAMPLE.replace("seed: 7", f"seed: {seed}"), Path("sample.yaml"), plugin_catalogue(PM))
    assert not SimSettings.of(loaded.mission).randomise and 1 <= loaded.mission.ropes.count <= 8
