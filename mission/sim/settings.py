"""The simulator's settings: the mission file's ``sim`` section, validated through the options hook.

The core keeps ``sim`` as a plain section and hands it to this model (the plugin ``sim``'s options model), so
the simulator's turbulence, lighting, camera, faults and placed defects are the simulator's own business.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from mission.api import Mission, Strict


def _mission(info: ValidationInfo) -> Mission | None:
    """The mission these settings belong to, when the loader validates them in its context."""
    context: Any = info.context
    return context.get("mission") if isinstance(context, dict) else None


GRAVITY_M_S2 = 9.81
GUST_SIGMAS = 3.0
"""A gust this many RMS strong may take all the drone's sideways thrust, and no more: stronger turbulence blows
any drone of that tilt off station whatever its executive does, so the simulator refuses to fly it."""


def sideways_authority_m_s2(mission: Mission) -> float:
    """The sideways acceleration the mission's drone can command: g tan(``drone.max_tilt_deg``)."""
    return GRAVITY_M_S2 * math.tan(math.radians(mission.drone.max_tilt_deg))


class Turbulence(Strict):
    gust_m_s2: float = Field(
        0.15, ge=0, le=5, description="RMS of the random gust acceleration (at most a third of g tan(drone.max_tilt_deg))"
    )
    correlation_s: float = Field(1.5, gt=0, le=60, description="How long a gust lasts")

    @field_validator("gust_m_s2")
    @classmethod
    def _within_the_drones_authority(cls, gust_m_s2: float, info: ValidationInfo) -> float:
        mission = _mission(info)
        if mission is not None and GUST_SIGMAS * gust_m_s2 > sideways_authority_m_s2(mission):
            authority = sideways_authority_m_s2(mission)
            raise ValueError(
                f"{gust_m_s2:g} m/s^2 RMS is more than a drone tilting at most {mission.drone.max_tilt_deg:g} deg "
                f"(drone.max_tilt_deg) can hold against: its {GUST_SIGMAS:g}-sigma gusts would need more than its "
                f"{authority:.2f} m/s^2 of sideways thrust; at most {authority / GUST_SIGMAS:.2f}"
            )
        return gust_m_s2


class Lighting(Strict):
    torch_power: float = Field(1.0, gt=0, le=10, description="Relative torch brightness")
    torch_cone_deg: float = Field(70.0, gt=5, le=180)
    ambient: float = Field(0.02, ge=0, le=1, description="Ambient light, as a fraction of white")


FaultKind = Literal[
    "camera_blackout", "frame_drop", "torch_failure", "telemetry_freeze", "telemetry_delay", "command_link_loss",
    "gust", "velocity_bias", "battery_sag", "plugin_error", "plugin_hang",
]
FAULT_MAGNITUDES: dict[str, tuple[str, float]] = {
    "telemetry_delay": ("s", 60.0),
    "gust": ("m/s^2", 20.0),
    "velocity_bias": ("m/s", 2.0),
    "battery_sag": ("fraction of a full charge", 1.0),
    "plugin_hang": ("s", 600.0),
}
"""The kinds that take a ``magnitude``: its unit and its largest value."""
DIRECTED_FAULTS = ("gust", "velocity_bias")
INSTANT_FAULTS = ("battery_sag",)


class Fault(Strict):
    """A fault the simulator injects: at a flight time (``at_s``) or at random onsets (``rate_per_min``, from the seed)."""

    kind: FaultKind
    at_s: float | None = Field(None, ge=0, le=36000, description="Flight time (seconds since take-off) of the onset")
    rate_per_min: float | None = Field(None, gt=0, le=60, description="Random onsets per minute of flight, instead of at_s")
    duration_s: float | None = Field(None, gt=0, le=3600, description="How long each onset lasts (not for battery_sag)")
    magnitude: float | None = Field(None, gt=0, description="Strength, in the unit of the kind (see docs/safety.md)")
    direction_deg: float | None = Field(
        None, ge=-360, le=360, description="gust, velocity_bias: degrees clockwise from the camera's view at take-off (default: random)"
    )

    @model_validator(mode="after")
    def _consistent(self) -> "Fault":
        if (self.at_s is None) == (self.rate_per_min is None):
            raise ValueError("give either at_s or rate_per_min")
        if self.kind in INSTANT_FAULTS and self.duration_s is not None:
            raise ValueError(f"{self.kind} is instantaneous: it takes no duration_s")
        if self.kind not in INSTANT_FAULTS and self.duration_s is None:
            raise ValueError(f"{self.kind} needs duration_s")
        self._check_magnitude()
        if self.direction_deg is not None and self.kind not in DIRECTED_FAULTS:
            raise ValueError(f"{self.kind} takes no direction_deg (only {', '.join(DIRECTED_FAULTS)} do)")
        return self

    def _check_magnitude(self) -> None:
        if self.kind not in FAULT_MAGNITUDES:
            if self.magnitude is not None:
                raise ValueError(f"{self.kind} takes no magnitude")
            return
        unit, largest = FAULT_MAGNITUDES[self.kind]
        if self.magnitude is None:
            raise ValueError(f"{self.kind} needs a magnitude ({unit})")
        if self.magnitude > largest:
            raise ValueError(f"{self.kind} magnitude must be at most {largest:g} {unit}")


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

    @field_validator("rope")
    @classmethod
    def _on_a_rope_of_the_mission(cls, rope: int, info: ValidationInfo) -> int:
        mission = _mission(info)
        if mission is not None and rope >= mission.ropes.count:
            count = mission.ropes.count
            raise ValueError(f"names rope {rope} but there are {count} ropes (0..{count - 1})")
        return rope

    @field_validator("from_m", "to_m")
    @classmethod
    def _on_the_inspected_rope(cls, height_m: float, info: ValidationInfo) -> float:
        mission = _mission(info)
        top_m = None if mission is None else mission.building.rope_length_m
        if top_m is not None and height_m > top_m:
            raise ValueError(f"{height_m:g} m is above the rope to inspect (building.rope_length_m: {top_m:g})")
        return height_m


def _span(kind: type, low: float, high: float) -> Any:
    """The type of a ``[low, high]`` range whose ends lie within ``low`` and ``high``."""
    end = Annotated[kind, Field(ge=low, le=high)]
    return tuple[end, end] | None


class RandomiseRanges(Strict):
    """Ranges for ``sim.randomise`` to draw from instead of its own (``mission.sim.randomise.RANGES``), each
    ``[low, high]``: a campaign over the shafts of one building (``rope_length_m: [26, 30]``) or one lift's ropes."""

    rope_count: _span(int, 1, 12) = None
    diameter_mm: _span(float, 4, 40) = None
    spacing_diameters: _span(float, 1.5, 20) = None
    rope_length_m: _span(float, 1, 500) = None
    standoff_cm: _span(float, 10, 60) = None
    gust_m_s2: _span(float, 0, 5) = None
    correlation_s: _span(float, 0.1, 60) = None
    torch_fraction: _span(float, 0.05, 1) = None
    start_pct: _span(float, 1, 100) = None

    @model_validator(mode="after")
    def _low_before_high(self) -> "RandomiseRanges":
        for name, span in self:
            if span is not None and span[0] > span[1]:
                raise ValueError(f"{name}: [low, high] with low <= high, got [{span[0]:g}, {span[1]:g}]")
        return self

    def drawn(self, defaults: dict[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
        """``defaults`` with the ranges named here in their place."""
        return defaults | {name: span for name, span in self if span is not None}


class SimSettings(Strict):
    """The mission's ``sim`` section: the simulated shaft. Ignored by real drones.

    Validated with the mission as context (the loader passes it): placed defects must be on a rope the
    mission has, and on the stretch it inspects.
    """

    seed: int = Field(0, ge=0)
    randomise: bool = Field(
        False, description="Draw the shaft, ropes, turbulence, starting charge and faults from the seed (docs/campaign.md)"
    )
    randomise_ranges: RandomiseRanges = Field(
        RandomiseRanges(), description="What sim.randomise draws from where it is not its own range (docs/campaign.md)"
    )
    turbulence: Turbulence = Turbulence()
    lighting: Lighting = Lighting()
    camera_noise: float = Field(0.02, ge=0, le=0.5, description="Sensor noise standard deviation, fraction of white")
    jpeg_quality: int = Field(80, ge=10, le=100)
    faults: list[Fault] = Field(default_factory=list, description="Faults to inject (see docs/safety.md)")
    defects: list[PlacedDefect] = Field(default_factory=list)
    start_distance_m: float | None = Field(
        None, gt=0.1, le=5,
        description="Where the simulated drone really stands, camera to rope plane (default: building.takeoff.distance_m); "
                    "given alone it is also where the mission says the drone was put",
    )
    start_offset_m: float | None = Field(
        None, ge=-5, le=5,
        description="How far right of the rope group's centre the simulated drone really stands (default: building.takeoff.offset_m)",
    )

    @classmethod
    def of(cls, mission: Mission) -> "SimSettings":
        """The validated ``sim`` section of a loaded mission."""
        return cls.model_validate(mission.sim, context={"mission": mission})

    def start_xy_m(self, mission: Mission) -> tuple[float, float]:
        """Where the simulated drone stands at take-off: (right of the rope group's centre, in front of the rope plane)."""
        takeoff = mission.building.takeoff
        offset_m = takeoff.offset_m if self.start_offset_m is None else self.start_offset_m
        distance_m = takeoff.distance_m if self.start_distance_m is None else self.start_distance_m
        return offset_m, distance_m
