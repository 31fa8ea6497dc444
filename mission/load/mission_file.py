"""The mission file model: what a YAML mission may say, with units in the names and ranges checked.

Every model forbids unknown keys so that a misspelt key is an error with its line and column
(see ``mission.load.loader``). ``ropescout schema`` prints the JSON Schema of ``Mission``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator



CONSTRUCTION = re.compile(r"^\s*(\d+)\s*[xX×]\s*(\d+)\s*([A-Za-z]*)")


@dataclass(frozen=True)
class Construction:
    """A rope's construction as ``8x19 Seale``: strands, load-bearing wires per strand, and the strand type."""

    text: str
    strands: int
    wires_per_strand: int
    seale: bool

    @classmethod
    def parse(cls, text: str) -> "Construction":
        """``STRANDSxWIRES [type]`` (``8x19 Seale``, ``8x19S``, ``6x36 WS``); raises ValueError saying what is wrong."""
        match = CONSTRUCTION.match(text)
        if not match:
            raise ValueError(f"construction {text!r} is not STRANDSxWIRES [type], e.g. '8x19 Seale'")
        strands, wires, kind = int(match[1]), int(match[2]), match[3].lower()
        if not (3 <= strands <= 12 and 3 <= wires <= 100):
            raise ValueError(f"construction {text!r}: 3 to 12 strands of 3 to 100 wires")
        return cls(text.strip(), strands, wires, kind in ("s", "seale"))

    @property
    def outer_wires(self) -> int:
        """Load-bearing wires in the outer strands (ISO 4309's n)."""
        return self.strands * self.wires_per_strand



class Strict(BaseModel):
    """Base of every mission-file section: unknown keys are errors, values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class Shaft(Strict):
    """The lift shaft in front of the ropes, in metres."""

    width_m: float = Field(1.8, gt=0.3, le=10, description="Shaft width, across the camera's view")
    depth_m: float = Field(1.6, gt=0.3, le=10, description="Shaft depth, from the drone's back wall to the ropes' wall")


class Takeoff(Strict):
    """Where the technician puts the drone for take-off: facing the ropes, in front of the rope group's centre."""

    distance_m: float = Field(0.4, gt=0.1, le=5, description="Camera-to-rope-plane distance at take-off")
    offset_m: float = Field(0.0, ge=-5, le=5, description="How far right of the rope group's centre the drone stands")


class Building(Strict):
    """The building: how much rope there is to inspect, and the shaft around it."""

    name: str = Field("", description="The building, as the report's record names it")
    lift: str = Field("", description="The lift, as the building names it (the history of a lift is found by building and lift)")
    rope_length_m: float = Field(..., gt=0.5, le=500, description="Length of rope to inspect above the take-off point")
    shaft: Shaft = Shaft()
    takeoff: Takeoff = Takeoff()


class Ropes(Strict):
    """The hoist ropes, all alike, hanging side by side in a plane facing the drone."""

    count: int = Field(4, ge=1, le=12)
    nominal_diameter_mm: float = Field(10.0, ge=4, le=40, description="Catalogue diameter")
    reference_diameter_mm: float | None = Field(
        None, ge=4, le=40, description="Diameter measured at installation; under-size is judged against it (default: nominal)"
    )
    spacing_mm: float = Field(45.0, ge=5, le=500, description="Centre-to-centre distance of neighbouring ropes")
    lay_length_mm: float = Field(65.0, ge=10, le=500, description="Length along the rope of one full turn of a strand")
    construction: str | None = Field(
        None, description="STRANDSxWIRES [type], e.g. '8x19 Seale': decides the broken wires that discard it (ISO 4309); "
        "default: STRANDSx19 Seale, said so in the report"
    )
    strands: int = Field(8, ge=3, le=12, description="Outer strands (default: the construction's)")
    lay: Literal["ordinary", "lang"] = Field("ordinary", description="Ordinary (regular) or Lang lay: Lang-lay ropes are discarded at fewer broken wires")
    numbered_from: Literal["left", "right"] = Field(
        "left", description="The side rope 1 is on, as the drone faces the ropes; the report numbers ropes 1, 2, ... from it"
    )

    @property
    def reference_mm(self) -> float:
        return self.reference_diameter_mm or self.nominal_diameter_mm

    @property
    def construction_text(self) -> str:
        """The construction as given, or the one assumed from the strands."""
        return self.construction or f"{self.strands}x19 Seale"

    @model_validator(mode="before")
    @classmethod
    def _strands_from_construction(cls, data: Any) -> Any:
        if isinstance(data, dict) and isinstance(data.get("construction"), str) and "strands" not in data:
            try:
                return {**data, "strands": Construction.parse(data["construction"]).strands}
            except ValueError:
                return data  # the after-validator says what is wrong with it
        return data

    @model_validator(mode="after")
    def _construction_is_strands_by_wires(self) -> "Ropes":
        if self.construction is not None:
            construction = Construction.parse(self.construction)
            if construction.strands != self.strands:
                raise ValueError(f"strands is {self.strands} but construction {self.construction!r} has {construction.strands}")
        return self

    @model_validator(mode="after")
    def _ropes_do_not_touch(self) -> "Ropes":
        if self.count > 1 and self.spacing_mm <= self.nominal_diameter_mm:
            raise ValueError("spacing_mm must be larger than nominal_diameter_mm, or the ropes touch")
        return self


class Camera(Strict):
    """The front camera. Defaults are the paper's AR.Drone camera."""

    width_px: int = Field(320, ge=64, le=4096)
    height_px: int = Field(240, ge=48, le=4096)
    hfov_deg: float = Field(73.5, gt=10, lt=170)
    vfov_deg: float = Field(58.5, gt=10, lt=170)
    fps: float = Field(18.0, gt=1, le=120)


class BatterySettings(Strict):
    """Battery failsafe levels. *Return* is computed from the measured drain; these are the fixed floors."""

    critical_pct: float = Field(8.0, ge=0, le=50, description="Land where you are at or below this charge")
    reserve_pct: float = Field(10.0, ge=0, le=50, description="Charge that must be left after the descent")
    start_pct: float = Field(100.0, gt=0, le=100, description="Charge at take-off (simulator)")
    hover_minutes: float = Field(25.0, gt=0.5, le=120, description="Hover time of a full battery (simulator)")


class DroneSettings(Strict):
    """The drone: which backend flies it, its camera, its limits and its budget."""

    backend: str = Field("sim", description="Drone backend plugin name, e.g. 'sim'")
    uri: str = Field("", description="Backend-specific connection string")
    camera: Camera = Camera()
    control_hz: float = Field(30.0, ge=5, le=200, description="Tree tick rate")
    flight_budget_min: float = Field(25.0, gt=0, le=120, description="Maximum flight time, descent included")
    battery: BatterySettings = BatterySettings()
    max_climb_m_s: float = Field(0.5, gt=0, le=3)
    max_descent_m_s: float = Field(0.5, gt=0, le=3)
    max_horizontal_m_s: float = Field(0.5, gt=0, le=3)
    max_tilt_deg: float = Field(
        25.0, ge=5, le=60,
        description="Largest tilt the autopilot allows (PX4 MPC_TILTMAX_AIR, ArduPilot ANGLE_MAX): its sideways "
                    "thrust, g tan(tilt), is all it has against a gust",
    )


class Stage(Strict):
    """One entry of ``stages``: a stage name and its parameters (validated by the stage's own model)."""

    name: str
    params: dict[str, Any] = Field(default_factory=dict)


class PipelineSettings(Strict):
    """Which plugin does each perception job. Names are plugin names (``ropescout plugins``)."""

    recognition: str = "default"
    distance: str = "default"
    diameter: str = "default"
    defects: list[str] = Field(default_factory=lambda: ["default"])
    options: dict[str, dict[str, Any]] = Field(
        default_factory=dict, description="Per-plugin options, keyed by plugin name, validated by that plugin"
    )


class ExtentRuleSettings(Strict):
    """How a colour defect is judged: monitor from a severity, discard when severe over a length of rope."""

    monitor_severity: float = Field(0.0, ge=0, le=1, description="Findings from this severity ask to monitor the rope")
    replace_severity: float | None = Field(0.5, ge=0, le=1, description="Findings from this severity over replace_extent_d discard it (null: never)")
    replace_extent_d: float = Field(6.0, ge=0, le=1000, description="The length, in nominal diameters, a severe finding must cover to discard")


class BrokenWireLimitSettings(Strict):
    """The rope maker's own discard numbers, instead of ISO 4309's for the construction."""

    per_6d: int = Field(..., ge=1, le=1000, description="Visible broken wires over 6 diameters that discard the rope")
    per_30d: int = Field(..., ge=1, le=1000, description="Visible broken wires over 30 diameters that discard the rope")


class InspectionSettings(Strict):
    """Post-flight thresholds, and who signs the report."""

    inspector: str = Field("", description="The competent person who examines the ropes and signs the report")
    undersize_pct: float = Field(
        6.0, gt=0, le=50, description="Diameter loss against the reference that discards a rope (lifts 6: EN 12385-5 / ISO 4344; cranes 10)"
    )
    monitor_pct: float = Field(4.0, gt=0, le=50, description="Diameter loss against the reference from which the report asks to monitor")
    broken_wires: BrokenWireLimitSettings | None = Field(None, description="Discard numbers for broken wires (default: ISO 4309 for ropes.construction)")
    rust: ExtentRuleSettings = ExtentRuleSettings()
    rouge: ExtentRuleSettings = ExtentRuleSettings()
    merge_gap_m: float = Field(0.3, ge=0, le=10, description="Findings closer than this along a rope are one finding")
    min_frames: int = Field(2, ge=1, le=100, description="Frames a finding must appear in to be reported")
    min_frame_share: float = Field(
        0.3, ge=0, le=1, description="Share of the inspected frames that looked at a finding's stretch of rope it must appear in "
        "(a defect shows in most of them, a misreading in a few)"
    )
    height_step_cm: float = Field(2.0, ge=0, le=50, description="Inspect one recorded frame per this much height (0: every frame)")

    @model_validator(mode="after")
    def _monitor_below_replace(self) -> "InspectionSettings":
        if self.monitor_pct >= self.undersize_pct:
            raise ValueError(f"monitor_pct ({self.monitor_pct:g}) must be below undersize_pct ({self.undersize_pct:g})")
        return self


class RopeMapSettings(Strict):
    """The paper's two grids (drone cell D, rope histogram R)."""

    cells: int = Field(11, ge=3, le=101, description="Cells along each side (odd keeps the origin in a cell centre)")
    cell_cm: float = Field(5.0, gt=0.5, le=100, description="Cell size")


class RopeLost(Strict):
    """What the compiler does when the rope is lost: search with the map, a limited number of times."""

    lost_after_s: float = Field(1.0, gt=0, le=60, description="Rope unseen this long counts as lost")
    search_timeout_s: float = Field(20.0, gt=0, le=600, description="Give one search this long")
    retries: int = Field(3, ge=0, le=20, description="Searches in use at once before giving up and descending")
    regain_after_s: float = Field(
        10.0, gt=0, le=3600, description="Each stretch this long of following the rope without a loss gives one search back"
    )


FIX_SLACK_M = 0.02
"""A stand-off is held at least this far inside ``safety.cage.fix_within_m``, so that sightings at it stay fixes."""


class Cage(Strict):
    """The geofence: a box inside the shaft walls and in front of the rope plane, in the take-off frame."""

    wall_margin_m: float = Field(0.3, ge=0.15, le=2, description="Distance the drone must keep from every wall")
    rope_margin_m: float = Field(0.12, ge=0.08, le=1, description="Distance it must keep in front of the rope plane")
    hysteresis_m: float = Field(0.1, ge=0.02, le=1, description="How far back inside it must come before the mission resumes")
    back_off_m_s: float = Field(0.15, gt=0, le=1, description="Top speed of the back-off into the cage")
    fix_within_m: float = Field(
        0.45, gt=0, le=5, description="Rope sightings nearer than this correct the position (where the distance model is "
        "trusted: the default plugin set's ranges are off by 0.8 cm on average at 32-44 cm)"
    )


class Link(Strict):
    """Link-loss failsafe: hold while the telemetry is stale, land when it stays stale."""

    hold_after_s: float = Field(0.5, gt=0, le=30, description="Link age (telemetry.link_age_s) that makes the drone hold")
    land_after_s: float = Field(5.0, gt=0, le=300, description="Land once the link has been that old for this long")


class Safety(Strict):
    """Failsafes the compiler wraps around every flight."""

    rope_lost: RopeLost = RopeLost()
    descent_margin: float = Field(1.3, ge=1, le=5, description="Factor on the estimated descent time and charge")
    trigger_hold_s: float = Field(1.0, ge=0, le=30, description="A battery level must hold this long to trigger (hysteresis)")
    cage: Cage = Cage()
    link: Link = Link()
    perception_timeout_s: float = Field(
        0.5, gt=0.01, le=10, description="Time perception may take on one frame before the frame is given up (wall time on a real drone "
        "and with --realtime, simulated time in a simulated flight)"
    )


class Output(Strict):
    dir: str = Field("flights", description="Folder under which each flight gets its own folder")


class Mission(Strict):
    """A whole mission file."""

    mission: str = Field(..., min_length=1, description="Mission name, used for the flight folder and the report")
    building: Building
    ropes: Ropes = Ropes()
    drone: DroneSettings = DroneSettings()
    stages: list[Stage] = Field(..., min_length=1)
    pipeline: PipelineSettings = PipelineSettings()
    inspection: InspectionSettings = InspectionSettings()
    safety: Safety = Safety()
    rope_map: RopeMapSettings = RopeMapSettings()
    output: Output = Output()
    sim: dict[str, Any] = Field(
        default_factory=dict,
        description="The simulated shaft: settings of the simulator plugin 'sim', validated by it (ignored by real drones)",
    )

    @model_validator(mode="after")
    def _cage_has_room(self) -> "Mission":
        shaft, cage = self.building.shaft, self.safety.cage
        needed_m = cage.hysteresis_m
        across_m = shaft.width_m - 2 * cage.wall_margin_m
        along_m = shaft.depth_m / 2 - cage.rope_margin_m - cage.wall_margin_m
        if min(across_m, along_m) < needed_m:
            raise ValueError(
                f"building.shaft leaves the safety.cage {across_m:.2f} m across and {along_m:.2f} m from the back wall "
                f"to the rope plane after its margins; each must be at least its hysteresis_m, {needed_m:g} m"
            )
        return self
