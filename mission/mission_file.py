"""The mission file model: what a YAML mission may say, with units in the names and ranges checked.

Every model forbids unknown keys so that a misspelt key is an error with its line and column
(see ``mission.loader``). ``ropescout schema`` prints the JSON Schema of ``Mission``.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class Strict(BaseModel):
    """Base of every mission-file section: unknown keys are errors, values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class Shaft(Strict):
    """The lift shaft in front of the ropes, in metres."""

    width_m: float = Field(1.8, gt=0.3, le=10, description="Shaft width, across the camera's view")
    depth_m: float = Field(1.6, gt=0.3, le=10, description="Shaft depth, from the drone's back wall to the ropes' wall")


class Building(Strict):
    """The building: how much rope there is to inspect, and the shaft around it."""

    name: str = Field("", description="Free text for the report")
    rope_length_m: float = Field(..., gt=0.5, le=500, description="Length of rope to inspect above the take-off point")
    shaft: Shaft = Shaft()


class Ropes(Strict):
    """The hoist ropes, all alike, hanging side by side in a plane facing the drone."""

    count: int = Field(4, ge=1, le=12)
    nominal_diameter_mm: float = Field(10.0, ge=4, le=40, description="Catalogue diameter")
    reference_diameter_mm: float | None = Field(
        None, ge=4, le=40, description="Diameter measured at installation; under-size is judged against it (default: nominal)"
    )
    spacing_mm: float = Field(45.0, ge=5, le=500, description="Centre-to-centre distance of neighbouring ropes")
    lay_length_mm: float = Field(65.0, ge=10, le=500, description="Length along the rope of one full turn of a strand")
    strands: int = Field(8, ge=3, le=12)

    @property
    def reference_mm(self) -> float:
        return self.reference_diameter_mm or self.nominal_diameter_mm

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


class Battery(Strict):
    """Battery failsafe levels. *Return* is computed from the measured drain; these are the fixed floors."""

    critical_pct: float = Field(8.0, ge=0, le=50, description="Land where you are at or below this charge")
    reserve_pct: float = Field(10.0, ge=0, le=50, description="Charge that must be left after the descent")
    start_pct: float = Field(100.0, gt=0, le=100, description="Charge at take-off (simulator)")
    hover_minutes: float = Field(25.0, gt=0.5, le=120, description="Hover time of a full battery (simulator)")


class Drone(Strict):
    """The drone: which backend flies it, its camera, its limits and its budget."""

    backend: str = Field("sim", description="Drone backend plugin name, e.g. 'sim'")
    uri: str = Field("", description="Backend-specific connection string")
    camera: Camera = Camera()
    control_hz: float = Field(30.0, ge=5, le=200, description="Tree tick rate")
    flight_budget_min: float = Field(25.0, gt=0, le=120, description="Maximum flight time, descent included")
    battery: Battery = Battery()
    max_climb_m_s: float = Field(0.5, gt=0, le=3)
    max_descent_m_s: float = Field(0.5, gt=0, le=3)
    max_horizontal_m_s: float = Field(0.5, gt=0, le=3)


class Stage(Strict):
    """One entry of ``stages``: a stage name and its parameters (validated by the stage's own model)."""

    name: str
    params: dict[str, Any] = Field(default_factory=dict)


class Pipeline(Strict):
    """Which plugin does each perception job. Names are plugin names (``ropescout plugins``)."""

    recognition: str = "paper"
    distance: str = "paper"
    diameter: str = "paper"
    defects: list[str] = Field(default_factory=lambda: ["paper"])
    options: dict[str, dict[str, Any]] = Field(
        default_factory=dict, description="Per-plugin options, keyed by plugin name, validated by that plugin"
    )


class Inspection(Strict):
    """Post-flight thresholds."""

    undersize_pct: float = Field(6.0, gt=0, le=50, description="Diameter loss against the reference that condemns a rope (lifts 6, cranes 10)")
    merge_gap_m: float = Field(0.3, ge=0, le=10, description="Findings closer than this along a rope are one finding")
    min_frames: int = Field(2, ge=1, le=100, description="Frames a finding must appear in to be reported")


class RopeMapSettings(Strict):
    """The paper's two grids (drone cell D, rope histogram R)."""

    cells: int = Field(11, ge=3, le=101, description="Cells along each side (odd keeps the origin in a cell centre)")
    cell_cm: float = Field(5.0, gt=0.5, le=100, description="Cell size")


class RopeLost(Strict):
    """What the compiler does when the rope is lost: search with the map, a limited number of times."""

    lost_after_s: float = Field(1.0, gt=0, le=60, description="Rope unseen this long counts as lost")
    search_timeout_s: float = Field(20.0, gt=0, le=600, description="Give one search this long")
    retries: int = Field(3, ge=0, le=20, description="Searches allowed before giving up and descending")


class Safety(Strict):
    """Failsafes the compiler wraps around every flight."""

    rope_lost: RopeLost = RopeLost()
    descent_margin: float = Field(1.3, ge=1, le=5, description="Factor on the estimated descent time and charge")
    trigger_hold_s: float = Field(1.0, ge=0, le=30, description="A battery level must hold this long to trigger (hysteresis)")


class Output(Strict):
    dir: str = Field("flights", description="Folder under which each flight gets its own folder")


class Turbulence(Strict):
    gust_m_s2: float = Field(0.15, ge=0, le=20, description="RMS of the random gust acceleration")
    correlation_s: float = Field(1.5, gt=0, le=60, description="How long a gust lasts")


class Lighting(Strict):
    torch_power: float = Field(1.0, gt=0, le=10, description="Relative torch brightness")
    torch_cone_deg: float = Field(70.0, gt=5, le=180)
    ambient: float = Field(0.02, ge=0, le=1, description="Ambient light, as a fraction of white")


class CameraFault(Strict):
    kind: Literal["blackout", "drop"] = "blackout"
    at_s: float = Field(..., ge=0, description="Flight time the fault starts")
    duration_s: float = Field(..., gt=0, le=3600)


class PlacedDefect(Strict):
    """A defect the simulator paints on a rope, for the inspection to find."""

    rope: int = Field(..., ge=0)
    kind: Literal["rust", "rouge", "undersize", "broken_wire"]
    from_m: float = Field(..., ge=0)
    to_m: float = Field(..., ge=0)
    severity: float = Field(0.7, gt=0, le=1, description="Colour strength for rust/rouge; diameter loss fraction for undersize")

    @model_validator(mode="after")
    def _ordered(self) -> "PlacedDefect":
        if self.to_m < self.from_m:
            raise ValueError("to_m must not be below from_m")
        return self


class Sim(Strict):
    """The simulated shaft. Ignored by real drones."""

    seed: int = Field(0, ge=0)
    turbulence: Turbulence = Turbulence()
    lighting: Lighting = Lighting()
    camera_noise: float = Field(0.02, ge=0, le=0.5, description="Sensor noise standard deviation, fraction of white")
    jpeg_quality: int = Field(80, ge=10, le=100)
    camera_faults: list[CameraFault] = Field(default_factory=list)
    defects: list[PlacedDefect] = Field(default_factory=list)
    start_distance_m: float = Field(0.4, gt=0.1, le=5, description="Camera-to-rope distance at take-off")
    start_offset_m: float = Field(0.0, ge=-5, le=5, description="Lateral offset from the rope group's centre at take-off")


class Mission(Strict):
    """A whole mission file."""

    mission: str = Field(..., min_length=1, description="Mission name, used for the flight folder and the report")
    building: Building
    ropes: Ropes = Ropes()
    drone: Drone = Drone()
    stages: list[Stage] = Field(..., min_length=1)
    pipeline: Pipeline = Pipeline()
    inspection: Inspection = Inspection()
    safety: Safety = Safety()
    rope_map: RopeMapSettings = RopeMapSettings()
    output: Output = Output()
    sim: Sim = Sim()

    @model_validator(mode="after")
    def _defects_on_existing_ropes(self) -> "Mission":
        for defect in self.sim.defects:
            if defect.rope >= self.ropes.count:
                raise ValueError(f"sim.defects names rope {defect.rope} but there are {self.ropes.count} ropes (0..{self.ropes.count - 1})")
        return self
