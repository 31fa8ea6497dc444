"""The public face of ropescout for plugins: everything a plugin may import, and nothing else.

A plugin (the built-in ones under ``plugins/`` and ``mission/sim/`` included) imports from here and from
``mission`` (``hookimpl``) only; the modules behind these names are private and may move, as pytest keeps
``_pytest`` behind ``pytest``. The hooks a plugin can implement are in ``mission/host/hookspecs.py``; the
walk-through is ``docs/writing-plugins.md``.

Sections: the values that cross layers; drones and clocks; the mission file; tree stages; flying a mission
(for plugin commands and tests); the plugin host; labelled frames; command-line subcommands.
"""

from __future__ import annotations

from mission import PROJECT, __version__, hookimpl
from mission.clock import Clock, SimClock, WallClock
from mission.drone import SETPOINT_TIMEOUT_S, CameraFactory, Drone, DroneBackend, FrameReader
from mission.flight.executive import (
    EXIT_COMPLETE, EXIT_GROUNDED, EXIT_INCOMPLETE, EXIT_UNSAFE, OVERRUN_ALLOWANCE_S, Flight, FlightResult, new_flight_dir,
)
from mission.flight.perception import SimulatedHang
from mission.flight.status import StatusView
from mission.host.catalogue import plugin_catalogue
from mission.host.manager import PluginError, drone_backends, load_plugins, stage_specs
from mission.host.pipeline import Pipeline
from mission.load.loader import LoadedMission, MissionError, load_mission, load_mission_text
from mission.load.mission_file import BatterySettings, Camera, Mission, Ropes, Shaft, Strict, Takeoff
from mission.stages import StageParams, StageSpec
from mission.subcommands import CliCommand, UsageError
from mission.tools.evaluation import evaluate, match_ropes, pipeline_for_set
from mission.tools.labelled_frames import (
    CAMERA_FILE,
    LABELS_FILE,
    FrameLabel,
    FramesFolderError,
    RopeTruth,
    camera_record,
    image_intrinsics,
    read_camera,
    read_image,
    read_labels,
)
from mission.tree.behaviours import FlightBehaviour, HoldStandoff, clip
from mission.tree.builtin_stages import TrackUpParams, search_recovery
from mission.tree.context import FlightContext
from mission.state.descent_budget import descent_time_s
from mission.types import (
    DEFECT_KINDS,
    CameraIntrinsics,
    Command,
    Defect,
    DefectKind,
    DefectKindSpec,
    ExtentRule,
    Frame,
    PerceptionResult,
    Reading,
    Refusal,
    RopeConstruction,
    RopeDetection,
    RopeGeometry,
    Takeover,
    Telemetry,
    TrustEnvelope,
    VehiclePose,
    position_class,
)

__all__ = [
    # the package
    "PROJECT", "__version__", "hookimpl",
    # values that cross layers (SI units unless a name says otherwise)
    "CameraIntrinsics", "Command", "DEFECT_KINDS", "Defect", "DefectKind", "DefectKindSpec", "ExtentRule", "Frame", "PerceptionResult",
    "Reading", "Refusal", "RopeConstruction", "RopeDetection", "RopeGeometry", "Takeover", "Telemetry", "TrustEnvelope",
    "VehiclePose", "position_class",
    # drones, cameras and clocks
    "CameraFactory", "Clock", "Drone", "DroneBackend", "FrameReader", "SETPOINT_TIMEOUT_S", "SimClock", "WallClock",
    # the mission file
    "BatterySettings", "Camera", "LoadedMission", "Mission", "MissionError", "Ropes", "Shaft", "Strict", "Takeoff", "load_mission",
    "load_mission_text",
    # tree stages
    "FlightBehaviour", "FlightContext", "HoldStandoff", "StageParams", "StageSpec", "TrackUpParams", "clip",
    "descent_time_s", "search_recovery",
    # flying a mission
    "EXIT_COMPLETE", "EXIT_GROUNDED", "EXIT_INCOMPLETE", "EXIT_UNSAFE", "Flight", "OVERRUN_ALLOWANCE_S", "FlightResult", "SimulatedHang", "StatusView",
    "new_flight_dir",
    # the plugin host
    "Pipeline", "PluginError", "drone_backends", "load_plugins", "pipeline_for_set", "plugin_catalogue",
    "stage_specs",
    # labelled frames
    "CAMERA_FILE", "FrameLabel", "FramesFolderError", "LABELS_FILE", "RopeTruth", "camera_record", "image_intrinsics",
    "evaluate", "match_ropes", "read_camera", "read_image", "read_labels",
    # command-line subcommands
    "CliCommand", "UsageError",
]
