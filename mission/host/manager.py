"""Plugin loading (entry-point group ``ropescout``) and the perception pipeline a mission selects by name.

Every entry point in the group ``ropescout`` is a plugin, named by its entry point; the built-in stages
register as the plugin ``builtin`` whatever the environment says. Three environment variables steer loading:

- ``ROPESCOUT_LOAD_PLUGINS=a,b``: of the third-party entry points, load only these ("" loads none).
  The entry points of the ropescout distribution itself (``paper``, ``default``, ``sim``, the drone
  backends: source ``ropescout`` in ``ropescout plugins``) load whatever it says.
- ``ROPESCOUT_BLOCK_PLUGINS=a,b``: never load these entry points, ropescout's own included.
- ``ROPESCOUT_TRACE_PLUGINS=1`` (or ``ropescout --trace-plugins``): log every hook call, the plugins it
  reached and its duration in ms to stderr.

A name in either list that is not an installed entry point is an error, as is a plugin that fails to
import, implements a hook that does not exist, or declares arguments its hook does not have.
"""

from __future__ import annotations

import difflib
import importlib.metadata
import os
import re
import sys
import time
from dataclasses import replace
from typing import Any, Callable, Mapping, Sequence

import pluggy
from pydantic import BaseModel

from mission import PROJECT, __version__
from mission.host import hookspecs
from mission.tree import builtin_stages
from mission.drone import CameraFactory, Drone, DroneBackend
from mission.stages import StageParams, StageSpec
from mission.types import DEFECT_KINDS, DefectKindSpec, ExtentRule

LOAD_ENV = "ROPESCOUT_LOAD_PLUGINS"
BLOCK_ENV = "ROPESCOUT_BLOCK_PLUGINS"
TRACE_ENV = "ROPESCOUT_TRACE_PLUGINS"
BUILTIN_STAGES_PLUGIN = "builtin"
"""The name the built-in stages are registered under; it is not an entry point and cannot be blocked."""


class PluginError(Exception):
    """A plugin could not be loaded or does not fit its hook specifications."""


# -- loading ------------------------------------------------------------------------------------------


def load_plugins(trace: bool = False) -> pluggy.PluginManager:
    """A plugin manager with the built-in stages and the selected ``ropescout`` entry points, checked.

    Hook calls are traced to stderr when ``trace`` is true or ``ROPESCOUT_TRACE_PLUGINS`` is set.
    """
    trace = trace or _env_flag(TRACE_ENV)
    pm = pluggy.PluginManager(PROJECT)
    pm.add_hookspecs(hookspecs)
    pm.register(builtin_stages, name=BUILTIN_STAGES_PLUGIN)
    entry_points = installed_entry_points()
    selected = _selected_names(entry_points, os.environ)
    for name, entry_point in entry_points.items():
        if name in selected:
            _load_entry_point(pm, entry_point)
        else:
            pm.set_blocked(name)
        if trace:
            _trace_line(f"{'loaded' if name in selected else 'not loaded'} plugin {name} ({_origin(entry_point)})")
    check_hooks(pm)
    if trace:
        trace_hook_calls(pm)
    return pm


def installed_entry_points() -> dict[str, importlib.metadata.EntryPoint]:
    """Every installed ``ropescout`` entry point by name; a name two distributions both claim is an error."""
    found: dict[str, importlib.metadata.EntryPoint] = {}
    for entry_point in importlib.metadata.entry_points(group=PROJECT):
        other = found.get(entry_point.name)
        if other is not None:
            raise PluginError(
                f"plugin name {entry_point.name!r} is claimed by both {_origin(other)} and {_origin(entry_point)}; "
                f"uninstall one, or block the name with {BLOCK_ENV}"
            )
        found[entry_point.name] = entry_point
    return found


def _selected_names(entry_points: Mapping[str, importlib.metadata.EntryPoint], environ: Mapping[str, str]) -> set[str]:
    """The entry points to load under ``ROPESCOUT_LOAD_PLUGINS`` and ``ROPESCOUT_BLOCK_PLUGINS``."""
    load, block = _env_names(environ, LOAD_ENV, entry_points), _env_names(environ, BLOCK_ENV, entry_points)
    selected = set(entry_points) if load is None else load | {n for n, ep in entry_points.items() if _is_builtin(ep)}
    return selected - (block or set())


def _env_names(environ: Mapping[str, str], variable: str, entry_points: Mapping[str, Any]) -> set[str] | None:
    """The plugin names a comma-separated variable lists (None when it is not set); unknown names are an error."""
    if variable not in environ:
        return None
    names = {name.strip() for name in environ[variable].split(",") if name.strip()}
    unknown = sorted(names - set(entry_points))
    if unknown:
        known = ", ".join(sorted(entry_points)) or "none"
        raise PluginError(f"{variable} names {', '.join(map(repr, unknown))}, not an installed plugin; installed: {known}")
    return names


def _env_flag(variable: str) -> bool:
    """Whether a yes/no environment variable is set to yes (1, true, yes, on)."""
    return os.environ.get(variable, "").strip().lower() in {"1", "true", "yes", "on"}


def _is_builtin(entry_point: importlib.metadata.EntryPoint) -> bool:
    """Whether the ropescout distribution itself declares the entry point (``paper``, ``sim``, ...)."""
    return _distribution_name(entry_point).lower() == PROJECT


def _distribution_name(entry_point: importlib.metadata.EntryPoint) -> str:
    """The name of the distribution that declares the entry point."""
    return entry_point.dist.name if entry_point.dist is not None else "an unknown distribution"


def _origin(entry_point: importlib.metadata.EntryPoint) -> str:
    """Where a plugin comes from, for messages: ``entry point example = pkg from my-dist 1.0``."""
    version = f" {entry_point.dist.version}" if entry_point.dist is not None else ""
    return f"entry point {entry_point.name} = {entry_point.value} from {_distribution_name(entry_point)}{version}"


def _load_entry_point(pm: pluggy.PluginManager, entry_point: importlib.metadata.EntryPoint) -> None:
    """Import one entry point and register it under its name; any failure is a ``PluginError`` naming it."""
    try:
        plugin = entry_point.load()
    except Exception as exc:  # whatever the plugin's import raises, the user needs its name, not a traceback
        raise PluginError(f"plugin {entry_point.name!r} failed to import ({_origin(entry_point)}): {_one_line(exc)}") from exc
    try:
        pm.register(plugin, name=entry_point.name)
    except (pluggy.PluginValidationError, ValueError) as exc:
        raise PluginError(f"plugin {entry_point.name!r} ({_origin(entry_point)}): {_one_line(exc)}") from exc


def check_hooks(pm: pluggy.PluginManager) -> None:
    """``check_pending()``: every hook a plugin implements must be a ``ropescout_`` hook specification."""
    try:
        pm.check_pending()
    except pluggy.PluginValidationError as exc:
        plugin, hook = _unknown_hooks(pm)[0]
        known = sorted(name for name in vars(hookspecs) if name.startswith(f"{PROJECT}_"))
        close = difflib.get_close_matches(hook, known, n=1)
        hint = f"did you mean {close[0]}?" if close else f"hooks: {', '.join(known)}"
        raise PluginError(f"plugin {plugin!r} implements {hook}, which is not a ropescout hook ({hint})") from exc


def _unknown_hooks(pm: pluggy.PluginManager) -> list[tuple[str, str]]:
    """(plugin name, hook name) of every required implementation without a hook specification."""
    return [
        (pm.get_name(impl.plugin) or repr(impl.plugin), name)
        for name, caller in sorted(vars(pm.hook).items())
        if not name.startswith("_") and not caller.has_spec()
        for impl in caller.get_hookimpls()
        if not impl.optionalhook
    ]


def _one_line(exc: BaseException) -> str:
    """An exception as one line: its type and its message with the line breaks turned to '; '."""
    return f"{type(exc).__name__}: " + "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())


# -- tracing ------------------------------------------------------------------------------------------


def _trace_line(text: str) -> None:
    """Write one trace line to stderr."""
    print(f"ropescout trace: {text}", file=sys.stderr, flush=True)


def trace_hook_calls(pm: pluggy.PluginManager, write: Callable[[str], None] = _trace_line) -> Callable[[], None]:
    """Log every hook call with the plugins it reached and its duration in ms; returns the undo function."""
    starts: list[float] = []

    def before(hook_name: str, impls: Sequence[pluggy.HookImpl], kwargs: Mapping[str, Any]) -> None:
        starts.append(time.perf_counter())

    def after(outcome: pluggy.Result[Any], hook_name: str, impls: Sequence[pluggy.HookImpl], kwargs: Mapping[str, Any]) -> None:
        elapsed_ms = 1000 * (time.perf_counter() - starts.pop())
        plugins = ", ".join(impl.plugin_name for impl in impls) or "no plugin"
        raised = f" raised {type(outcome.exception).__name__}" if outcome.exception is not None else ""
        write(f"{hook_name} [{plugins}] {elapsed_ms:.2f} ms{raised}")

    return pm.add_hookcall_monitoring(before, after)


# -- the pipeline -------------------------------------------------------------------------------------


def _contributions(pm: pluggy.PluginManager, hook_name: str, **kwargs: Any) -> list[tuple[str, Any]]:
    """(plugin name, answer) of every plugin implementing a contribution hook, in name order."""
    return [(name, answer) for name in plugin_names(pm, hook_name) for answer in _only(pm, hook_name, name)(**kwargs)]


def camera_sources(pm: pluggy.PluginManager) -> dict[str, CameraFactory]:
    """Every installed camera source, by URI scheme; two plugins offering one scheme is a ``PluginError``."""
    sources: dict[str, CameraFactory] = {}
    owners: dict[str, str] = {}
    for plugin, provided in _contributions(pm, "ropescout_camera_sources"):
        for scheme, factory in (provided or {}).items():
            _claim(owners, "camera source", scheme, plugin)
            sources[scheme] = factory
    return sources


def drone_backends(pm: pluggy.PluginManager) -> dict[str, DroneBackend]:
    """Every installed drone backend, by name; two plugins offering one name is a ``PluginError``. The backends
    are handed the installed camera sources."""
    backends: dict[str, DroneBackend] = {}
    owners: dict[str, str] = {}
    for plugin, provided in _contributions(pm, "ropescout_drone_backends", cameras=camera_sources(pm)):
        for name, backend in (provided or {}).items():
            _claim(owners, "drone backend", name, plugin)
            backends[name] = backend
    return backends


def flight_plugins(pm: pluggy.PluginManager, drone: Drone) -> list[object]:
    """Register every plugin's objects for one flight with ``drone`` (``ropescout_flight_plugins``); returns them,
    for the executive to unregister when the flight ends."""
    registered = []
    for plugin, provided in _contributions(pm, "ropescout_flight_plugins", drone=drone):
        for number, obj in enumerate(provided or []):
            pm.register(obj, name=f"{plugin}: flight plugin {number}")
            registered.append(obj)
    return registered


def contributed_commands(pm: pluggy.PluginManager) -> list[tuple[str, Any]]:
    """(plugin name, command) of every subcommand a plugin adds through ``ropescout_cli_commands``."""
    return [(plugin, command) for plugin, provided in _contributions(pm, "ropescout_cli_commands") for command in provided or []]


def stage_specs(pm: pluggy.PluginManager) -> dict[str, StageSpec]:
    """Every installed tree stage, by name (built-in and plugin-contributed alike), each checked."""
    specs: dict[str, StageSpec] = {}
    owners: dict[str, str] = {}
    for plugin, provided in _contributions(pm, "ropescout_tree_stages"):
        for spec in provided or []:
            _check_stage_spec(plugin, spec)
            _claim(owners, "stage", spec.name, plugin)
            specs[spec.name] = replace(spec, plugin=plugin)
    return specs


def defect_kinds(pm: pluggy.PluginManager) -> list[DefectKindSpec]:
    """Every defect kind plugins register, each checked; a built-in kind or one two plugins offer is a ``PluginError``."""
    kinds: list[DefectKindSpec] = []
    owners = {kind: "ropescout" for kind in DEFECT_KINDS}
    for plugin, provided in _contributions(pm, "ropescout_defect_kinds"):
        for spec in provided or []:
            _check_kind_spec(plugin, spec)
            _claim(owners, "defect kind", spec.name, plugin)
            kinds.append(spec)
    return kinds


def _check_kind_spec(plugin: str, spec: Any) -> None:
    """A registered kind must be a ``DefectKindSpec`` with an ``#rrggbb`` colour and an ``ExtentRule``."""
    if not isinstance(spec, DefectKindSpec):
        raise PluginError(f"plugin {plugin!r}: ropescout_defect_kinds returned {spec!r}, not a DefectKindSpec")
    if not re.fullmatch(r"#[0-9a-fA-F]{6}", spec.colour):
        raise PluginError(f"plugin {plugin!r}: defect kind {spec.name!r} has colour {spec.colour!r}, not #rrggbb")
    if not isinstance(spec.rule, ExtentRule):
        raise PluginError(f"plugin {plugin!r}: defect kind {spec.name!r} needs a rule, an ExtentRule, to judge its findings")


def options_models(pm: pluggy.PluginManager) -> dict[str, type[BaseModel]]:
    """Each plugin's ``pipeline.options`` model, by plugin name (plugins without options left out)."""
    models = {}
    for name in plugin_names(pm, "ropescout_options_model"):
        model = _only(pm, "ropescout_options_model", name)()
        if isinstance(model, type) and issubclass(model, BaseModel):
            models[name] = model
    return models


def _check_stage_spec(plugin: str, spec: Any) -> None:
    """A plugin's stage must be a ``StageSpec`` whose parameters are a ``StageParams`` model."""
    if not isinstance(spec, StageSpec):
        raise PluginError(f"plugin {plugin!r}: ropescout_tree_stages returned {spec!r}, not a mission.api.StageSpec")
    if not (isinstance(spec.params_model, type) and issubclass(spec.params_model, StageParams)):
        raise PluginError(f"plugin {plugin!r}: stage {spec.name!r} has params_model {spec.params_model!r}, not a StageParams subclass")


def _claim(owners: dict[str, str], kind: str, name: str, plugin: str) -> None:
    """Record that ``plugin`` offers ``name``; a second plugin offering it is a ``PluginError``."""
    if name in owners:
        raise PluginError(f"{kind} {name!r} is offered by both plugin {owners[name]!r} and plugin {plugin!r}; block one with {BLOCK_ENV}")
    owners[name] = plugin


# -- listing ------------------------------------------------------------------------------------------


def plugin_listing(pm: pluggy.PluginManager) -> list[dict[str, Any]]:
    """Every loaded plugin with its version, the distribution it came from, and the hooks it implements."""
    entry_points = installed_entry_points()
    listing = []
    for name, plugin in sorted(pm.list_name_plugin(), key=lambda item: item[0]):
        if plugin is None:  # blocked or not selected
            continue
        version, source = _provenance(name, plugin, entry_points)
        hooks = sorted(caller.name for caller in pm.get_hookcallers(plugin) or [])
        listing.append({"name": name, "version": version, "source": source, "hooks": hooks})
    return listing


def _provenance(name: str, plugin: object, entry_points: Mapping[str, importlib.metadata.EntryPoint]) -> tuple[str | None, str]:
    """(version, source distribution) of a plugin; one registered in-process gives its module instead."""
    entry_point = entry_points.get(name)
    if entry_point is not None and entry_point.dist is not None:
        return entry_point.dist.version, entry_point.dist.name
    if plugin is builtin_stages:
        return __version__, PROJECT
    return getattr(plugin, "__version__", None), getattr(plugin, "__name__", type(plugin).__name__)


def skipped_plugins(pm: pluggy.PluginManager) -> list[str]:
    """Installed entry points that were not loaded (``ROPESCOUT_LOAD_PLUGINS``, ``ROPESCOUT_BLOCK_PLUGINS``)."""
    return sorted(name for name, plugin in pm.list_name_plugin() if plugin is None)


def plugin_names(pm: pluggy.PluginManager, hook_name: str) -> list[str]:
    """Names of the plugins that implement ``hook_name``, sorted."""
    hook = getattr(pm.hook, hook_name)
    return sorted(pm.get_name(impl.plugin) for impl in hook.get_hookimpls())


def unknown_name_message(kind: str, name: str, known: list[str]) -> str:
    """``unknown <kind> 'name' (did you mean 'b'?); installed: a, b`` for a name a mission file gives."""
    close = difflib.get_close_matches(str(name), known, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"unknown {kind} {name!r}{hint}; installed: {', '.join(known) or 'none'}"


def _only(pm: pluggy.PluginManager, hook_name: str, name: str) -> Any:
    """A caller of ``hook_name`` answered by the plugin called ``name`` alone; the hook's wrappers (those a flight
    plugin adds, for one) still wrap it."""
    others = [
        impl.plugin for impl in getattr(pm.hook, hook_name).get_hookimpls()
        if impl.plugin_name != name and not (impl.wrapper or impl.hookwrapper)
    ]
    return pm.subset_hook_caller(hook_name, remove_plugins=others)
