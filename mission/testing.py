"""pytest fixtures for plugin authors: a simulated drone in a small shaft, labelled frames, in-process flights.

ropescout registers this module as a pytest plugin (entry point ``pytest11``), so wherever ropescout is
installed these fixtures are there without an import (``pytest -p no:ropescout`` turns them off):

- ``sim_drone``: a ``SimShaft``, a simulated drone in a 3 m shaft on simulated time, with the
  ``FlightContext`` a stage is built with and ``tick()`` to run a behaviour tick by tick;
- ``labelled_frames``: a folder of simulated frames of that shaft with ``labels.jsonl`` and ``camera.json``
  (DESIGN.md's format), made once per test session: read it, do not write to it;
- ``fly_mission``: ``fly_mission(mission, plugins={...})`` flies a mission (a dict or a file) in-process in
  the simulator and returns ``Flown(exit_code, report, flight_dir)``.

Plugins passed as ``plugins={"name": module}`` are registered beside the installed ones, so a plugin can be
tested before it is installed. ``ROPESCOUT_LOAD_PLUGINS`` and ``ROPESCOUT_BLOCK_PLUGINS`` apply as for the CLI.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, NamedTuple

import pluggy
import py_trees
import pytest
import yaml
from py_trees.common import Access, Status

from mission.clock import SimClock
from mission.flight.commands import send_command
from mission.tree.context import BLACKBOARD_COMMAND, BLACKBOARD_PERCEPTION, BLACKBOARD_TELEMETRY, FlightContext
from mission.flight.executive import Flight, new_flight_dir
from mission.load.loader import LoadedMission, load_mission, load_mission_text
from mission.load.mission_file import Mission
from mission.host.catalogue import plugin_catalogue
from mission.host.manager import check_hooks, load_plugins
from mission.sim import SimDrone, write_dataset
from mission.types import PerceptionResult, Telemetry

SMALL_SHAFT: dict[str, Any] = {
    "mission": "small-shaft",
    "building": {"name": "ropescout test shaft", "rope_length_m": 3.0, "shaft": {"width_m": 1.8, "depth_m": 1.6}},
    "ropes": {"count": 4, "nominal_diameter_mm": 10, "spacing_mm": 45, "lay_length_mm": 65},
    "drone": {"backend": "sim", "flight_budget_min": 10},
    "stages": [
        {"takeoff": {"height_m": 1.0}},
        {"acquire_rope": {"standoff_cm": 25}},
        {"track_up": {"standoff_cm": 25, "climb_m_s": 0.3}},
        "land",
        "inspect",
    ],
    "pipeline": {
        "recognition": "paper",
        "distance": "paper",
        "diameter": "paper",
        "defects": ["paper"],
        "options": {"paper": {"distance_a": -5.751, "distance_b": 61.443}},  # fitted to the simulator's torch
    },
    "sim": {"seed": 1},
}
"""The mission of the fixtures, as a mission file would say it: 3 m of four 10 mm ropes in the simulator."""
LABELLED_FRAME_COUNT = 30
NO_PLUGINS: Mapping[str, object] = MappingProxyType({})


def small_shaft(**sections: Any) -> dict[str, Any]:
    """A copy of ``SMALL_SHAFT`` with whole top-level sections replaced, e.g. ``small_shaft(stages=[...])``."""
    return copy.deepcopy({**SMALL_SHAFT, **sections})


def mission_text(mission: Mapping[str, Any]) -> str:
    """A mission dict as the YAML text of a mission file."""
    return yaml.safe_dump(dict(mission), sort_keys=False)


def load_small_shaft(**sections: Any) -> Mission:
    """The small shaft (with ``sections`` replaced) as a validated ``Mission``."""
    return load_mission_text(mission_text(small_shaft(**sections)), Path("small-shaft.yaml")).mission


# -- sim_drone ----------------------------------------------------------------------------------------


@dataclass
class SimShaft:
    """A simulated drone in a small shaft on simulated time, and the flight context stages are built with."""

    mission: Mission
    clock: SimClock
    drone: SimDrone
    context: FlightContext
    events: list[tuple[float, str]] = field(default_factory=list)
    """What ``context.event()`` logged, as (time, what)."""

    @classmethod
    def start(cls, mission: Mission, seed: int = 0) -> "SimShaft":
        """A connected drone on the floor of ``mission``'s shaft, at time 0."""
        clock = SimClock()
        drone = SimDrone(mission, clock, seed)
        drone.connect()
        events: list[tuple[float, str]] = []
        context = FlightContext(mission, clock, on_event=lambda t_s, what: events.append((t_s, what)))
        return cls(mission, clock, drone, context, events)

    @property
    def period_s(self) -> float:
        """One control period (the tree's tick) in seconds."""
        return 1.0 / self.mission.drone.control_hz

    def advance(self, seconds: float) -> Telemetry:
        """Let ``seconds`` of simulated time pass with the drone's current setpoint; the latest telemetry."""
        self.clock.advance(seconds)
        return self.drone.telemetry()

    def tick(self, behaviour: py_trees.behaviour.Behaviour, perception: PerceptionResult | None = None) -> Status:
        """Publish telemetry (and ``perception``) on the blackboard as the executive does, tick ``behaviour``
        once, send the command it asked for, then let one control period pass."""
        board = py_trees.blackboard.Client(name="sim_drone")
        for key in (BLACKBOARD_TELEMETRY, BLACKBOARD_PERCEPTION, BLACKBOARD_COMMAND):
            board.register_key(key, access=Access.WRITE)
        telemetry = self.drone.telemetry()
        self.context.pose.integrate_telemetry(telemetry)
        board.set(BLACKBOARD_TELEMETRY, telemetry)
        board.set(BLACKBOARD_PERCEPTION, perception)
        board.set(BLACKBOARD_COMMAND, None)
        behaviour.tick_once()
        send_command(self.drone, self.mission.drone, board.get(BLACKBOARD_COMMAND))
        self.clock.advance(self.period_s)
        return behaviour.status


@pytest.fixture
def sim_drone() -> Iterator[SimShaft]:
    """A simulated drone on the floor of a 3 m shaft of four ropes (``SMALL_SHAFT``), on simulated time."""
    py_trees.blackboard.Blackboard.clear()
    shaft = SimShaft.start(load_small_shaft())
    yield shaft
    shaft.drone.close()
    py_trees.blackboard.Blackboard.clear()


# -- labelled_frames ----------------------------------------------------------------------------------


@pytest.fixture(scope="session")
def labelled_frames(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder of ``LABELLED_FRAME_COUNT`` simulated frames with ``labels.jsonl`` and ``camera.json`` (read-only)."""
    folder = tmp_path_factory.mktemp("labelled-frames")
    write_dataset(load_small_shaft(), folder, LABELLED_FRAME_COUNT, seed=0)
    return folder


# -- fly_mission --------------------------------------------------------------------------------------


class Flown(NamedTuple):
    """What an in-process flight left: its exit code (as ``ropescout run``'s), report.json's content, its folder."""

    exit_code: int
    report: dict[str, Any]
    flight_dir: Path


def plugin_manager(plugins: Mapping[str, object] = NO_PLUGINS) -> pluggy.PluginManager:
    """The installed plugins (as the CLI loads them) plus ``plugins`` registered by name, checked."""
    pm = load_plugins()
    for name, plugin in plugins.items():
        if pm.get_plugin(name) is not plugin:
            pm.register(plugin, name=name)
    check_hooks(pm)
    return pm


def load_for_flight(mission: Mapping[str, Any] | Path | str, pm: pluggy.PluginManager, seed: int | None = None) -> LoadedMission:
    """A mission dict or file, checked as ``ropescout run [--seed N]`` checks it (raises ``MissionError``)."""
    overrides = [] if seed is None else [f"sim.seed={seed}"]
    if isinstance(mission, Mapping):
        name = Path(f"{mission.get('mission', 'mission')}.yaml")
        return load_mission_text(mission_text(mission), name, plugin_catalogue(pm), overrides)
    return load_mission(Path(mission), plugin_catalogue(pm), overrides)


def fly(mission: Mapping[str, Any] | Path | str, out_dir: Path, plugins: Mapping[str, object] = NO_PLUGINS, seed: int | None = None) -> Flown:
    """Fly ``mission`` in-process in the simulator with the installed plugins plus ``plugins``, as ``ropescout run`` would."""
    pm = plugin_manager(plugins)
    loaded = load_for_flight(mission, pm, seed)
    flown = loaded.mission
    flight_dir = new_flight_dir(Path(out_dir), flown.mission)
    result = Flight(flown, loaded.flown_text, pm, flight_dir).run()
    return Flown(result.exit_code, result.report, result.flight_dir)


@pytest.fixture
def fly_mission(tmp_path: Path) -> Callable[..., Flown]:
    """``fly_mission(mission, plugins={}, seed=None)``: fly a mission dict or file in-process; returns ``Flown``."""

    def fly_here(mission: Mapping[str, Any] | Path | str, plugins: Mapping[str, object] = NO_PLUGINS, seed: int | None = None) -> Flown:
        return fly(mission, tmp_path / "flights", plugins, seed)

    return fly_here
