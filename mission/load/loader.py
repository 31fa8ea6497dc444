"""The mission-file loader: YAML nodes -> plain data with marks -> validation -> problems with line and column.

Every problem a user can make is reported as one ``FILE:LINE:COL: message`` line, all of them at once,
sorted by line. Validation runs in two phases: the file against ``Mission`` (and each stage's parameters
against its stage's model), then the checks that need a whole mission (plugin names and options, flight
budget, defects placed above the rope).
"""

from __future__ import annotations

import copy
import difflib
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, get_args

import yaml
from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

from mission.load.mission_file import FIX_SLACK_M, DroneSettings, Mission, PipelineSettings
from mission.stages import StageParams, StageSpec

Loc = tuple[str | int, ...]
"""A place in the mission as users write it, e.g. ("sim", "defects", 0, "to_m")."""
SIM_SECTION = "sim"
"""The top-level section that belongs to the simulator plugin of that name, validated by its options model."""


@dataclass(frozen=True)
class Catalogue:
    """What the installed plugins offer a mission, as the loader checks it (``mission.host.catalogue`` makes one
    from a plugin manager). The empty catalogue checks the mission file's own model only."""

    stages: Mapping[str, StageSpec] | None = None
    """The stages a mission may list; None: the stages are not checked."""
    options_model: Callable[[str], type[BaseModel] | None] | None = None
    """A plugin's options model by its name (None for no model); None: plugin options are not checked."""
    name_problems: Callable[[Any, Any, Any, Sequence[Any], Any], list[tuple[Loc, str]]] = lambda *names: []
    """Unknown plugin names and drone backend as (place, message), from the names as the file gives them
    (recognition, distance, diameter, defects, backend: raw values, perhaps not even text)."""
    prepare: Callable[[Mission], Mission] = lambda mission: mission
    """The mission as its drone backend will fly it (the simulator draws a randomised shaft for sim.randomise)."""

_YAML_TAG = "tag:yaml.org,2002:"
_STR_TAG = _YAML_TAG + "str"
_MERGE_TAG = _YAML_TAG + "merge"
_TIMESTAMP_TAG = _YAML_TAG + "timestamp"
_PLAIN_TAGS = {
    yaml.ScalarNode: {_YAML_TAG + kind for kind in ("str", "int", "float", "bool", "null", "timestamp")},
    yaml.MappingNode: {_YAML_TAG + "map"},
    yaml.SequenceNode: {_YAML_TAG + "seq"},
}
"""The tags a mission file may use (implicitly or written out), by kind of node."""
_LINE_BREAKS = re.compile("[\n\r\v\f\x1c\x1d\x1e\x85\u2028\u2029]")
"""What ``str.splitlines`` breaks at."""
MAX_VALUES = 100_000
"""More values than any mission needs: the limit that stops an alias bomb."""


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a mission.

    For a ``--set`` override ``file`` is the override, ``line`` is 0 and ``col`` its position among the overrides.
    """

    file: str
    line: int
    col: int
    message: str

    def __str__(self) -> str:
        message = _LINE_BREAKS.sub(lambda found: repr(found.group())[1:-1], self.message)  # one line, whatever a key holds
        if self.line == 0:
            return f"{self.file}: {message}"
        return f"{self.file}:{self.line}:{self.col}: {message}"


class MissionError(Exception):
    """A mission that cannot be flown; ``str()`` is one ``FILE:LINE:COL: message`` line per problem."""

    def __init__(self, problems: Sequence[Problem]) -> None:
        self.problems = sorted(problems, key=lambda problem: (problem.line, problem.col))
        super().__init__("\n".join(str(problem) for problem in self.problems))


@dataclass(frozen=True)
class LoadedMission:
    """A validated mission, the text it came from, and each stage's validated parameters."""

    path: Path
    text: str
    """The file as written, before any ``--set`` override."""
    mission: Mission
    stage_params: tuple[StageParams, ...]
    """Parameters of ``mission.stages``, in order; empty when loaded without stage specs."""
    flown_text: str
    """What a flight records as its mission: ``text``, or every value as YAML when ``--set`` or ``sim.randomise``
    changed the mission (so that ``ropescout inspect`` reads back the mission that was flown)."""


@dataclass(frozen=True)
class _Spot:
    file: str
    line: int
    col: int

    def problem(self, message: str) -> Problem:
        return Problem(self.file, self.line, self.col, message)


@dataclass(frozen=True)
class _StageEntry:
    loc: Loc
    """("stages", index, name), whether the file writes the name bare or with parameters."""
    name: str
    params: dict[str, Any]


class _Marks:
    """Where each place of the mission was written: its key's spot and its value's spot."""

    def __init__(self, file: str) -> None:
        self.file = file
        self._spots: dict[Loc, tuple[_Spot, _Spot]] = {}
        self.unreadable: set[Loc] = set()
        """Places whose value could not be read (already a problem; the model's complaint would repeat it)."""

    def node_spot(self, node: yaml.Node) -> _Spot:
        return _Spot(self.file, node.start_mark.line + 1, node.start_mark.column + 1)

    def record(self, loc: Loc, key: _Spot, value: _Spot) -> None:
        self._spots[loc] = (key, value)

    def override(self, loc: Loc, spot: _Spot) -> None:
        """Point ``loc`` and everything under it at a ``--set`` override."""
        self._spots = {known: spots for known, spots in self._spots.items() if known[: len(loc)] != loc}
        self._spots[loc] = (spot, spot)

    def key(self, loc: Loc) -> _Spot:
        """The spot of the key that names ``loc`` (of the nearest written place above it if not written)."""
        return self._spots[loc][0] if loc in self._spots else self.value(loc)

    def value(self, loc: Loc) -> _Spot:
        """The spot of the value at ``loc``, or of the nearest written place above it."""
        for end in range(len(loc), -1, -1):
            if loc[:end] in self._spots:
                return self._spots[loc[:end]][1]
        return _Spot(self.file, 1, 1)


class _Builder:
    """Plain data from YAML nodes, recording marks and collecting key problems on the way."""

    def __init__(self, loader: yaml.SafeLoader, marks: _Marks) -> None:
        self.loader = loader
        self.marks = marks
        self.problems: list[Problem] = []
        self.values = 0

    def value(self, node: yaml.Node, loc: Loc, key: _Spot | None = None) -> Any:
        spot = self.marks.node_spot(node)
        self.values += 1
        if self.values > MAX_VALUES:  # aliases of aliases grow exponentially ("billion laughs")
            message = f"the file holds more than {MAX_VALUES} values once its aliases are expanded; a mission is far smaller"
            raise MissionError([spot.problem(message)])
        self.marks.record(loc, key or spot, spot)
        if node.tag not in _PLAIN_TAGS[type(node)]:
            tag = node.tag.replace(_YAML_TAG, "!!")
            return self.unreadable(loc, spot, f"the YAML tag {tag} is not allowed here")
        if isinstance(node, yaml.MappingNode):
            return self.mapping(node, loc)
        if isinstance(node, yaml.SequenceNode):
            return [self.value(item, loc + (index,)) for index, item in enumerate(node.value)]
        return self.scalar(node, loc)

    def mapping(self, node: yaml.MappingNode, loc: Loc) -> dict[str, Any]:
        result: dict[str, Any] = {}
        for key_node, value_node in node.value:
            name = self.key_name(key_node, loc)
            if name is None:
                continue
            spot = self.marks.node_spot(key_node)
            if name in result:
                first = self.marks.key(loc + (name,))
                self.problems.append(spot.problem(f"{_at(loc)}duplicate key {name!r} (first at line {first.line})"))
                continue
            result[name] = self.value(value_node, loc + (name,), spot)
        return result

    def key_name(self, node: yaml.Node, loc: Loc) -> str | None:
        """The key as text, or None after recording why it is not a usable key."""
        if isinstance(node, yaml.ScalarNode) and node.tag == _STR_TAG:
            return node.value
        if node.tag == _MERGE_TAG:
            message = "merge keys '<<' are not supported; write the keys out (anchors and aliases are fine)"
        elif isinstance(node, yaml.ScalarNode):
            kind = node.tag.rsplit(":", 1)[-1]
            message = f"key {node.value!r} is read as {kind}, not a name; put it in quotes if you mean the text"
        else:
            message = "a key must be a name, not a list or mapping"
        self.problems.append(self.marks.node_spot(node).problem(_at(loc) + message))
        return None

    def scalar(self, node: yaml.ScalarNode, loc: Loc) -> Any:
        if node.tag == _TIMESTAMP_TAG:
            return node.value  # a date is text to a mission (e.g. a mission named 2024-05-01)
        try:
            return self.loader.construct_object(node)
        except (ValueError, LookupError):  # e.g. an integer of more than 4300 digits, or '!!bool maybe'
            kind = node.tag.rsplit(":", 1)[-1]
            return self.unreadable(loc, self.marks.node_spot(node), f"cannot read {_show(node.value)} as {kind}")

    def unreadable(self, loc: Loc, spot: _Spot, message: str) -> None:
        self.problems.append(spot.problem(_at(loc) + message))
        self.marks.unreadable.add(loc)


def load_mission(path: Path, catalogue: Catalogue = Catalogue(), overrides: Sequence[str] = ()) -> LoadedMission:
    """Load and check a mission file; raises ``MissionError`` listing every problem found."""
    path = Path(path)
    return load_mission_text(_read(path), path, catalogue, overrides)


def load_mission_text(text: str, path: Path, catalogue: Catalogue = Catalogue(), overrides: Sequence[str] = ()) -> LoadedMission:
    """Check a mission given as text (``path`` names it in the problems); raises ``MissionError``."""
    data, marks, problems = _compose(text, str(path))
    data, overridden = _apply(data, overrides)
    for position, (loc, override) in enumerate(overridden, 1):
        marks.override(loc, _Spot(f"--set {override}", 0, position))
    entries, entry_problems = _stage_entries(data.get("stages"), marks)
    problems += entry_problems
    params: list[StageParams] = []
    if catalogue.stages is not None:
        params, stage_problems = _check_stages(entries, catalogue.stages, marks)
        problems += stage_problems
    problems += _plugin_name_problems(data, catalogue, marks)
    try:
        mission = Mission.model_validate(_with_model_stages(data, entries))
    except ValidationError as exc:
        plugin_sections = _section_problems(data, catalogue, marks, None)
        raise MissionError(problems + _from_validation(exc, (), Mission, marks) + plugin_sections) from None
    problems += _whole_mission_problems(mission, catalogue, marks)
    if catalogue.stages is not None:
        problems += _standoff_problems(mission, entries, catalogue.stages, marks)
    if problems:
        raise MissionError(problems)
    flown = _prepared(mission, catalogue, marks)
    flown_text = mission_yaml(flown) if overrides or flown != mission else text
    return LoadedMission(path=Path(path), text=text, mission=flown, stage_params=tuple(params), flown_text=flown_text)


def mission_yaml(mission: Mission) -> str:
    """The mission as YAML that loads back to the same mission (stages in the file's ``name: params`` form)."""
    data = mission.model_dump()
    data["stages"] = [{stage.name: stage.params} for stage in mission.stages]
    header = "# The mission as flown: every value, after --set overrides and what the drone backend drew (sim.randomise).\n"
    return header + yaml.safe_dump(data, sort_keys=False, allow_unicode=True)


def apply_overrides(data: dict[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """A copy of the mission data with each ``key.path=value`` override applied; raises ``MissionError``."""
    return _apply(data, overrides)[0]


def shortest_flight_min(rope_length_m: float, drone: DroneSettings) -> float:
    """Minutes needed to climb the rope and come back down at the drone's top speeds, with no stops."""
    return rope_length_m * (1 / drone.max_climb_m_s + 1 / drone.max_descent_m_s) / 60


def error_text(error: ErrorDetails) -> str:
    """A pydantic error as plain words for a lift engineer, e.g. ``must be greater than 0 (got -5)``."""
    text = _PLAIN.get(error["type"]) or _plain_words(error["msg"])
    shown = None if error["type"] == "value_error" else _show(error.get("input"))  # a rule's own words name the value
    return f"{text} (got {shown})" if shown is not None else text


# -- reading and composing ----------------------------------------------------------------------------


def _read(path: Path) -> str:
    """The file's text, or a ``MissionError`` with one clear line."""
    at_start = _Spot(str(path), 1, 1)
    if path.is_dir():
        raise MissionError([at_start.problem("this is a folder, not a mission file")])
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise MissionError([at_start.problem("no such file")]) from None
    except OSError as exc:
        raise MissionError([at_start.problem(f"cannot read the file: {exc.strerror or exc}")]) from None
    if b"\0" in raw:
        raise MissionError([at_start.problem("this is a binary file, not a YAML mission file")])
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        col = exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1
        message = f"not UTF-8 text (byte 0x{raw[exc.start]:02x}); save the file as UTF-8"
        raise MissionError([Problem(str(path), line, col, message)]) from None


def _compose(text: str, file: str) -> tuple[dict[str, Any], _Marks, list[Problem]]:
    """The file's top-level mapping as plain data, its marks, and the key problems found on the way."""
    marks = _Marks(file)
    try:
        loader = yaml.SafeLoader(text)  # checks every character first
        root = loader.get_single_node()
        if root is None:
            raise MissionError(
                [_Spot(file, 1, 1).problem("the file is empty; a mission needs at least mission, building and stages")]
            )
        if not isinstance(root, yaml.MappingNode):
            message = "a mission file is a mapping of sections (mission:, building:, stages:, ...), not a single value or a list"
            raise MissionError([marks.node_spot(root).problem(message)])
        builder = _Builder(loader, marks)
        data = builder.value(root, ())
        if data is None:  # the whole mapping carries a tag that is not allowed
            raise MissionError(builder.problems)
    except yaml.YAMLError as exc:
        raise MissionError([_syntax_problem(exc, text, file)]) from None
    except RecursionError:
        raise MissionError([_Spot(file, 1, 1).problem("the file is nested too deeply (or an alias refers to itself)")]) from None
    return data, marks, builder.problems


def _syntax_problem(exc: yaml.YAMLError, text: str, file: str) -> Problem:
    """A YAML error at the place the parser points to."""
    if isinstance(exc, yaml.reader.ReaderError):
        line = text.count("\n", 0, exc.position) + 1
        col = exc.position - (text.rfind("\n", 0, exc.position) + 1) + 1
        return Problem(file, line, col, f"YAML: {_yaml_reason(exc)}")
    mark = getattr(exc, "problem_mark", None)
    if mark is None:
        return Problem(file, 1, 1, f"YAML: {_yaml_reason(exc)}")
    return Problem(file, mark.line + 1, mark.column + 1, f"YAML: {_yaml_reason(exc)}")


def _yaml_reason(exc: yaml.YAMLError) -> str:
    """A YAML error in one line, e.g. "while scanning a simple key at line 3, column 1, could not find expected ':'"."""
    if isinstance(exc, yaml.reader.ReaderError):
        return f"character #x{exc.character:04x} is not allowed in a mission file"
    if not isinstance(exc, yaml.MarkedYAMLError):
        return str(exc).splitlines()[0]
    reason = exc.problem or ""
    if exc.context and exc.context_mark is not None:
        reason = f"{exc.context} at line {exc.context_mark.line + 1}, column {exc.context_mark.column + 1}, {reason}"
    if "'\\t'" in reason:
        reason += "; indent with spaces, not tabs"
    return reason


# -- overrides ----------------------------------------------------------------------------------------


def _apply(data: dict[str, Any], overrides: Sequence[str]) -> tuple[dict[str, Any], list[tuple[Loc, str]]]:
    """The data with the overrides applied, and the place each override set."""
    data = copy.deepcopy(data)
    placed: list[tuple[Loc, str]] = []
    problems: list[Problem] = []
    for position, text in enumerate(overrides, 1):
        try:
            placed.append((_apply_one(data, text), text))
        except _OverrideError as exc:
            problems.append(Problem(f"--set {text}", 0, position, str(exc)))
    if problems:
        raise MissionError(problems)
    return data, placed


class _OverrideError(Exception):
    """Why one ``--set`` override cannot be applied."""


def _apply_one(data: dict[str, Any], text: str) -> Loc:
    """Apply one ``key.path=value`` to ``data`` and return the place it set."""
    key, equals, raw_value = text.partition("=")
    names = key.strip().split(".")
    if not equals or not all(names):
        raise _OverrideError("write it as key.path=value, e.g. drone.flight_budget_min=20")
    value = _override_value(raw_value)
    container: Any = data
    loc: Loc = ()
    for name in names[:-1]:
        place = _child_place(container, name, loc)
        loc += (place,)
        if isinstance(container, dict) and container.get(place) is None:
            container[place] = {}
        container = container[place]
    place = _child_place(container, names[-1], loc)
    container[place] = value
    return loc + (place,)


def _override_value(raw: str) -> Any:
    """The value of an override, read as a value in the file would be."""
    try:
        loader = yaml.SafeLoader(raw)
        node = loader.get_single_node()
        builder = _Builder(loader, _Marks("--set"))
        value = None if node is None else builder.value(node, ())
    except yaml.YAMLError as exc:
        raise _OverrideError(f"the value is not valid YAML ({_yaml_reason(exc)})") from None
    if builder.problems:
        raise _OverrideError(builder.problems[0].message)
    return value


def _child_place(container: Any, name: str, loc: Loc) -> str | int:
    """The key (or list index) that ``name`` means inside ``container``."""
    if isinstance(container, dict):
        return name
    if not isinstance(container, list):
        raise _OverrideError(f"{_dotted(loc)} is a value, not a section, so it has no key {name!r}")
    if not (name.isdigit() and int(name) < len(container)):
        raise _OverrideError(f"{_dotted(loc)} is a list of {len(container)}; {name!r} is not an index below {len(container)}")
    return int(name)


# -- stages -------------------------------------------------------------------------------------------


def _stage_entries(raw: Any, marks: _Marks) -> tuple[list[_StageEntry | None], list[Problem]]:
    """The ``stages`` entries as names and parameters (None for a malformed entry, which is a problem)."""
    if not isinstance(raw, list):
        return [], []  # missing or not a list: the model says so
    entries: list[_StageEntry | None] = []
    problems: list[Problem] = []
    for index, item in enumerate(raw):
        entry, message = _stage_entry(index, item)
        entries.append(entry)
        if message:
            problems.append(marks.value(("stages", index)).problem(f"stages[{index}]: {message}"))
    return entries, problems


def _stage_entry(index: int, item: Any) -> tuple[_StageEntry | None, str | None]:
    """One entry, or None and why the entry is malformed."""
    if isinstance(item, str):
        return _StageEntry(("stages", index, item), item, {}), None
    if not isinstance(item, dict):
        return None, f"write a stage name, or 'name: {{parameters}}' (got {_show(item) or 'a list'})"
    if len(item) != 1:
        keys = ", ".join(item) or "none"
        return None, f"one stage per entry, with its parameters indented under its name (found keys: {keys})"
    ((name, params),) = item.items()
    if params is None:
        params = {}
    if not isinstance(params, dict):
        return None, f"the parameters of {name!r} must be 'key: value' lines (got {_show(params) or 'a list'})"
    return _StageEntry(("stages", index, name), name, params), None


def _with_model_stages(data: dict[str, Any], entries: list[_StageEntry | None]) -> dict[str, Any]:
    """The data with ``stages`` in the model's form, ``{name, params}`` (malformed entries left out)."""
    if not isinstance(data.get("stages"), list):
        return data
    return {**data, "stages": [{"name": entry.name, "params": entry.params} for entry in filter(None, entries)]}


def _check_stages(
    entries: list[_StageEntry | None], stages: dict[str, StageSpec], marks: _Marks
) -> tuple[list[StageParams], list[Problem]]:
    """Each stage's validated parameters, and the unknown stages and bad parameters."""
    params: list[StageParams] = []
    problems: list[Problem] = []
    for entry in filter(None, entries):
        spec = stages.get(entry.name)
        if spec is None:
            known = sorted(stages)
            message = f"unknown stage {entry.name!r}{_did_you_mean(entry.name, known)}; known: {', '.join(known)}"
            problems.append(marks.key(entry.loc).problem(f"{_dotted(entry.loc[:2])}: {message}"))
            continue
        try:
            params.append(spec.params_model.model_validate(entry.params))
        except ValidationError as exc:
            problems += _from_validation(exc, entry.loc, spec.params_model, marks)
    return params, problems


# -- whole-mission checks -----------------------------------------------------------------------------


def _prepared(mission: Mission, catalogue: Catalogue, marks: _Marks) -> Mission:
    """The mission as its backend will fly it; a variant the model refuses (a randomised shaft that cannot be
    flown) is a problem at ``sim.randomise``, where the drawing was asked for."""
    try:
        return catalogue.prepare(mission)
    except ValidationError as exc:
        error = exc.errors(include_url=False)[0]
        message = f"the drone backend drew a mission that cannot be flown: {_at(tuple(error['loc']))}{error_text(error)}"
        raise MissionError([marks.value((SIM_SECTION, "randomise")).problem(f"sim.randomise: {message}")]) from None


def _whole_mission_problems(mission: Mission, catalogue: Catalogue, marks: _Marks) -> list[Problem]:
    """Checks that need the whole validated mission."""
    problems = _budget_problems(mission, marks) + _unused_options(mission, marks)
    return problems + _plugin_problems(mission, catalogue, marks)


def _budget_problems(mission: Mission, marks: _Marks) -> list[Problem]:
    """The flight budget must cover the climb and the descent at top speed."""
    drone = mission.drone
    needed = shortest_flight_min(mission.building.rope_length_m, drone)
    if needed <= drone.flight_budget_min:
        return []
    minimum = math.ceil(needed * 10) / 10
    message = (
        f"drone.flight_budget_min: {drone.flight_budget_min:g} min is too short; climbing "
        f"{mission.building.rope_length_m:g} m at {drone.max_climb_m_s:g} m/s and coming down at "
        f"{drone.max_descent_m_s:g} m/s needs at least {minimum:g} min with no stops"
    )
    return [marks.value(("drone", "flight_budget_min")).problem(message)]


def _standoff_problems(mission: Mission, entries: list[_StageEntry | None], stages: dict[str, StageSpec], marks: _Marks) -> list[Problem]:
    """Every stage's stand-off (written or its default) must be one at which a rope sighting still corrects
    the position: beyond ``safety.cage.fix_within_m`` the cage flies blind on dead reckoning (issue 10)."""
    fix_within_m = mission.safety.cage.fix_within_m
    largest_cm = 100 * (fix_within_m - FIX_SLACK_M)
    problems = []
    for entry in filter(None, entries):
        spec = stages.get(entry.name)
        if spec is None:
            continue
        try:
            standoff_cm = getattr(spec.params_model.model_validate(entry.params), "standoff_cm", None)
        except ValidationError:  # reported by _check_stages
            continue
        if standoff_cm is None or standoff_cm <= largest_cm + 1e-9:
            continue
        loc = entry.loc + ("standoff_cm",)
        message = (
            f"{_dotted(loc)}: a stand-off of {standoff_cm:g} cm is beyond where rope sightings correct the position: "
            f"safety.cage.fix_within_m is {fix_within_m:g} m, which allows at most {largest_cm:g} cm; lower the "
            f"stand-off, or raise fix_within_m as far as the distance plugin is trusted"
        )
        problems.append(marks.value(loc).problem(message))
    return problems


def _unused_options(mission: Mission, marks: _Marks) -> list[Problem]:
    """Options given for a plugin that the pipeline does not use are a misspelling or left-over."""
    spec = mission.pipeline
    used = sorted({spec.recognition, spec.distance, *spec.defects})
    problems = []
    for name in spec.options:
        if name not in used:
            loc = ("pipeline", "options", name)
            message = (
                f"{_dotted(loc)}: plugin {name!r} is not in this pipeline{_did_you_mean(name, used)}; used: {', '.join(used)}"
            )
            problems.append(marks.key(loc).problem(message))
    return problems


def _plugin_name_problems(data: Any, catalogue: Catalogue, marks: _Marks) -> list[Problem]:
    """Unknown plugin names and drone backend, read from the file as written (so that they are reported with
    every other problem, not after the rest is fixed); a section of the wrong shape is the model's to report."""
    def section(name: str) -> dict[str, Any]:
        value = data.get(name, {}) if isinstance(data, dict) else {}
        return value if isinstance(value, dict) else {}

    pipeline, defaults = section("pipeline"), PipelineSettings()
    defects = pipeline.get("defects", defaults.defects)
    found = catalogue.name_problems(
        pipeline.get("recognition", defaults.recognition), pipeline.get("distance", defaults.distance),
        pipeline.get("diameter", defaults.diameter), defects if isinstance(defects, list) else [],
        section("drone").get("backend", DroneSettings().backend),
    )
    return [marks.value(loc).problem(_at(loc) + message) for loc, message in found]


def _plugin_problems(mission: Mission, catalogue: Catalogue, marks: _Marks) -> list[Problem]:
    """Plugin settings their plugin rejects in the context of the whole mission (each plugin's
    ``pipeline.options`` and the simulator's ``sim`` section; the names were checked on the file as written)."""
    return _section_problems(mission.model_dump(), catalogue, marks, mission)


def _section_problems(data: dict[str, Any], catalogue: Catalogue, marks: _Marks, mission: Mission | None) -> list[Problem]:
    """Problems the plugins' own models find in their sections of the mission data, validated with ``mission`` as
    context when it is known (rules that need the whole mission check it then) or on their own when it is not."""
    if catalogue.options_model is None:
        return []
    pipeline, sim = data.get("pipeline"), data.get(SIM_SECTION)
    options = pipeline.get("options") if isinstance(pipeline, dict) else None
    sections: list[tuple[Loc, str, Any]] = []
    if isinstance(options, dict):
        sections += [(("pipeline", "options", name), name, raw) for name, raw in options.items()]
    if sim:
        sections.append(((SIM_SECTION,), SIM_SECTION, sim))
    problems: list[Problem] = []
    for loc, name, raw in sections:
        model = catalogue.options_model(str(name))
        if model is None:
            continue
        try:
            model.model_validate(raw, context={"mission": mission} if mission is not None else None)
        except ValidationError as exc:
            problems += _from_validation(exc, loc, model, marks)
    return problems


# -- pydantic errors to problems ----------------------------------------------------------------------


def _from_validation(exc: ValidationError, base: Loc, model: type[BaseModel] | None, marks: _Marks) -> list[Problem]:
    """Problems at the line and column of each error of a model validated at ``base``."""
    problems: list[Problem] = []
    missing: dict[Loc, list[str]] = {}
    for error in exc.errors(include_url=False):
        loc = base + tuple(error["loc"])
        if loc in marks.unreadable:
            continue
        if error["type"] == "missing":
            missing.setdefault(loc[:-1], []).append(repr(loc[-1]))
        else:
            problems.append(_from_error(error, base, model, marks))
    for parent, names in missing.items():
        keys = f"key {names[0]}" if len(names) == 1 else f"keys {', '.join(names)}"
        problems.append(marks.value(parent).problem(f"{_at(parent)}missing required {keys}"))
    return problems


def _from_error(error: ErrorDetails, base: Loc, model: type[BaseModel] | None, marks: _Marks) -> Problem:
    """An unknown key at its key, anything else (but a missing key) at its value."""
    inner = tuple(error["loc"])
    loc = base + inner
    parent = loc[:-1]
    if error["type"] == "extra_forbidden":
        name = str(loc[-1])
        where = f"in {_dotted(parent)}" if parent else "at the top level"
        section = _section_model(model, inner[:-1])
        known = list(section.model_fields) if section else []
        listed = f"; known: {', '.join(known)}" if known else ""
        return marks.key(loc).problem(f"unknown key {name!r} {where}{_did_you_mean(name, known)}{listed}")
    return marks.value(loc).problem(_at(loc) + error_text(error))


def _section_model(model: type[BaseModel] | None, loc: Loc) -> type[BaseModel] | None:
    """The model of the section at ``loc`` inside ``model`` (through lists and optionals), if it is one."""
    annotation: Any = model
    for part in loc:
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            field = annotation.model_fields.get(str(part))
            annotation = field.annotation if field else None
        else:  # list[X], dict[str, X], X | None: step into X
            args = [arg for arg in get_args(annotation) if arg is not type(None)]
            annotation = args[-1] if args else None
    return annotation if isinstance(annotation, type) and issubclass(annotation, BaseModel) else None


_PLAIN = {
    "float_type": "must be a number",
    "float_parsing": "must be a number",
    "int_type": "must be a whole number",
    "int_parsing": "must be a whole number",
    "int_from_float": "must be a whole number",
    "string_type": "must be text; put it in quotes",
    "bool_type": "must be true or false",
    "bool_parsing": "must be true or false",
    "dict_type": "must be a section of 'key: value' lines",
    "model_type": "must be a section of 'key: value' lines",
    "model_attributes_type": "must be a section of 'key: value' lines",
    "list_type": "must be a list of '- item' lines",
}


def _plain_words(msg: str) -> str:
    """Pydantic's wording turned to 'must ...' ('Input should be greater than 0' -> 'must be greater than 0')."""
    msg = msg.removeprefix("Value error, ").replace(" after validation", "")
    return re.sub(r"^\w+ should ", "must ", msg)


def _show(value: Any) -> str | None:
    """A scalar as the user would write it in YAML (shortened), or None for sections and lists."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if not isinstance(value, (int, float, str)):
        return None
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _dotted(loc: Loc) -> str:
    """``("sim", "defects", 0, "to_m")`` -> ``sim.defects[0].to_m``."""
    text = ""
    for part in loc:
        text += f"[{part}]" if isinstance(part, int) else f".{part}" if text else str(part)
    return text


def _at(loc: Loc) -> str:
    """The prefix naming a place in a message, e.g. ``drone.flight_budget_min: `` (nothing at the top)."""
    return f"{_dotted(loc)}: " if loc else ""


def _did_you_mean(name: str, known: Sequence[str]) -> str:
    close = difflib.get_close_matches(name, known, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""
