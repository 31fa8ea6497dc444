"""ropescout-example-plugin: a broken-wire detector and a ``landing_doors`` stage, as the plugin ``example``.

Select it in a mission file with ``pipeline.defects: [paper, example]`` (options under
``pipeline.options.example``) and list ``landing_doors: {heights_m: [...]}`` among the stages.
"""

from __future__ import annotations

from mission import hookimpl
from mission.api import Defect, Frame, RopeDetection, RopeGeometry, StageSpec
from ropescout_example_plugin.doors import LANDING_DOORS
from ropescout_example_plugin.wires import WireOptions, broken_wire

__version__ = "0.1.0"


@hookimpl
def ropescout_options_model() -> type[WireOptions]:
    """The model of ``pipeline.options.example``."""
    return WireOptions


@hookimpl
def ropescout_detect_defects(
    frame: Frame, detection: RopeDetection, distance_cm: float | None, ropes: RopeGeometry, options: WireOptions
) -> list[Defect]:
    """Broken wires on one rope in one recorded frame."""
    found = broken_wire(frame, detection, options)
    return [found] if found is not None else []


@hookimpl
def ropescout_tree_stages() -> list[StageSpec]:
    """The ``landing_doors`` stage."""
    return [LANDING_DOORS]
