"""One analysis per frame, shared by every hook that is asked about that frame.

The host asks for the ropes of a frame, then for the distance of each of them, then (post-flight) for
their diameters and defects: recognition runs once per frame and the other hooks look its results up.
Ranging needs every rope of the frame anyway (the spacing of neighbours), so it is done here too.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np

from mission.api import CameraIntrinsics, Frame, RopeDetection, Telemetry
from plugins.default.geometry import bearing_rad
from plugins.default.options import DefaultOptions, Settings
from plugins.default.profiles import brightest_channel_u8
from plugins.default.ranging import RopeSighting, spacing_distances_m, strand_distance_m
from plugins.default.recognition import RopeBand, find_rope_bands

_ANALYSES: "weakref.WeakKeyDictionary[Frame, FrameAnalysis]" = weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class FrameAnalysis:
    """The ropes of one frame, left to right, with the distance to each axis in m (None where unknown) and
    whether that distance is independent of the rope's width (only then can it scale a diameter)."""

    settings: Settings
    bands: tuple[RopeBand, ...]
    distances_m: tuple[float | None, ...]
    independent: tuple[bool, ...]
    gray: np.ndarray

    def band_of(self, detection: RopeDetection) -> int | None:
        """Index of the recognised rope a detection stands for (nearest axis within half a width), or None."""
        if not self.bands:
            return None
        index = int(np.argmin([abs(band.center_px - detection.center_x_px) for band in self.bands]))
        band = self.bands[index]
        return index if abs(band.center_px - detection.center_x_px) <= max(1.0, band.width_px / 2) else None


def frame_analysis(frame: Frame, settings: Settings, telemetry: Telemetry | None = None) -> FrameAnalysis:
    """The analysis of ``frame`` under ``settings``, made on first request and kept while the frame lives."""
    known = _ANALYSES.get(frame)
    if known is not None and (known.settings is settings or known.settings == settings):
        return known
    gray = brightest_channel_u8(frame.image)
    bands = tuple(find_rope_bands(frame, gray, settings))
    distances = rope_distances_m(bands, telemetry, settings, frame.intrinsics)
    analysis = FrameAnalysis(settings, bands, tuple(d for d, _ in distances), tuple(i for _, i in distances), gray)
    _ANALYSES[frame] = analysis
    return analysis


def known_analysis(frame: Frame, options: DefaultOptions) -> FrameAnalysis | None:
    """The analysis already made of ``frame`` with these options (whatever the rope geometry), or None."""
    known = _ANALYSES.get(frame)
    return known if known is not None and known.settings.tuning == options else None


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


def rope_distances_m(
    bands: tuple[RopeBand, ...], telemetry: Telemetry | None, options: Settings, camera: CameraIntrinsics
) -> list[tuple[float | None, bool]]:
    """(distance, independent of the width) to each rope's axis.

    The range sensor's if the drone has one (taken as the forward range to the rope plane); else each
    rope's strand pitch, combined with the spacing of neighbours when the spacing is known; a rope whose
    strands do not show takes the forward depth of those that do (the ropes hang in one plane); with no
    strands in view at all, the width of a rope of the nominal diameter, which cannot scale a diameter.
    """
    axes = np.array([bearing_rad(band.center_px, camera) for band in bands])
    if telemetry is not None and telemetry.range_forward_m is not None:
        return [(float(telemetry.range_forward_m / math.cos(a)), True) for a in axes]
    strands = [strand_distance_m(sighting_of(band, camera), options, camera) for band in bands]
    forwards = [d * math.cos(a) for d, a in zip(strands, axes) if d is not None]
    if not forwards:
        return [(_width_distance_m(band, options, camera), False) for band in bands]
    forward_m = float(np.median(forwards))
    filled = [d if d is not None else forward_m / math.cos(a) for d, a in zip(strands, axes)]
    spacing = None if options.spacing_mm is None else spacing_distances_m(axes, forward_m, options.spacing_mm / 1000)
    if spacing is None:
        return [(d, True) for d in filled]
    weight = options.spacing_weight * (len(bands) - 1)
    return [(float(s) if d is None else float((d + weight * s) / (1 + weight)), True) for d, s in zip(strands, spacing)]


def _width_distance_m(band: RopeBand, options: Settings, camera: CameraIntrinsics) -> float | None:
    """Distance at which a rope of the nominal diameter would look as wide as ``band`` (None without a nominal)."""
    if options.nominal_diameter_mm is None or band.guessed:
        return None
    half_angle = (bearing_rad(band.right_px, camera) - bearing_rad(band.left_px, camera)) / 2
    return options.nominal_diameter_mm / 2000 / math.sin(max(half_angle, 1e-6))
