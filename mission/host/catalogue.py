"""What the installed plugins offer a mission, in the form the loader checks a mission file against."""

from __future__ import annotations

import pluggy

from mission.host.manager import drone_backends, stage_specs
from mission.host.pipeline import check_plugin_names, options_model
from mission.load.loader import Catalogue
from mission.load.mission_file import Mission


def plugin_catalogue(pm: pluggy.PluginManager) -> Catalogue:
    """The stages, options models, plugin names and drone backends of ``pm``'s plugins, for the loader."""
    backends = drone_backends(pm)

    def prepare(mission: Mission) -> Mission:
        backend = backends.get(mission.drone.backend)
        return mission if backend is None or backend.prepare is None else backend.prepare(mission)

    return Catalogue(
        stages=stage_specs(pm),
        options_model=lambda name: options_model(pm, name),
        name_problems=lambda *names: check_plugin_names(pm, *names),
        prepare=prepare,
    )
