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
from plugins.default.aligned import align_rope
from plugins.default.edges import SHARP_RAMP_PX
from plugins.default.options import DefaultOptions
from plugins.default.recognition import RopeBand

EDGE_CLEARANCE_PX = 1.5
"""Columns next to a sharp edge left out: the rope's own soft edge and JPEG ringing."""
BLUR_CLEARANCE = 0.25
"""Further columns left out per column of edge ramp beyond a sharp one: motion blur across the rope smears its
bright steel past the edge, as bright as a wire close in (a quarter kept the most wires and the fewest halos
on tuning frames)."""
ROOT_REACH_PX = 2.5
"""A stroke must come this close to the edge clearance: wires grow out of the rope."""
MIN_STROKE_PX = 2
TALL_STROKE_RATIO, TALL_STROKE_PX = 3.0, 10
"""A wire sticks out sideways, at most about 45 degrees above the horizontal, so its stroke is no taller than
it is wide but for the motion blur (up to 9 px): a component taller than this is a strip along the rope's
edge (its own bright steel where a partial colour patch shifts the band, or a rail beside it), not a wire."""


def wire_defects(gray: np.ndarray, seq: int, band: RopeBand, neighbours_px: tuple[float | None, float | None],
                 options: DefaultOptions) -> list[Defect]:
    """One broken_wire Defect per bright stroke beside the rope in frame ``seq`` (``gray``: its gray levels);
    ``neighbours_px`` are the next ropes' axes."""
    half_width_px = band.width_px / 2
    clearance_px = EDGE_CLEARANCE_PX + BLUR_CLEARANCE * max(0, band.edge_ramp_px - SHARP_RAMP_PX)
    margin_px = options.wire_margin_diameters * band.width_px
    for neighbour in neighbours_px:
        if neighbour is not None:
            margin_px = min(margin_px, abs(neighbour - band.center_px) / 2 - half_width_px)
    if margin_px <= clearance_px + 1:
        return []
    half_px = int(math.ceil(half_width_px + margin_px))
    aligned = align_rope(gray, band.line, half_px, band.line.first_row, band.line.last_row)
    offset_px = np.abs(np.arange(2 * half_px + 1) - half_px - (band.center_px - band.line.column_at_px(band.line.middle_row_px)))
    beside = (offset_px >= half_width_px + clearance_px) & (offset_px <= half_width_px + margin_px)
    # columns the resampling took from beyond the border repeat the image's last column (the rope's, for a
    # rope cut by the border): not looked at
    rows = np.arange(aligned.pixels.shape[0])[:, None] + aligned.first_row
    image_px = aligned.image_column_px(np.arange(2 * half_px + 1)[None, :], rows)
    looked = beside[None, :] & (image_px >= 0) & (image_px <= gray.shape[1] - 1)
    if not looked.any():
        return []
    wall = float(np.median(aligned.pixels[looked]))
    crest = float(np.percentile(aligned.pixels[:, offset_px <= half_width_px / 2], 90))
    bright = (aligned.pixels >= wall + options.wire_contrast * max(crest - wall, 1.0)) & looked
    count, labels, stats, _ = cv2.connectedComponentsWithStats(bright.astype(np.uint8), connectivity=8)
    found = []
    for label in range(1, count):
        x, y, w, h, area = stats[label]
        reach = offset_px[x : x + w].min()
        if area < MIN_STROKE_PX or reach > half_width_px + clearance_px + ROOT_REACH_PX:
            continue
        if h > TALL_STROKE_RATIO * w + TALL_STROKE_PX:  # a strip along the edge (the rope's own steel beside a patch)
            continue
        row = aligned.first_row + y
        columns = aligned.image_column_px(np.array([x, x + w - 1], float), row + h / 2)
        box = (int(math.floor(columns.min())), int(row), int(math.ceil(columns.max() - columns.min())) + 1, int(h))
        found.append(Defect(kind="broken_wire", severity=min(1.0, float(area) / (band.width_px * 2)), box_px=box, evidence_seq=seq))
    return found
