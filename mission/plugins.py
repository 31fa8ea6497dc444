"""Plugin loading (entry-point group ``ropescout``) and the perception pipeline a mission selects by name."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import pluggy
from pydantic import BaseModel, ValidationError

from mission import PROJECT, __version__, builtin_stages, hookspecs
from mission.drone import DroneBackend
from mission.mission_file import Mission
from mission.stages import StageSpec
from mission.types import Defect, Frame, RopeDetection, Telemetry


class PluginError(Exception):
    """A plugin could not be loaded or does not fit its hook specifications."""


def load_plugins() -> pluggy.PluginManager:
    """A plugin manager with every installed ``ropescout`` entry point loaded and checked."""
    pm = pluggy.PluginManager(PROJECT)
    pm.add_hookspecs(hookspecs)
    pm.register(builtin_stages, name="builtin")
    try:
        pm.load_setuptools_entrypoints(PROJECT)
    except Exception as exc:  # an entry point that fails to import
        raise PluginError(f"a ropescout plugin failed to load: {type(exc).__name__}: {exc}") from exc
    try:
        pm.check_pending()
    except pluggy.PluginValidationError as exc:
        raise PluginError(f"plugin {exc.plugin_name!r}: {exc}") from exc
    return pm


def plugin_names(pm: pluggy.PluginManager, hook_name: str) -> list[str]:
    """Names of the plugins that implement ``hook_name``, sorted."""
    hook = getattr(pm.hook, hook_name)
    return sorted(pm.get_name(impl.plugin) for impl in hook.get_hookimpls())


def unknown_name_message(kind: str, name: str, known: list[str]) -> str:
    return f"unknown {kind} {name!r}; installed: {', '.join(known) or 'none'}"


def _only(pm: pluggy.PluginManager, hook_name: str, name: str) -> Any:
    """A caller of ``hook_name`` restricted to the plugin called ``name``."""
    others = [plugin for plugin_name, plugin in pm.list_name_plugin() if plugin_name != name]
    return pm.subset_hook_caller(hook_name, remove_plugins=others)


def options_for(pm: pluggy.PluginManager, name: str, raw: dict[str, Any]) -> Any:
    """Validate ``pipeline.options.<name>`` against the plugin's own model (raises ``ValidationError``)."""
    model: type[BaseModel] | None = _only(pm, "ropescout_options_model", name)()
    if model is None:
        return dict(raw)
    return model.model_validate(raw)


@dataclass
class Pipeline:
    """The perception jobs of one mission, each bound to the plugin the mission names for it."""

    mission: Mission
    recognise: Callable[..., list[RopeDetection] | None]
    distance: Callable[..., float | None]
    diameter: Callable[..., float | None]
    defect_callers: list[tuple[str, Callable[..., list[list[Defect]]], Any]]
    recognition_options: Any
    distance_options: Any
    diameter_options: Any

    @classmethod
    def from_mission(cls, pm: pluggy.PluginManager, mission: Mission) -> "Pipeline":
        """Bind each job to its named plugin. Raises ``PluginError`` for an unknown name."""
        spec = mission.pipeline
        problems = check_pipeline_names(pm, mission)
        if problems:
            raise PluginError("; ".join(message for _path, message in problems))

        def options(name: str) -> Any:
            try:
                return options_for(pm, name, spec.options.get(name, {}))
            except ValidationError as exc:
                raise PluginError(f"pipeline.options.{name}: {exc.errors()[0]['msg']}") from exc

        return cls(
            mission=mission,
            recognise=_only(pm, "ropescout_recognise_ropes", spec.recognition),
            distance=_only(pm, "ropescout_estimate_distance", spec.distance),
            diameter=_only(pm, "ropescout_measure_diameter", spec.diameter),
            defect_callers=[(name, _only(pm, "ropescout_detect_defects", name), options(name)) for name in spec.defects],
            recognition_options=options(spec.recognition),
            distance_options=options(spec.distance),
            diameter_options=options(spec.diameter),
        )

    def find_ropes(self, frame: Frame, telemetry: Telemetry | None) -> list[RopeDetection]:
        return list(self.recognise(frame=frame, telemetry=telemetry, options=self.recognition_options) or [])

    def distance_cm(self, frame: Frame, detection: RopeDetection, telemetry: Telemetry | None) -> float | None:
        return self.distance(frame=frame, detection=detection, telemetry=telemetry, options=self.distance_options)

    def diameter_mm(self, frame: Frame, detection: RopeDetection, distance_cm: float | None) -> float | None:
        return self.diameter(frame=frame, detection=detection, distance_cm=distance_cm, options=self.diameter_options)

    def defects(self, frame: Frame, detection: RopeDetection, distance_cm: float | None) -> list[Defect]:
        """Every selected defect detector's findings on one rope in one frame."""
        found: list[Defect] = []
        for _name, caller, options in self.defect_callers:
            for result in caller(frame=frame, detection=detection, distance_cm=distance_cm, mission=self.mission, options=options):
                found.extend(result or [])
        return found


def check_pipeline_names(pm: pluggy.PluginManager, mission: Mission) -> list[tuple[tuple[str | int, ...], str]]:
    """Problems with the plugin names of ``mission.pipeline`` as (path in the file, message); raises nothing."""
    spec = mission.pipeline
    jobs: list[tuple[tuple[str | int, ...], str, str]] = [
        (("pipeline", "recognition"), spec.recognition, "ropescout_recognise_ropes"),
        (("pipeline", "distance"), spec.distance, "ropescout_estimate_distance"),
        (("pipeline", "diameter"), spec.diameter, "ropescout_measure_diameter"),
    ]
    jobs += [(("pipeline", "defects", i), name, "ropescout_detect_defects") for i, name in enumerate(spec.defects)]
    problems = []
    for path, name, hook in jobs:
        known = plugin_names(pm, hook)
        if name not in known:
            problems.append((path, unknown_name_message(f"{path[1]} plugin", name, known)))
    backends = drone_backends(pm)
    if mission.drone.backend not in backends:
        problems.append((("drone", "backend"), unknown_name_message("drone backend", mission.drone.backend, sorted(backends))))
    return problems


def drone_backends(pm: pluggy.PluginManager) -> dict[str, DroneBackend]:
    """Every installed drone backend, by name."""
    backends: dict[str, DroneBackend] = {}
    for provided in pm.hook.ropescout_drone_backends():
        backends.update(provided)
    return backends


def stage_specs(pm: pluggy.PluginManager) -> dict[str, StageSpec]:
    """Every installed tree stage, by name (built-in and plugin-contributed alike)."""
    specs: dict[str, StageSpec] = {}
    for provided in pm.hook.ropescout_tree_stages():
        specs.update({spec.name: spec for spec in provided})
    return specs


def plugin_listing(pm: pluggy.PluginManager) -> list[dict[str, Any]]:
    """Every loaded plugin with its version, the distribution it came from, and the hooks it implements."""
    dists = {id(plugin): dist for plugin, dist in pm.list_plugin_distinfo()}
    listing = []
    for name, plugin in sorted(pm.list_name_plugin(), key=lambda item: item[0]):
        dist = dists.get(id(plugin))
        hooks = sorted(impl.name for impl in pm.get_hookcallers(plugin) or [])
        listing.append({
            "name": name,
            "version": dist.version if dist else __version__,
            "source": dist.project_name if dist else "ropescout (built in)",
            "hooks": hooks,
        })
    return listing
