"""The paper set's options (``pipeline.options.paper``), with the paper's defaults where it gives them."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator


class _Frozen(BaseModel):
    """Base of every options section: unknown keys are errors, values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class HsvRange(_Frozen):
    """A box in OpenCV's HSV space (hue 0..179). ``hue_min > hue_max`` wraps through red (0)."""

    hue_min: int = Field(..., ge=0, le=179)
    hue_max: int = Field(..., ge=0, le=179)
    sat_min: int = Field(..., ge=0, le=255)
    sat_max: int = Field(255, ge=0, le=255)
    val_min: int = Field(..., ge=0, le=255)
    val_max: int = Field(255, ge=0, le=255)

    @model_validator(mode="after")
    def _ordered(self) -> "HsvRange":
        if self.sat_min > self.sat_max or self.val_min > self.val_max:
            raise ValueError("sat_min/val_min must not exceed sat_max/val_max")
        return self


class PaperOptions(_Frozen):
    """Every tunable of the paper's method; the defaults are the baseline's."""

    white_threshold: int = Field(200, ge=1, le=255, description="Gray level at or above which a pixel is 'white'")
    white_gate_px: tuple[int, int] = Field((5, 30000), description="[min, max] white pixels in the frame for a rope to be looked for")
    template_score_min: float = Field(0.45, ge=-1, le=1, description="Normalised-correlation score a match needs")
    template_bar_px: int = Field(12, ge=1, le=200, description="Width of the synthetic template's bright bar")
    template_side_px: int = Field(12, ge=1, le=200, description="Width of each dark side of the synthetic template")
    template_height_px: int = Field(120, ge=1, le=4096, description="Height of the synthetic template (cut to the frame's)")
    profile_smooth_px: int = Field(3, ge=1, le=31, description="Box filter along x applied to the column profile")
    edge_level: float = Field(0.5, gt=0, lt=1, description="Fraction of the peak's height above its surround that bounds the rope")
    distance_a: float = Field(-3.0857, description="y_cm = a ln(x) + b, x = the rope's white-pixel count")
    distance_b: float = Field(38.591, description="y_cm = a ln(x) + b")
    rust_hsv: HsvRange = HsvRange(hue_min=9, hue_max=20, sat_min=70, val_min=40)
    rouge_hsv: HsvRange = HsvRange(hue_min=172, hue_max=6, sat_min=60, val_min=25)
    colour_fraction_min: float = Field(0.1, ge=0, le=1, description="Share of the rope's box a colour must cover to be reported")
    adaptive_block_px: int = Field(31, ge=3, le=255, description="Neighbourhood of the adaptive threshold (odd)")
    adaptive_c: float = Field(-4.0, description="Offset from the local mean of the adaptive threshold")
    morph_kernel_px: int = Field(3, ge=1, le=31, description="Side of the closing/opening kernel")
    hough_threshold: int = Field(15, ge=1, description="Votes a Hough line needs")
    hough_min_length_frac: float = Field(0.4, gt=0, le=1, description="Shortest edge line, as a fraction of the measured band's height")
    hough_max_gap_px: int = Field(6, ge=0, description="Largest gap joined inside one edge line")
    edge_max_tilt_deg: float = Field(10.0, ge=0, le=45, description="Largest tilt from vertical of an edge line")
    undersize_band_frac: float = Field(0.5, gt=0, le=1, description="Height of the band around the middle row the diameter is measured in")

    @model_validator(mode="after")
    def _consistent(self) -> "PaperOptions":
        if not 0 <= self.white_gate_px[0] <= self.white_gate_px[1]:
            raise ValueError("white_gate_px must be [min, max] with 0 <= min <= max")
        if self.adaptive_block_px % 2 == 0:
            raise ValueError("adaptive_block_px must be odd")
        return self
