"""Hook specifications: what a ropescout plugin may implement.

Every hook carries the ``ropescout_`` prefix. Perception hooks are called on the one plugin the
mission file names for that job (``pipeline.recognition``, ``pipeline.distance``); defect hooks are
called on every plugin named in ``pipeline.defects`` and all of them answer; the diameter hook
on the plugin named in ``pipeline.diameter``. Plugins see only frames, telemetry, detections and the
mission's rope geometry (``ropes``), never the simulator's truth nor the mission's ``sim`` section.

A plugin is a module (or object) with functions marked ``@mission.hookimpl``, registered through an
entry point in the ``ropescout`` group; the entry point's name is the plugin's name. An implementation
may take fewer arguments than its specification, never others. Everything a plugin may import is in
``mission.api``. How plugins are found, selected and traced: ``mission.host.manager``; a walk-through:
``docs/writing-plugins.md``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import pluggy

from mission import PROJECT

if TYPE_CHECKING:
    from pydantic import BaseModel

    from collections.abc import Mapping

    from mission.drone import CameraFactory, Drone, DroneBackend
    from mission.stages import StageSpec
    from mission.subcommands import CliCommand
    from mission.types import (Defect, DefectKindSpec, Frame, Reading, RopeConstruction, RopeDetection, RopeGeometry, Telemetry,
                               TrustEnvelope)

hookspec = pluggy.HookspecMarker(PROJECT)


@hookspec(firstresult=True)
def ropescout_options_model() -> "type[BaseModel] | None":
    """The pydantic model of this plugin's ``pipeline.options.<name>`` section, or None if it has none."""


@hookspec(firstresult=True)
def ropescout_recognise_ropes(
    frame: "Frame", telemetry: "Telemetry | None", ropes: "RopeGeometry", options: Any
) -> "list[RopeDetection] | None":
    """Find the ropes in a frame, left to right. An empty list means "no rope in view"."""


@hookspec(firstresult=True)
def ropescout_estimate_distance(
    frame: "Frame", detection: "RopeDetection", telemetry: "Telemetry | None", ropes: "RopeGeometry", options: Any
) -> "Reading | float | None":
    """Horizontal distance from the camera to the rope's axis, in cm (a ``Reading`` with its standard
    deviation, or a plain number), or None if it cannot tell.

    The pose estimate steers by these. A range stated to worse than 8 % (``mission.state.pose.TRUSTED_RANGE_SIGMA``)
    counts little and never teaches the pose the telemetry's velocity bias; a plain number is taken at its word.
    """


@hookspec(firstresult=True)
def ropescout_measure_diameter(
    frame: "Frame", detection: "RopeDetection", distance_cm: "float | None", ropes: "RopeGeometry", options: Any,
    detections: "list[RopeDetection]",
) -> "Reading | float | None":
    """The rope's diameter over the strand crests in mm on this frame (post-flight; a ``Reading`` with its
    standard deviation, or a plain number), or None if it cannot tell.

    ``detections`` are every rope the flight recorded in this frame, ``detection`` among them (empty when the
    host has no record of the frame): where the ropes are, so that a plugin need not search the view again
    for them (the default plugin looks for them there, and searches only when one is not where recorded).

    The host builds each rope's diameter profile from these, weighing each by its uncertainty, and judges
    under-size against the mission's reference diameter and ``inspection.undersize_pct``, so every plugin
    set is judged alike.
    """


@hookspec(firstresult=True)
def ropescout_trust_envelope(options: Any) -> "TrustEnvelope | None":
    """Where this plugin's distance and diameter readings hold (asked of the distance and the diameter plugin):
    the host drops the diameters of ropes seen outside it and prefers frames inside it. None: everywhere."""


@hookspec(firstresult=True)
def ropescout_rope_construction(ropes: "RopeGeometry", options: Any) -> "RopeConstruction | None":
    """What the distance plugin measured of the ropes' construction (strand pitch, lay length) over the flight
    just flown with these ropes, asked after landing; None if it measured nothing."""


@hookspec
def ropescout_detect_defects(
    frame: "Frame", detection: "RopeDetection", distance_cm: "float | None", ropes: "RopeGeometry", options: Any,
    detections: "list[RopeDetection]",
) -> "list[Defect]":
    """Defects on one detected rope in one recorded frame (post-flight). Every selected plugin answers.
    ``detections``: every rope the flight recorded in this frame, as for ``ropescout_measure_diameter``."""


@hookspec
def ropescout_defect_kinds() -> "list[DefectKindSpec]":
    """Defect kinds this plugin's detectors report beyond the built-in ones (rust, rouge, undersize, broken_wire):
    each a ``DefectKindSpec`` with the label and colour the report shows and the ``ExtentRule`` that judges its
    findings. A kind two plugins register, or a built-in one, is an error; a kind nobody registers is an event
    in the report and asks to monitor the rope."""


@hookspec
def ropescout_drone_backends(cameras: "Mapping[str, CameraFactory]") -> "dict[str, DroneBackend]":
    """Drone backends by name, as ``mission.api.DroneBackend(make, simulated, prepare)``; a name two plugins offer
    is an error. ``cameras`` are the installed camera sources by URI scheme (``ropescout_camera_sources``), for a
    backend whose camera is a URI: open a URI whose scheme is there with its factory."""


@hookspec
def ropescout_camera_sources() -> "dict[str, CameraFactory]":
    """Camera sources by URI scheme (``"sim"`` opens ``sim://...``), as ``mission.api.CameraFactory``; a scheme two
    plugins offer is an error. The simulator offers ``sim``: its shaft rendered from the pose the drone reports."""


@hookspec
def ropescout_flight_plugins(drone: "Drone") -> "list[object]":
    """Objects that implement hooks for the length of one flight with ``drone``; the executive registers them
    after connecting and unregisters them when the flight ends. The simulator wraps the recognition hook this
    way to inject its ``plugin_error`` and ``plugin_hang`` faults."""


@hookspec
def ropescout_flight_finished() -> None:
    """The flight is over (the drone is down or lost): release what the flight held, e.g. calls kept waiting."""


@hookspec
def ropescout_cli_commands() -> "list[CliCommand]":
    """Subcommands of ``ropescout`` this plugin adds, as ``mission.api.CliCommand(name, help, add_arguments,
    run)``; a name that a built-in command or another plugin has is an error."""


@hookspec
def ropescout_tree_stages() -> "list[StageSpec]":
    """Tree stages a mission file may name in ``stages``; a name two plugins offer is an error.

    Each is a ``mission.api.StageSpec``: its parameters are a ``StageParams`` model (validated by the
    loader, with line and column), and ``build(ctx, params)`` returns the behaviour. ``build`` also runs for
    ``ropescout tree``, without a flight. The behaviour reads the flight through ``ctx``
    (``mission.api.FlightContext``: mission, clock, state, pose, rope map, cage, ``event()``) and the
    blackboard (telemetry and perception), and asks for the drone's command of the tick with
    ``self.command(...)`` (see ``mission.api.FlightBehaviour``).
    """
