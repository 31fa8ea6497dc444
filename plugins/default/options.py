"""The default set's options (``pipeline.options.default``) and the rope geometry they are used with.

The options are tuning only. The rope geometry comes from the host's ``ropes: RopeGeometry`` (the
mission's ``ropes``; in ``ropescout eval`` each frame's labelled nominal diameter, no count or spacing):
``Settings`` is the two together. Where ``ropes`` says None: no nominal diameter, any in
``diameter_range_mm`` is looked for; no spacing, the spacing is not used; no lay length or strands, the
mission file's defaults (``mission_file.Ropes``) are assumed.
"""

from __future__ import annotations

import math
from functools import cached_property, lru_cache

from pydantic import BaseModel, ConfigDict, Field, model_validator

from mission.api import RopeConstruction, RopeGeometry, Ropes

FALLBACK_LAY_LENGTH_MM = float(Ropes.model_fields["lay_length_mm"].default)
FALLBACK_STRANDS = int(Ropes.model_fields["strands"].default)
PITCH_RATIO_RANGE = (0.5, 1.5)
"""Strand pitch over diameter of any rope: lay 5.5 to 8 diameters over 6 to 9 strands is 0.61 to 1.33."""
TOLD_PITCH_RATIO_SLACK = (0.85, 1.35)
"""The told construction's pitch ratio, this far either way: a lay varies by several percent, a thin section is
up to a fifth narrower."""


class DefaultOptions(BaseModel):
    """Every tunable of the default set (the rope geometry is the host's ``ropes``, not an option)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    diameter_range_mm: tuple[float, float] = Field((6.0, 18.0), description="[min, max] rope diameters looked for when nominal_diameter_mm is unset")
    distance_range_cm: tuple[float, float] = Field((8.0, 50.0), description="[near, far] distances at which ropes are looked for")
    diameter_tolerance: float = Field(0.25, gt=0, lt=1, description="Accepted relative deviation of a rope's diameter from the nominal one (or from the range)")
    strips: int = Field(8, ge=3, le=32, description="Horizontal strips whose column profiles propose rope bands")
    min_strips: int = Field(3, ge=1, le=32, description="Strips a rope must show in")
    band_contrast_min: float = Field(8.0, gt=0, le=255, description="Gray levels a band must rise above the wall, in strip means")
    texture_snr_min: float = Field(6.0, gt=0, description="Strand-peak power over the median power of the searched band")
    texture_modulation_min: float = Field(0.02, ge=0, lt=1, description="Median relative row-to-row deviation a textured band needs (JPEG blocks give a weak periodic one)")
    roundness_min: float = Field(0.05, ge=0, lt=1, description="Limb darkening (1 - limbs / middle) that marks a textureless band as a round rope")
    diameter_window_lays: float = Field(2.0, gt=0, le=10, description="Rows around the middle row the diameter is measured over, in lay lengths")
    colour_sat_min: float = Field(0.12, gt=0, lt=1, description="Chroma, relative to the rope's own grey, that counts as coloured")
    rust_hue_deg: tuple[float, float] = Field((13.0, 40.0), description="[min, max] white-balanced hue of rust")
    rouge_hue_deg: tuple[float, float] = Field((-20.0, 13.0), description="[min, max] white-balanced hue of rouge (red wraps through 0)")
    colour_fraction_min: float = Field(0.02, ge=0, le=1, description="Share of the rope's pixels a colour must cover")
    colour_patch_min: float = Field(0.75, ge=0, description="Area of a colour's largest patch, in squared widths of the rope's interior")
    wire_contrast: float = Field(0.35, gt=0, le=1, description="Brightness a wire pixel needs outside the rope, as a fraction of the rope's crest above the wall")
    wire_margin_diameters: float = Field(0.9, gt=0, le=3, description="How far outside the rope's edge wires are looked for, in diameters")
    trusted_distance_cm: tuple[float, float] = Field((8.0, 50.0), description="[near, far] distances at which diameters are to be trusted")
    trusted_width_px: float = Field(6.5, gt=0, description="Narrowest rope image whose diameter is to be trusted")
    trusted_edge_blur_px: float = Field(6.0, gt=0, description="Widest edge ramp (motion blur across) of a rope whose diameter is to be trusted")
    trusted_bearing_deg: float = Field(30.0, gt=0, le=90, description="Widest angle off the camera's axis at which a rope's diameter is to be trusted")

    @model_validator(mode="after")
    def _ordered(self) -> "DefaultOptions":
        for name in ("diameter_range_mm", "distance_range_cm", "rust_hue_deg", "rouge_hue_deg", "trusted_distance_cm"):
            low, high = getattr(self, name)
            if low >= high:
                raise ValueError(f"{name} must be [min, max] with min < max")
        if self.min_strips > self.strips:
            raise ValueError("min_strips must not exceed strips")
        return self


class Settings(DefaultOptions):
    """The options with the rope geometry resolved from ``ropes`` (what the modules work with)."""

    lay_length_mm: float = FALLBACK_LAY_LENGTH_MM
    strands: int = FALLBACK_STRANDS
    nominal_diameter_mm: float | None = None
    spacing_mm: float | None = None
    count: int | None = None
    lay_told: bool = False
    strands_told: bool = False
    """Whether ``ropes`` gave the lay length, and the strands (else the fallbacks stand in)."""
    measured: RopeConstruction | None = None
    """What the flight measured of the ropes' construction (``ropes.measured``: told to the flight's post-flight
    inspection); None in flight."""

    @property
    def construction_told(self) -> bool:
        """Whether ``ropes`` gave both the lay length and the strands."""
        return self.lay_told and self.strands_told

    @cached_property
    def tuning(self) -> DefaultOptions:
        """The options alone (made once: every defect hook asks whether a frame's analysis was made with its options)."""
        return DefaultOptions.model_construct(**{name: getattr(self, name) for name in DefaultOptions.model_fields})

    @property
    def strand_pitch_m(self) -> float:
        """Along-rope distance from one strand crest to the next."""
        return self.lay_length_mm / 1000 / self.strands

    @property
    def outline_factor(self) -> float:
        """A stranded rope's mean outline over its crest diameter (what edges averaged over a lay measure):
        ``n`` strands of radius ``r_s`` touching on a circle ``R_p = R - r_s`` reach the envelope ``R`` where a
        strand is at the limb and ``R_p cos(d) + r_s`` a strand-angle ``d`` from it, so the mean is
        ``r_s + R_p (n / pi) sin(pi / n)``: 0.970 R for 6 strands, 0.982 R for 8."""
        sin_half = math.sin(math.pi / self.strands)
        strand = sin_half / (1 + sin_half)
        return strand + (1 - strand) * self.strands / math.pi * sin_half

    @property
    def told_strands(self) -> int | None:
        """The strands, if ``ropes`` told them."""
        return self.strands if self.strands_told else None

    @property
    def pitch_ratio_range(self) -> tuple[float, float]:
        """Strand pitch over rope diameter to look for: about the told construction's (a thin section raises
        it), else any rope's (lay 5.5 to 8 diameters over 6 to 9 strands, with a margin)."""
        if self.nominal_diameter_mm is None or not self.construction_told:
            return PITCH_RATIO_RANGE
        expected = self.lay_length_mm / self.strands / self.nominal_diameter_mm
        return expected * TOLD_PITCH_RATIO_SLACK[0], expected * TOLD_PITCH_RATIO_SLACK[1]

    @property
    def diameters_m(self) -> tuple[float, float]:
        """Smallest and largest rope diameter looked for, tolerance included."""
        low_mm, high_mm = self.diameter_range_mm if self.nominal_diameter_mm is None else (self.nominal_diameter_mm,) * 2
        return low_mm * (1 - self.diameter_tolerance) / 1000, high_mm * (1 + self.diameter_tolerance) / 1000


@lru_cache(maxsize=256)
def settings_for(options: DefaultOptions, ropes: RopeGeometry | None) -> Settings:
    """``options`` with the geometry of ``ropes`` (None fields: see the module's docstring)."""
    ropes = ropes or RopeGeometry()
    return Settings.model_construct(
        **{name: getattr(options, name) for name in DefaultOptions.model_fields},
        lay_length_mm=float(ropes.lay_length_mm or FALLBACK_LAY_LENGTH_MM),
        strands=int(ropes.strands or FALLBACK_STRANDS),
        nominal_diameter_mm=None if ropes.nominal_diameter_mm is None else float(ropes.nominal_diameter_mm),
        spacing_mm=None if ropes.spacing_mm is None else float(ropes.spacing_mm),
        count=ropes.count,
        lay_told=ropes.lay_length_mm is not None,
        strands_told=ropes.strands is not None,
        measured=ropes.measured,
    )
