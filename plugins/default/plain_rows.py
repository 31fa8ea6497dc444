"""Plain narrow bands that are ropes by hanging in a row, and the bands and rows that are the wall between ropes.

A whole narrow band too narrow or blurred to show strands may be a rope, a rail, a cable or a conduit; ropes hang
in a row of like bands (``rows.regular_row``). Where ropes stand out of a lit wall the wall between them shows as
bands too: a row of them interleaving a row of ropes, a bright band meeting dark ropes edge to edge as bright as
the open wall, or a row whose gaps carry the strands.
"""

from __future__ import annotations

import math

import numpy as np

from plugins.default.candidates import BRIGHT, DARK, Candidate, extent_px, extent_width_px, overlapping
from plugins.default.proposals import LEVEL_SLOPE, sheared
from plugins.default.rows import GROUP_MIN, regular_row
from plugins.default.textured import WALL_FLOOR, texture_profiles

GROUP_WIDEST_PX = 12.0
"""Plain bands no wider than this, in a row (``rows.regular_row``), are ropes (see ``in_rows``)."""
GROUP_WIDTH_RATIO, GROUP_SLOPE = 1.35, 0.015
"""How alike a row's bands must be: widths within this ratio, leans within this slope."""
WALL_GAP_LEVEL = 0.05
"""How near the open wall's gray level (a fraction of it) a bright band between two dark ones is the wall."""
GAP_EDGE_PX = 1.5
"""How near a band's edges must come to the neighbours either side for it to fill the gap between them."""
OPEN_WALL_MARGIN_PX, OPEN_WALL_MIN_PX = 2.0, 3
"""The open wall beyond a row's ends is looked at from this far past its outermost edges, and counts where it shows
at least this many columns."""
STRANDS_BETWEEN = 4.0
"""A row of bands is the wall between ropes when the texture between its bands is this many times its own and the
open wall's (``_strands_between``): ropes spaced under about three diameters on a lit wall leave slivers of it that
are bright plain bands in a row, the ropes between them dark at the limbs and textured (the 186 rows of ropes the
tuning sweeps, seeds 7301 and 31337, weigh come to at most 1.9; the slivers between six ropes 16 px apart, 14)."""


def in_rows(plain: list[Candidate], ropes: list[Candidate], gray: np.ndarray) -> list[Candidate]:
    """The plain narrow bands (whole, standing out of the wall, but too narrow or blurred to show strands)
    that hang in a row like ropes, with the ropes already found: the same polarity, the same width (within
    ``GROUP_WIDTH_RATIO``), parallel, and spaced regularly (``rows.regular_row``: a band off the row's spacing is
    left out of it). A rail, a cable or a conduit hangs alone, or wider. Where a bright row and a dark one
    interleave, one of them is the wall showing between the other's ropes (``_wall_row``) and is left out, and so
    is a row whose gaps carry the strands (``_strands_between``)."""
    if not plain:  # only plain bands are added: the ropes already found just help to show the row
        return []
    rows = {polarity: _row_of(plain, ropes, polarity) for polarity in (BRIGHT, DARK)}
    wall = _wall_row(rows[BRIGHT], rows[DARK], ropes, gray)
    if wall is not None:
        rows[wall] = []
    rows = {polarity: [] if _strands_between(row, gray) else row for polarity, row in rows.items()}
    return [c for polarity in (BRIGHT, DARK) for c in rows[polarity] if any(c is p for p in plain)]


def wall_gap(bright: Candidate, dark: list[Candidate], gray: np.ndarray) -> bool:
    """Whether a bright band is the wall between two dark bands it meets edge to edge (within ``GAP_EDGE_PX`` or a
    quarter of its width), as bright as the open wall beyond them (within ``WALL_GAP_LEVEL``): dark ropes on a lit
    wall, whose gaps, bright between dark, had passed for ropes."""
    if not bright.whole:
        return False
    left_px, right_px = extent_px(bright)
    slack_px = max(GAP_EDGE_PX, (right_px - left_px) / 4)
    before = [d for d in dark if d.whole and abs(extent_px(d)[1] - left_px) <= slack_px]
    after = [d for d in dark if d.whole and abs(extent_px(d)[0] - right_px) <= slack_px]
    if not before or not after:
        return False
    wall = open_wall_level([bright] + before + after, gray)
    return wall is not None and abs(face_level(bright) - wall) <= WALL_GAP_LEVEL * wall


def _strands_between(row: list[Candidate], gray: np.ndarray) -> bool:
    """Whether a row of bands is the wall showing between ropes whose strands show: the texture of the columns
    between its bands (the most of each gap, ``textured.texture_profiles`` in the view stood upright by the row's
    lean) is ``STRANDS_BETWEEN`` times that of its bands and of the open wall beyond its ends (which the bands,
    being wall, match; ropes on a rough wall have wall as rough between them as beyond, ``open_wall_level``'s
    columns). False where no open wall shows."""
    if len(row) < 2:
        return False
    slope = float(np.median([c.aligned.line.slope for c in row]))
    texture = texture_profiles(gray if abs(slope) < LEVEL_SLOPE else sheared(gray, slope)).mean(axis=0)
    extents = sorted(extent_px(c) for c in row)

    def columns(low_px: float, high_px: float) -> np.ndarray:
        return texture[max(0, int(math.ceil(low_px))):max(0, min(texture.size, int(math.floor(high_px)) + 1))]

    beyond = [texture[low:high] for low, high in _beyond_row_px(extents, texture.size)]
    gaps = [columns(right_px, next_left_px) for (_left, right_px), (next_left_px, _right) in zip(extents, extents[1:])]
    if not beyond or not all(gap.size for gap in gaps):
        return False
    bands = float(np.median([columns(left_px, right_px).mean() for left_px, right_px in extents]))
    between = float(np.median([gap.max() for gap in gaps]))
    return between >= STRANDS_BETWEEN * max(bands, float(np.median(np.concatenate(beyond))), WALL_FLOOR)


def _row_of(plain: list[Candidate], ropes: list[Candidate], polarity: int) -> list[Candidate]:
    """The row of ``polarity`` (``in_rows``) among the plain bands and the narrow ropes already found, left to right."""
    members = sorted([c for c in plain if c.polarity == polarity and not any(overlapping(r, *extent_px(c)) for r in ropes)]
                     + [r for r in ropes if r.polarity == polarity and r.whole and extent_width_px(r) <= GROUP_WIDEST_PX],
                     key=lambda c: extent_px(c)[0])
    if len(members) < GROUP_MIN:
        return []
    widths = [extent_width_px(c) for c in members]
    width = float(np.median(widths))
    slope = float(np.median([c.aligned.line.slope for c in members]))
    alike = [c for c, w in zip(members, widths)
             if max(w, width) / max(min(w, width), 1e-6) <= GROUP_WIDTH_RATIO and abs(c.aligned.line.slope - slope) <= GROUP_SLOPE]
    return [alike[i] for i in regular_row([sum(extent_px(c)) / 2 for c in alike])]


def _wall_row(bright: list[Candidate], dark: list[Candidate], ropes: list[Candidate], gray: np.ndarray) -> int | None:
    """Which of a bright and a dark row that interleave (a band of each between two of the other's) is the wall
    between the other's ropes, or None: the one without a rope found on its own merits (among ``ropes``) when the
    other has one; else the one as bright as the open wall beyond the rows' ends (a dark rope on a lit wall shows
    the wall bright between it and the next); with no open wall in view, the inner row."""
    if len(bright) < 2 or len(dark) < 2:
        return None
    bright_inside = _interleave(bright, dark)
    if not (bright_inside or _interleave(dark, bright)):
        return None
    proven = {polarity for polarity, row in ((BRIGHT, bright), (DARK, dark)) if any(c is r for c in row for r in ropes)}
    if len(proven) == 1:
        return DARK if BRIGHT in proven else BRIGHT
    wall_level = open_wall_level(bright + dark, gray)
    if wall_level is None:
        return BRIGHT if bright_inside else DARK
    levels = {polarity: float(np.median([face_level(c) for c in row])) for polarity, row in ((BRIGHT, bright), (DARK, dark))}
    return min(levels, key=lambda polarity: abs(levels[polarity] - wall_level))


def _interleave(inner: list[Candidate], outer: list[Candidate]) -> bool:
    """Whether every band of the row ``inner`` but at most one fills a gap of its own between neighbours of ``outer``,
    edge to edge (within ``GAP_EDGE_PX`` or a quarter of its width), as the wall between two ropes does."""
    extents = [extent_px(c) for c in outer]
    gaps = [(before_px, after_px) for (_left, before_px), (after_px, _right) in zip(extents, extents[1:])]
    filled = set()
    for c in inner:
        left_px, right_px = extent_px(c)
        slack_px = max(GAP_EDGE_PX, (right_px - left_px) / 4)
        filled |= {i for i, (before_px, after_px) in enumerate(gaps)
                   if abs(left_px - before_px) <= slack_px and abs(after_px - right_px) <= slack_px}
    return len(filled) >= max(len(inner) - 1, GROUP_MIN - 1)


def face_level(c: Candidate) -> float:
    """The mean gray level of a whole candidate's band between its edges."""
    assert c.left is not None and c.right is not None
    profile = c.aligned.pixels.mean(axis=0)
    return float(profile[int(math.ceil(c.left)):int(math.floor(c.right)) + 1].mean())


def open_wall_level(bands: list[Candidate], gray: np.ndarray) -> float | None:
    """The median gray level of the wall beyond the outermost of ``bands``, as wide as their mean spacing on either
    side (on the middle third of the rows, where a leaning row has moved least), or None if neither side shows
    ``OPEN_WALL_MIN_PX`` columns of it."""
    height = gray.shape[0]
    pixels = [gray[height // 3:2 * height // 3, low:high].ravel()
              for low, high in _beyond_row_px(sorted(extent_px(c) for c in bands), gray.shape[1])]
    return float(np.median(np.concatenate(pixels))) if pixels else None


def _beyond_row_px(extents: list[tuple[float, float]], width_px: int) -> list[tuple[int, int]]:
    """The columns (start, stop) of the open wall beyond a row's outermost bands (``extents``, left to right): from
    ``OPEN_WALL_MARGIN_PX`` past each end, as wide as the row's mean spacing, inside the image's ``width_px``, on
    the sides that show ``OPEN_WALL_MIN_PX`` columns of it."""
    spacing_px = (extents[-1][0] - extents[0][0]) / max(len(extents) - 1, 1)
    left_end_px = extents[0][0] - OPEN_WALL_MARGIN_PX
    right_end_px = max(right for _left, right in extents) + OPEN_WALL_MARGIN_PX
    sides = [(max(0, int(left_end_px - spacing_px)), max(0, int(left_end_px))),
             (min(width_px, int(math.ceil(right_end_px))), min(width_px, int(right_end_px + spacing_px)))]
    return [(low, high) for low, high in sides if high - low >= OPEN_WALL_MIN_PX]
