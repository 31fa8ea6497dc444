"""Rust and rouge, told apart by hue after white balance against the rope's own grey.

The torch's brightness and falloff scale all three channels alike, so chromaticity (each channel over
their sum) ignores them; dividing by the chromaticity of the rope's least coloured pixels removes the
torch's and the steel's tint. On that balanced colour rust is orange (hue about 22 degrees) and rouge a
dark red (hue about 4 degrees) whatever their strength, since a partial patch only dilutes towards grey.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import cv2
import numpy as np

from mission.api import Defect, Frame
from plugins.default.options import DefaultOptions
from plugins.default.quantiles import medians_along
from plugins.default.recognition import RopeBand
from plugins.default.reduced import block_centres_px, detector_step, reduced

INTERIOR_FRACTION = 0.7
"""Share of the rope's width looked at: the limbs mix in the wall's colour (and JPEG's chroma blur)."""
DARK_FRACTION = 0.15
"""Pixels darker than this fraction of the rope's brightest are too noisy for a hue."""
MAX_TINT = 0.12
"""Largest chroma a torch or steel tint can have; a rope whose least coloured pixels are more coloured
than this is coloured all over (rusty or rouged): it is balanced against the frame's other ropes' grey instead,
else against neutral grey."""
NEUTRAL = np.full(3, 1 / 3, np.float32)
FULL_CHROMA = {"rust": 0.8, "rouge": 0.8}
"""Saturation of a fully developed patch, for the severity."""
MIN_PIXELS = 6
SATURATION_SLACK = 1e-5
"""Margin on the bound of a pixel's saturation (``may_be_coloured``) for the colour conversion's float rounding."""
FRINGE_HUE_DEG = 3.0
"""Where a rope shows a patch of each kind, the smaller one's median hue must lie this far on its side of the
rust/rouge boundary: the ends of a patch (JPEG's chroma blocks, the blend into steel) drift across the
boundary by a few degrees, a real second patch sits near its kind's own hue (rust ~22, rouge ~4)."""


def rope_pixels(frame: Frame, band: RopeBand, step: int = 1) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """The rope's interior as BGR uint8 of its bounding box reduced by ``step`` (``reduced``), a mask of the
    interior, and the box's origin in the image."""
    line, half_px = band.line, INTERIOR_FRACTION * band.width_px / 2
    ends_px = (line.column_at_px(line.first_row), line.column_at_px(line.last_row))
    x0 = int(max(0, math.floor(min(ends_px) - half_px)))
    x1 = int(min(frame.image.shape[1], math.ceil(max(ends_px) + half_px) + 1))
    pixels = reduced(frame.image[line.first_row : line.last_row + 1, x0:x1], step)
    rows_px = line.first_row + block_centres_px(pixels.shape[0], step)
    columns_px = x0 + block_centres_px(pixels.shape[1], step)
    inside = np.abs(columns_px[None, :] - line.column_at_px(rows_px)[:, None]) <= half_px
    return pixels, inside, (x0, line.first_row)


def lit_chroma(pixels: np.ndarray, inside: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Chromaticity (3 x n: each channel over their sum) of the rope's lit interior pixels, and where they are."""
    planes = [pixels[..., channel] for channel in range(3)]  # views of the box, no copy
    value = np.maximum(np.maximum(planes[0], planes[1]), planes[2])  # uint8: compared with the float threshold exactly
    lit = inside & (value >= DARK_FRACTION * max(float(value[inside].max(initial=0)), 1.0))
    bgr = np.array([plane[lit] for plane in planes], np.float32).reshape(3, -1)
    return bgr / np.maximum(bgr[0] + bgr[1] + bgr[2], 1.0), lit


def frame_grey(frame: Frame, bands: tuple[RopeBand, ...]) -> np.ndarray | None:
    """The chromaticity of the least coloured third of all the frame's ropes' lit pixels (one torch and one
    camera light them all), or None where that too is coloured or the frame has one rope."""
    if len(bands) < 2:
        return None
    pooled = np.concatenate([lit_chroma(*rope_pixels(frame, band, detector_step(band.width_px))[:2])[0] for band in bands], axis=1)
    return _grey_reference(pooled) if pooled.shape[1] >= 3 else None


def balanced_chroma(pixels: np.ndarray, inside: np.ndarray, ropes_grey: Callable[[], np.ndarray | None] = lambda: None,
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Chromaticity (3 x n) of the rope's lit interior pixels white-balanced on the rope's grey and scaled so that
    each pixel's greatest channel is 1, and where those pixels are (a mask over ``pixels``; the values in its
    row-major order). A rope coloured all over has no grey of its own: it is balanced on ``ropes_grey()``, the
    frame's ropes' grey (``frame_grey``), else on neutral grey."""
    chroma, lit = lit_chroma(pixels, inside)
    if not lit.any():
        return np.empty((3, 0), np.float32), lit
    reference = _grey_reference(chroma)
    if reference is None:
        reference = ropes_grey()
    balanced = chroma / (NEUTRAL if reference is None else reference)[:, None]
    balanced /= np.maximum(np.maximum(np.maximum(balanced[0], balanced[1]), balanced[2]), 1e-6)
    return balanced, lit


def hue_saturation(balanced: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hue (degrees, red at 0, -180..180) and saturation (0..1) of balanced chromaticities (``balanced_chroma``)."""
    hsv = cv2.cvtColor(np.ascontiguousarray(balanced.T).reshape(-1, 1, 3), cv2.COLOR_BGR2HSV).reshape(-1, 3)
    hue = hsv[:, 0]
    return np.where(hue > 180, hue - 360, hue), hsv[:, 1]


def may_be_coloured(balanced: np.ndarray, saturation_min: float) -> np.ndarray:
    """Which balanced pixels can reach ``saturation_min``: a saturation is at most one less the least channel, the
    greatest being 1 (a hair of slack for the conversion's rounding), so the rest need no hue."""
    return 1 - balanced.min(axis=0, initial=1.0) >= saturation_min - SATURATION_SLACK


def _grey_reference(chroma: np.ndarray) -> np.ndarray | None:
    """Chromaticity (3 x n) of the least coloured third of some lit pixels, or None if that is too coloured."""
    spread = np.maximum(np.maximum(chroma[0], chroma[1]), chroma[2]) - np.minimum(np.minimum(chroma[0], chroma[1]), chroma[2])
    third = (spread.size - 1) // 3
    greyest = np.compress(spread <= np.partition(spread, third)[third], chroma, axis=1)
    reference = medians_along(greyest, axis=1)
    if float(reference.max() - reference.min()) > MAX_TINT / 3:
        return None
    return reference.astype(np.float32)


def colour_defects(frame: Frame, band: RopeBand, options: DefaultOptions,
                   ropes_grey: Callable[[], np.ndarray | None] = lambda: None) -> list[Defect]:
    """A rust and/or a rouge Defect on this rope: box around the coloured pixels, severity from their chroma.

    A kind is reported when its pixels form one patch of at least ``colour_patch_min`` squared interior
    widths: a patch's pixels scatter in hue (noise, JPEG's chroma blur), so a rouge patch has a few pixels
    at rust's hue and the other way round, but scattered; and where a rust and a rouge patch overlap the
    blend takes both kinds' pixels, so classing whole patches by their majority would lose one kind. Where
    a patch of each kind shows, the smaller must be clearly of its kind (``FRINGE_HUE_DEG``). A wide rope is
    looked at reduced (``reduced``), its pixel counts in reduced pixels. ``ropes_grey`` gives the grey of the
    frame's ropes, asked for only when this rope has none of its own (``balanced_chroma``)."""
    step = detector_step(band.width_px)
    pixels, inside, (x0, y0) = rope_pixels(frame, band, step)
    interior = int(np.count_nonzero(inside))
    if interior == 0:
        return []
    balanced, lit = balanced_chroma(pixels, inside, ropes_grey)
    least = max(MIN_PIXELS, options.colour_fraction_min * interior)
    patch_px = max(least, options.colour_patch_min * (INTERIOR_FRACTION * band.width_px / step) ** 2)
    if np.count_nonzero(may_be_coloured(balanced, options.colour_sat_min)) < patch_px:  # too few to make a patch
        return []
    hue, saturation = hue_saturation(balanced)
    coloured = saturation >= options.colour_sat_min
    patches = {}
    for kind, (low, high) in (("rust", options.rust_hue_deg), ("rouge", options.rouge_hue_deg)):
        chosen = coloured & (hue >= low) & (hue < high)
        if np.count_nonzero(chosen) < patch_px:
            continue
        mask = np.zeros(inside.shape, np.uint8)
        mask[lit] = chosen
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((2, 2), np.uint8))
        count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if count < 2:
            continue
        largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        area = int(stats[largest, cv2.CC_STAT_AREA])
        if area < patch_px:
            continue
        kept = mask[lit] > 0
        patch_hue = float(np.median(hue[labels[lit] == largest]))
        patches[kind] = (area, patch_hue, mask, kept)
    if len(patches) == 2:  # the smaller must be clearly of its kind, not the other's fringe
        boundary = options.rust_hue_deg[0]
        smaller = min(patches, key=lambda kind: patches[kind][0])
        margin = patches[smaller][1] - boundary if smaller == "rust" else boundary - patches[smaller][1]
        if margin < FRINGE_HUE_DEG:
            del patches[smaller]
    found = []
    for kind, (_area, _hue, mask, kept) in patches.items():
        bx, by, bw, bh = cv2.boundingRect(mask)
        severity = min(1.0, float(np.median(saturation[kept])) / FULL_CHROMA[kind])
        found.append(Defect(kind=kind, severity=severity, box_px=(x0 + step * bx, y0 + step * by, step * bw, step * bh), evidence_seq=frame.seq))
    return found
