"""Each rope's distance from every cue the frame offers, each with its uncertainty, fused.

Cues (``ranging`` has their geometry): the strand pitch (``pitch``: a told construction's, or what the
flight measured), the spacing of neighbouring ropes, a range sensor, and the width of a rope of the nominal
diameter. The width is the one cue that cannot scale a diameter (it would read the nominal back), so each
rope gets two figures: the distance that may scale its diameter (``scale``: the fusion of the cues
independent of its own width), and the best distance (``distance``: all cues, a width that disagrees with
the others by more than ``OUTLIER_SIGMAS`` left out, as a thin section's does).
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass

import numpy as np

from mission.api import CameraIntrinsics, Telemetry
from plugins.default.geometry import bearing_rad, level_bearing_rad
from plugins.default.options import Settings
from plugins.default.pitch import FlightPitch, Pitch, combined, measured_pitch
from plugins.default.ranging import RopeSighting, spacing_distances_m, strand_distance_m
from plugins.default.recognition import RopeBand

SENSOR_SIGMA_M = 0.005
"""A forward range sensor's standard deviation (a laser rangefinder's few millimetres)."""
SPACING_SIGMA = 0.03
"""Relative standard deviation of a distance from the rope spacing (the mission's spacing is a few mm off)."""
NOMINAL_SIGMA = 0.04
"""Relative standard deviation of a rope's width-derived distance from its nominal diameter (wear)."""
EDGE_SIGMA_PX = 0.35
"""Standard deviation of one sub-pixel edge."""
PERIOD_SIGMA = 0.012
"""Relative standard deviation of a strand period measured over ``PERIOD_CYCLES`` cycles or more."""
PERIOD_CYCLES = 10
MIN_PERIOD_PX = 3.0
"""Shortest strand period a strand cue is taken from: nearer the 2 px a row can sample, a finer period folds
into a longer one (a lone 8.4 mm rope 0.6 to 0.9 m away, periods 2.1 px and less, read 2.6 to 2.9 px: ranged
25 % short while claiming 3.5 %; rendered far ropes under 3 px ranged a median 10 % short)."""
NARROW_PX = 6.0
MIN_PEAK_SNR, MIN_PEAK_PROMINENCE = 60.0, 8.0
ALIAS_SIGMA = 0.3
"""On a rope narrower than ``NARROW_PX`` a strand peak weaker than ``MIN_PEAK_SNR`` over the spectrum's floor
(``StrandTexture.snr``) or than ``MIN_PEAK_PROMINENCE`` over its shoulders ranges to ``ALIAS_SIGMA`` and never
measures the pitch: so narrow, a rope may be far enough for its strands to be finer than a row can sample, and a
weak or broad peak is as likely an alias or JPEG's 8 px blocks. Lone 8-15 mm ropes 0.6 to 0.9 m away (3 to
5.6 px wide, true periods under 3 px) read periods 1.5 to 2 times as long (or 4 px) at peaks of 6 to 90 and
prominences of 4 to 16, ranged 26 to 50 % short claiming 3 %, and taught the pose a drift that flew seed 127 of
the campaign into the wall. Such peaks still count, loosely: on ropes 10-40 cm away most are right (the
standard sweep's distance error grew by a sixth when they were dropped)."""
BLUR_WIDENING = 1.0
"""Relative width error, per pixel of edge ramp beyond the sharp one, per pixel of width: blur widens a narrow
rope (rendered 8-12 mm ropes 40-110 cm away, ramps of 2-4 px: widths 3 to 8 px read 8 to 41 % short)."""
OUTLIER_SIGMAS = 3.0
FOREIGN_RATIO, FOREIGN_WIDTH_SIGMA = 1.5, 0.2
"""A scale that puts a rope measured to ``FOREIGN_WIDTH_SIGMA`` (relative) at more than ``FOREIGN_RATIO`` times its
nominal diameter, or less than its inverse, is not its own but a false neighbour's plane (a close rope 7 cm away,
84 px wide, took the 55 cm of a striped rail beside it), and its width ranges it: no wear thins a rope by a third.
A rope measured more loosely (a fifth or worse) keeps the scale: a band that caught only its crown (a third of the
width, on shiny or rouged ropes) is likelier wrong than the plane (seed 7301: 4.47 cm mean error, 4.97 if every
such rope took its width, 4.40 as here)."""
PITCH_SAMPLE_SIGMA = 0.1
"""Loosest distance (relative sigma) a flight learns the pitch from: a blurred narrow rope's width, whose error is
one-sided, taught a lone rope's flight a pitch 9 % short, and every strand range after it read short by as much."""
FRAME_PITCH_BELOW = 0.05
"""A pitch known less well than this is bettered by the one the frame's own ropes show (``_frame_pitch``)."""


@dataclass(frozen=True)
class RopeRange:
    """A rope's distance (m, with its standard deviation), and the distance that may scale its diameter."""

    distance_m: float
    sigma_m: float
    scale_m: float | None = None
    scale_sigma_m: float | None = None


@dataclass(frozen=True)
class _Cue:
    distance_m: float
    sigma_m: float


def rope_ranges(bands: tuple[RopeBand, ...], telemetry: Telemetry | None, options: Settings, camera: CameraIntrinsics,
                pitch: Pitch | None, flight: FlightPitch | None = None,
                carried: list[RopeRange | None] | None = None) -> list[RopeRange | None]:
    """The range of each rope (None where no cue reaches it); a flight's pitch log (``flight``) gets the
    pitch every rope ranged without its strands showed. A rope with a ``carried`` range (tracking's, from
    the last frame) keeps it."""
    carried = carried or [None] * len(bands)
    if all(c is not None for c in carried):
        return list(carried)
    axes = np.array([level_bearing_rad(band.center_px, band.line.middle_row_px, band.line.slope, camera) for band in bands])
    unit = [None if c is not None or not _period_resolved(band) else strand_distance_m(sighting_of(band, camera), 1.0, camera)
            for band, c in zip(bands, carried)]  # distance per metre of pitch
    sure = [None if u is None or _weak_peak(b) else u for u, b in zip(unit, bands)]  # those that may measure the pitch
    widths = [_width_cue(band, options, camera) for band in bands]
    if pitch is None or pitch.sigma > FRAME_PITCH_BELOW:
        pitch = combined(pitch, _frame_pitch(sure, widths))
    strands = [None if u is None or pitch is None else _Cue(u * pitch.pitch_m, u * pitch.pitch_m * math.hypot(pitch.sigma, _period_sigma(b)))
               for u, b in zip(unit, bands)]
    others = _independent_cues(axes, strands, telemetry, options)
    if flight is not None:
        _log_pitch(flight, sure, others, widths)
    scales = [_fused([c for c in (s, o) if c is not None]) for s, o in zip(strands, others)]
    scales = _plane_filled(scales, axes)
    ranges: list[RopeRange | None] = []
    for scale, width, kept in zip(scales, widths, carried):
        if kept is not None:
            ranges.append(kept)
            continue
        if scale is None:
            ranges.append(None if width is None else RopeRange(width.distance_m, width.sigma_m))
            continue
        if width is not None and _foreign(width, scale):
            ranges.append(RopeRange(width.distance_m, width.sigma_m))
            continue
        cues = [scale] + ([width] if width is not None and _agrees(width, scale) else [])
        best = _fused(cues)
        ranges.append(RopeRange(best.distance_m, best.sigma_m, scale.distance_m, scale.sigma_m))
    return ranges


def sighting_of(band: RopeBand, camera: CameraIntrinsics) -> RopeSighting:
    """What ranging needs of a recognised rope."""
    columns_px = band.aligned.image_column_px(band.face_columns, band.line.middle_row_px)
    return RopeSighting(
        left_rad=bearing_rad(band.left_px, camera),
        right_rad=bearing_rad(band.right_px, camera),
        axis_rad=bearing_rad(band.center_px, camera),
        texture=band.texture,
        face_columns_rad=np.arctan2(np.asarray(columns_px) - camera.cx_px, camera.fx_px),
        rows_per_px_along=1 / math.hypot(1.0, band.line.slope),
    )


def _period_resolved(band: RopeBand) -> bool:
    """Whether the band's strand period is long enough to be told from an alias (``MIN_PERIOD_PX``)."""
    return band.texture.period_px is not None and band.texture.period_px >= MIN_PERIOD_PX


def _weak_peak(band: RopeBand) -> bool:
    """Whether a narrow rope's strand peak is too weak or broad to be told from an alias (``NARROW_PX``,
    ``MIN_PEAK_SNR``, ``MIN_PEAK_PROMINENCE``)."""
    texture = band.texture
    return band.width_px < NARROW_PX and (texture.snr < MIN_PEAK_SNR or texture.prominence < MIN_PEAK_PROMINENCE)


def _period_sigma(band: RopeBand) -> float:
    """Relative uncertainty of a band's strand period: ``PERIOD_SIGMA``, growing as fewer cycles show, and
    ``ALIAS_SIGMA`` for a weak peak on a narrow rope."""
    if _weak_peak(band):
        return ALIAS_SIGMA
    period_px = band.texture.period_px or 1.0
    cycles = band.aligned.pixels.shape[0] / period_px
    return PERIOD_SIGMA * max(1.0, PERIOD_CYCLES / max(cycles, 1.0))


def _width_cue(band: RopeBand, options: Settings, camera: CameraIntrinsics) -> _Cue | None:
    """The distance at which a rope of the nominal diameter looks as wide (its mean outline, the strands'
    scallops included), or None without a nominal or for a rope whose width was guessed."""
    if options.nominal_diameter_mm is None or band.guessed or band.width_px <= 0:
        return None
    half_angle = (bearing_rad(band.right_px, camera) - bearing_rad(band.left_px, camera)) / 2
    distance_m = options.nominal_diameter_mm * options.outline_factor / 2000 / math.sin(max(half_angle, 1e-6))
    blur = BLUR_WIDENING * max(0, band.edge_ramp_px - 1) / band.width_px
    sigma = math.hypot(NOMINAL_SIGMA, math.sqrt(2) * EDGE_SIGMA_PX / band.width_px, blur)
    return _Cue(distance_m, distance_m * sigma)


def _frame_pitch(unit: list[float | None], widths: list[_Cue | None]) -> Pitch | None:
    """The pitch the frame's own ropes show at their nominal width, if two or more show their strands (the
    ropes of a shaft are alike): with it each rope's diameter is measured against the others'."""
    samples = [w.distance_m / u for u, w in zip(unit, widths) if u is not None and w is not None and u > 0]
    if len(samples) < 2:
        return None
    return measured_pitch(samples, NOMINAL_SIGMA)


def _independent_cues(axes: np.ndarray, strands: list[_Cue | None], telemetry: Telemetry | None,
                      options: Settings) -> list[_Cue | None]:
    """Per rope, the fusion of the cues that are neither its strands nor its width: a range sensor, the spacing."""
    if telemetry is not None and telemetry.range_forward_m is not None:
        return [_Cue(float(telemetry.range_forward_m / math.cos(a)), SENSOR_SIGMA_M) for a in axes]
    if options.spacing_mm is None or axes.size < 2:
        return [None] * axes.size
    forwards = [s.distance_m * math.cos(a) for s, a in zip(strands, axes) if s is not None]
    guess_m = float(statistics.median(forwards)) if forwards else None
    spacing = None if guess_m is None else spacing_distances_m(axes, guess_m, options.spacing_mm / 1000)
    if spacing is None:
        return [None] * axes.size
    return [_Cue(float(d), float(d) * SPACING_SIGMA / math.sqrt(axes.size - 1)) for d in spacing]


def _log_pitch(flight: FlightPitch, unit: list[float | None], others: list[_Cue | None], widths: list[_Cue | None]) -> None:
    """Give the flight the pitch of every rope that shows its strands and was ranged without them, to
    ``PITCH_SAMPLE_SIGMA`` or better."""
    for u, other, width in zip(unit, others, widths):
        cue = other or width
        if u is not None and u > 0 and cue is not None and cue.sigma_m <= PITCH_SAMPLE_SIGMA * cue.distance_m:
            flight.add(cue.distance_m / u, cue.sigma_m / cue.distance_m)


def _plane_filled(scales: list[_Cue | None], axes: np.ndarray) -> list[_Cue | None]:
    """Ropes without a scale take the forward depth of those with one (they hang in one plane)."""
    known = [(s, a) for s, a in zip(scales, axes) if s is not None]
    if not known or len(known) == len(scales):
        return scales
    forwards = [s.distance_m * math.cos(a) for s, a in known]
    forward_m = float(statistics.median(forwards))
    spread_m = max(float(np.std(forwards)) if len(forwards) > 1 else 0.0, max(s.sigma_m for s, _ in known))
    return [s if s is not None else _Cue(forward_m / math.cos(a), spread_m / math.cos(a)) for s, a in zip(scales, axes)]


def _fused(cues: list[_Cue]) -> _Cue | None:
    """The inverse-variance mean of independent cues."""
    if not cues:
        return None
    weights = [1 / max(c.sigma_m, 1e-6) ** 2 for c in cues]
    total = sum(weights)
    return _Cue(sum(w * c.distance_m for w, c in zip(weights, cues)) / total, 1 / math.sqrt(total))


def _agrees(width: _Cue, scale: _Cue) -> bool:
    """Whether a width-derived distance agrees with the independent one within ``OUTLIER_SIGMAS``."""
    return abs(width.distance_m - scale.distance_m) <= OUTLIER_SIGMAS * math.hypot(width.sigma_m, scale.sigma_m)


def _foreign(width: _Cue, scale: _Cue) -> bool:
    """Whether a scale is too far from a precisely measured rope's width-derived distance to be its own
    (``FOREIGN_RATIO``, ``FOREIGN_WIDTH_SIGMA``)."""
    ratio = width.distance_m / scale.distance_m
    return width.sigma_m <= FOREIGN_WIDTH_SIGMA * width.distance_m and not 1 / FOREIGN_RATIO <= ratio <= FOREIGN_RATIO
