"""Broken wires: thin bright strokes just outside the rope's envelope, rooted at its edge.

Fresh steel at a wire end is brighter than the rope's face (no limb shading), and nothing else bright
lies within a diameter of a rope's edge: the wall is dark, the next rope further away. Each stroke is
one connected group of bright pixels beside the rope, reported with its box so that the report can
count wires per lay length.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from mission.api import Defect
from plugins.default.aligned import AlignedRope, align_rope
from plugins.default.candidates import TEXTURE_EDGED
from plugins.default.edges import SHARP_RAMP_PX
from plugins.default.options import DefaultOptions
from plugins.default.quantiles import medians_along, percentile
from plugins.default.recognition import RopeBand
from plugins.default.reduced import block_centres_px, detector_step, reduced

EDGE_CLEARANCE_PX = 1.5
"""Columns next to a sharp edge left out: the rope's own soft edge and JPEG ringing."""
BLUR_CLEARANCE = 0.25
"""Further columns left out per column of edge ramp beyond a sharp one: motion blur across the rope smears its
bright steel past the edge, as bright as a wire close in (a quarter kept the most wires and the fewest halos
on tuning frames)."""
ROOT_REACH_PX = 2.5
"""A stroke must come this close to the edge clearance: wires grow out of the rope."""
MIN_STROKE_PX = 2
STROKE_LENGTH_WIDTHS = 0.06
"""The shortest stroke that is a wire, in the rope's widths (a wire end is some strand widths long; on a rope
140 px wide a speck of 3 px is its own crest's glint at the limb)."""
LONGEST_WIDTHS = 0.8
"""The longest stroke that is a wire end, in the rope's widths (plus the motion blur's ``TALL_STROKE_PX``)."""
TEXTURE_EDGE_CLEARANCE = 0.05
"""Further columns left out, in the rope's widths, beside a rope whose edges were placed by its texture."""
STROKE_PX, STROKE_WIDTHS = 2.5, 0.1
"""The thickest stroke that is a wire: this many px, or this share of the rope's width (a wire is about a
fifteenth of a rope's diameter); thicker, it is a blob: film, dirt or a glare caught beside the rope."""
TALL_STROKE_RATIO, TALL_STROKE_PX = 3.0, 10
"""A wire sticks out sideways, at most about 45 degrees above the horizontal, so its stroke is no taller than
it is wide but for the motion blur (up to 9 px): a component taller than this is a strip along the rope's
edge (its own bright steel where a partial colour patch shifts the band, or a rail beside it), not a wire."""
STROKE_SIGNIFICANCE = 5.0
"""A stroke's brightness above the wall, summed over its pixels, must be this many times the wall's noise times
the square root of its area (a z-score): on a lit wall the rope's crest stands little above it, the fraction
``wire_contrast`` of that margin falls inside the sensor's noise, and specks of two or three pixels pass it."""
PIXEL_NOISE_SIGMAS = 3.0
"""A wire pixel stands at least this many times the wall's noise above its column's wall."""
NOISE_FLOOR = 0.5
"""The least noise a wall is taken to have, in gray levels (a rendered wall with no noise but its quantisation)."""


def wire_defects(gray: np.ndarray, seq: int, band: RopeBand, neighbours_px: tuple[float | None, float | None],
                 options: DefaultOptions) -> list[Defect]:
    """One broken_wire Defect per bright stroke beside the rope in frame ``seq`` (``gray``: its gray levels);
    ``neighbours_px`` are the next ropes' axes. A wide rope is looked at reduced (``reduced``): lengths below are
    in reduced pixels, the boxes in the image's."""
    step = detector_step(band.width_px)
    width_px = band.width_px / step
    half_width_px = width_px / 2
    clearance_px = EDGE_CLEARANCE_PX + BLUR_CLEARANCE * max(0.0, band.edge_ramp_px / step - SHARP_RAMP_PX)
    if band.polarity == TEXTURE_EDGED:  # placed where the texture starts, the edge may lie inside the crests' reach
        clearance_px += TEXTURE_EDGE_CLEARANCE * width_px
    margin_px = options.wire_margin_diameters * width_px
    for neighbour in neighbours_px:
        if neighbour is not None:
            margin_px = min(margin_px, abs(neighbour - band.center_px) / 2 / step - half_width_px)
    if margin_px <= clearance_px + 1:
        return []
    half_px = int(math.ceil(step * (half_width_px + margin_px)))
    aligned = align_rope(gray, band.line, half_px, band.line.first_row, band.line.last_row)
    pixels = reduced(aligned.pixels, step, brightest=True)  # a wire thinner than a block keeps its brightness
    crop_columns_px = block_centres_px(pixels.shape[1], step)
    axis_offset_px = band.center_px - band.line.column_at_px(band.line.middle_row_px)
    offset_px = np.abs(crop_columns_px - half_px - axis_offset_px) / step
    beside = (offset_px >= half_width_px + clearance_px) & (offset_px <= half_width_px + margin_px)
    # columns the resampling took from beyond the border repeat the image's last column (the rope's, for a
    # rope cut by the border): not looked at
    rows_px = aligned.first_row + block_centres_px(pixels.shape[0], step)
    looked = beside[None, :] & in_image(aligned, crop_columns_px, rows_px, gray.shape[1])
    if not looked.any():
        return []
    # the wall of each column is its median down the rope (a wire is a few rows of it): a lit backdrop on one
    # side, a dark one on the other, a lens flare's glow across them, each is its own column's wall
    wall = medians_along(pixels, axis=0)[None, :]
    # the rope's crest: its middle half (at least the column nearest its axis, for a rope a few px wide whose
    # band centre falls between columns)
    core = offset_px <= max(half_width_px / 2, float(offset_px.min()))
    crest = percentile(pixels[:, core], 90)
    # a wire pixel stands a fraction of the crest's margin over the wall, and out of the wall's noise: beside a
    # rope darker than a lit wall that margin is nothing, and half the wall would pass, one blob with the wire in it
    over_crest_margin = (pixels >= wall + options.wire_contrast * np.maximum(crest - wall, 1.0)) & looked
    if not over_crest_margin.any():  # no pixel stands out even before the noise is asked: no wire
        return []
    excess = pixels - wall
    noise = _wall_noise(excess, looked)
    bright = over_crest_margin & (pixels >= wall + PIXEL_NOISE_SIGMAS * noise)
    if not bright.any():
        return []
    count, labels, stats, _ = cv2.connectedComponentsWithStats(bright.astype(np.uint8), connectivity=8)
    significance = _stroke_significance(excess, labels, stats[:, cv2.CC_STAT_AREA], noise)
    # a thin stroke is spread as far as the rope's edge is: by whatever ramps an edge beyond its one pixel (the
    # pixel footprint, resampling, JPEG, motion blur across)
    thickest_px = max(STROKE_PX, STROKE_WIDTHS * width_px) + max(0.0, band.edge_ramp_px / step - 1)
    found = []
    for label in range(1, count):
        x, y, w, h, area = stats[label]
        reach = offset_px[x : x + w].min()
        if significance[label] < STROKE_SIGNIFICANCE:  # the wall's own noise
            continue
        if area < MIN_STROKE_PX or max(w, h) < STROKE_LENGTH_WIDTHS * width_px or reach > half_width_px + clearance_px + ROOT_REACH_PX:
            continue
        if h > TALL_STROKE_RATIO * w + TALL_STROKE_PX:  # a strip along the edge (the rope's own steel beside a patch)
            continue
        if area > thickest_px * max(w, h):  # a blob, not a stroke (something caught on the rope, a glare)
            continue
        if max(w, h) > LONGEST_WIDTHS * width_px + TALL_STROKE_PX:  # longer than a wire end sticks out: a flare's arc
            continue
        row = aligned.first_row + step * y
        columns = aligned.image_column_px(np.array([step * x, step * (x + w) - 1], float), row + step * h / 2)
        box = (int(math.floor(columns.min())), int(row), int(math.ceil(columns.max() - columns.min())) + 1, int(step * h))
        found.append(Defect(kind="broken_wire", severity=min(1.0, float(area) / (width_px * 2)), box_px=box, evidence_seq=seq))
    return found


def _wall_noise(excess: np.ndarray, looked: np.ndarray) -> float:
    """The wall's noise beside the rope: the robust standard deviation (1.4826 median absolute deviation) of the
    looked-at pixels from their column's wall (``excess``: each pixel less its column's wall)."""
    deviations = np.abs(excess[looked])
    return 1.4826 * percentile(deviations, 50) if deviations.size else 0.0


def _stroke_significance(excess: np.ndarray, labels: np.ndarray, areas: np.ndarray, noise: float) -> np.ndarray:
    """Each component's (``labels``, pixel counts ``areas``) summed ``excess`` over the wall, in units of the wall's
    ``noise`` times the square root of its area: how far the stroke stands out of the noise."""
    sums = np.bincount(labels.ravel(), weights=excess.ravel(), minlength=areas.size)
    return sums / (max(noise, NOISE_FLOOR) * np.sqrt(np.maximum(areas, 1)))


def in_image(aligned: AlignedRope, columns_px: np.ndarray, rows_px: np.ndarray, width_px: int) -> np.ndarray:
    """Whether each of the crop's ``columns_px`` on each of its ``rows_px`` (both ascending) lies inside the image's
    ``width_px`` columns (rows x columns). The image column grows along the crop's columns and moves one way down
    its rows, so a crop whose corners lie inside lies wholly inside (the usual case: no column by column test)."""
    if rows_px.size and columns_px.size:
        corners_px = aligned.image_column_px(columns_px[[0, -1, 0, -1]], rows_px[[0, 0, -1, -1]])
        if corners_px.min() >= 0 and corners_px.max() <= width_px - 1:
            return np.ones((rows_px.size, columns_px.size), bool)
    image_px = aligned.image_column_px(columns_px[None, :], rows_px[:, None])
    return (image_px >= 0) & (image_px <= width_px - 1)
