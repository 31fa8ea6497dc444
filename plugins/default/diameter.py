"""The rope's diameter over the strand crests on the middle rows, from sub-pixel edges and a distance that
does not come from the width (strand pitch, rope spacing or a range sensor).

The edges are taken on the row-mean profile over whole lay lengths around the middle row, so that
every strand has passed each limb; the horizontal chord of a tilted rope is brought back to its
perpendicular width.
"""

from __future__ import annotations

import math

from mission.api import CameraIntrinsics, Reading
from plugins.default.candidates import TEXTURE_EDGED
from plugins.default.edges import SHARP_RAMP_PX, Edge
from plugins.default.geometry import bearing_rad
from plugins.default.options import Settings
from plugins.default.ranges import EDGE_SIGMA_PX, RopeRange
from plugins.default.recognition import RopeBand, band_edges_in_view

MIN_WINDOW_ROWS = 16
MAX_SIGMA = 0.08
"""Largest relative uncertainty of a diameter that gauges the rope (the under-size limit is 6 %; the envelope of
trust's ``max_relative_sigma``), and of the distance a diameter is scaled by. Looser readings for their edges'
noise alone (a 5.6 px rope's is 8.8 %) are still given: the host compares them only with the same rope's
either side, where hundreds of them average (a local thinning)."""
OUTLINE_SIGMA = 0.008
"""Relative spread of the outline factor over 6 to 9 strands, when the strands are not told."""
WALL_COLUMNS = 2
"""Columns of wall beyond an edge's ramp that the edge finder takes the wall's level from (``left_edge_of``)."""
BLURRED_RAMP_WIDTHS = 0.35
"""An edge blurred past a sharp one's ramp (motion blur across the rope) over this share of the rope's width or
more gives no diameter: the limb's shading no longer shows inside the ramp, and the edge reads inward. Readings
with such an edge read 5.6 to 9.7 % thin (medians by ramp over width, 0.35 to 0.5 and beyond) on 800 randomised
frames (seed 7301) and 7.5 % on a flight's 8 px ropes (campaign seed 90: 572 of its 18000 readings, and its one
false under-size finding), against -0.6 to +2.4 % below 0.35."""


def window_rows(band: RopeBand, distance_m: float, options: Settings, camera: CameraIntrinsics) -> tuple[int, int]:
    """Rows (first, last) of the aligned crop spanning ``diameter_window_lays`` lay lengths around the middle row."""
    lay_rows = camera.fy_px * options.lay_length_mm / 1000 / distance_m / math.hypot(1.0, band.line.slope)
    half_rows = max(MIN_WINDOW_ROWS, int(options.diameter_window_lays * lay_rows)) // 2
    middle = int(band.line.middle_row_px) - band.aligned.first_row
    rows = band.aligned.pixels.shape[0]
    first = min(max(0, middle - half_rows), rows)
    return first, min(rows, max(first + 2 * half_rows, middle + half_rows))


def patch_on_window(boxes_px: list[tuple[int, int, int, int]], band: RopeBand, distance_m: float, options: Settings,
                    camera: CameraIntrinsics) -> bool:
    """Whether a rust or rouge patch (its box, x y w h) reaches the rows the diameter is measured on. The edges
    are placed by brightness, and a patch over one limb but not the other moves its edge: rendered 10 mm
    ropes read 2 to 9 % thick under one, 15 mm ropes in flight 3 to 14 % thin."""
    first, last = window_rows(band, distance_m, options, camera)
    top, bottom = band.aligned.first_row + first, band.aligned.first_row + last
    return any(y < bottom and y + h > top for _x, y, _w, h in boxes_px)


def diameter_mm(band: RopeBand, distance_m: float, options: Settings, camera: CameraIntrinsics) -> float | None:
    """Diameter over the crests in mm on the middle rows, or None if an edge does not show there (or is blurred
    over much of the rope: ``BLURRED_RAMP_WIDTHS``): the mean outline the edges measure over
    ``Settings.outline_factor`` (the strands' scallops)."""
    first, last = window_rows(band, distance_m, options, camera)
    if last - first < MIN_WINDOW_ROWS:  # the rope does not reach the middle row
        return None
    origin_px = band.aligned.image_column_px(0.0, band.line.middle_row_px)
    left_found, right_found = band_edges_in_view(band.aligned.pixels[first:last], band.polarity, origin_px, camera.width_px)
    if left_found is None or right_found is None:  # cut off by the border
        return None
    if not walls_in_view(left_found, right_found, origin_px, camera.width_px):
        return None
    left, right = left_found.px, right_found.px
    if any(edge.ramp_px > SHARP_RAMP_PX and edge.ramp_px >= BLURRED_RAMP_WIDTHS * (right - left) for edge in (left_found, right_found)):
        return None
    chord_rad = bearing_rad(origin_px + right, camera) - bearing_rad(origin_px + left, camera)
    half_angle = chord_rad / 2 / math.hypot(1.0, band.line.slope)
    return 2000 * distance_m * math.sin(half_angle) / options.outline_factor


def walls_in_view(left: Edge, right: Edge, origin_px: float, width_px: int) -> bool:
    """Whether each edge's ramp and ``WALL_COLUMNS`` of wall beyond it lie inside the image (crop columns from
    image column ``origin_px``). Where the border cuts into them the wall's level is read off the ramp itself,
    which puts the edge inward: 12.85 mm ropes 1 to 3 px from the border read 0.6 to 2.9 mm thin in flight."""
    left_foot_px = origin_px + left.px - left.ramp_px / 2
    right_foot_px = origin_px + right.px + right.ramp_px / 2
    return left_foot_px >= WALL_COLUMNS - 0.5 and right_foot_px <= width_px - 0.5 - WALL_COLUMNS


def diameter_reading(band: RopeBand, scale: "RopeRange", options: Settings, camera: CameraIntrinsics) -> Reading | None:
    """``diameter_mm`` scaled by the rope's independent distance, with its standard deviation: the distance's,
    both edges' (``EDGE_SIGMA_PX`` each, over the rope's width) and, with the strands not told, the outline
    factor's spread over 6 to 9 strands. A rope that stands out of the wall by its texture alone has none: the
    texture rises 2 to 5 px (per edge) from its silhouette, 12 % of its width (the randomised sweep, seed 1001).
    Nor one scaled by a distance known worse than ``MAX_SIGMA``."""
    if scale.scale_m is None or band.polarity == TEXTURE_EDGED:  # where its texture rises, 2 to 5 px off its silhouette
        return None
    value = diameter_mm(band, scale.scale_m, options, camera)
    if value is None:
        return None
    ranged = math.hypot(scale.scale_sigma_m / scale.scale_m, 0.0 if options.strands_told else OUTLINE_SIGMA)
    if ranged > MAX_SIGMA:  # ranged by a pitch nobody told or measured: no measure of the diameter
        return None
    return Reading(value, value * math.hypot(ranged, math.sqrt(2) * EDGE_SIGMA_PX / max(band.width_px, 1.0)))
