"""Where ropes may be: straight lines of bright bands and of textured bands, found in a level view.

Ropes hang plumb, so a camera's roll leans every rope alike by the same slope (columns per row, ``tan``
of the roll). Strip profiles average each column over a strip of rows, which smears a leaning narrow rope
across several columns; so the view is sheared upright by the lean (the drone's roll, or the lean of the
narrow ropes a first look found, or of the narrow lines it proposed: ``view_slope``, or of the view's long edges:
``edges_lean``), and the lines found in it are leaned back.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass

import cv2
import numpy as np

from mission.api import CameraIntrinsics
from plugins.default.geometry import width_range_px
from plugins.default.options import Settings
from plugins.default.profiles import bright_runs, strip_profiles, wall_tophat
from plugins.default.textured import texture_profiles, textured_runs
from plugins.default.tracks import RopeLine, border_lines_levelled, chain_runs, merge_collinear

JOIN_PX = 3.0
"""How far a run may lie from its chain's prediction in the next strip."""
TEXTURED_MIN_PX = 8
"""Narrowest rope looked for by its texture (narrower ones are found as bright bands only)."""
STEEPEST_SLOPE = 0.35
"""Steepest lean of a rope line, in columns per row (19 degrees: a rolled camera; ropes hang plumb)."""
LEVEL_SLOPE = 0.02
"""A lean below this (a pixel over 50 rows) is not worth shearing the view for."""
LEANING_STRIPS = 5
"""Strips a rope's line must span for its lean to be believed."""
NARROW_PX = 24
"""Widest rope whose line's lean is the view's."""
EDGES_LEAN_MAX = 0.16
"""Steepest lean ``edges_lean`` looks for (9 degrees of roll)."""
EDGES_LEAN_STEPS = (0.04, 0.01)
"""The coarse and the fine step of its search."""
LIT_WALL_LEVEL = 50
"""Median gray level of a view whose wall is lit enough for a rope to be darker than it."""
WALL_PERCENTILE, FACE_PERCENTILE = 10, 95
"""The percentiles of a view's column means taken as its wall's level and a close rope's face level."""
CLOSE_CONTRAST = 1.4
"""The least ratio of a close rope's face level to its wall's: a rope a few cm from the torch, or lit as the wall is,
stands far out of it (1.5 and more on the randomised sets' close ropes); a brighter patch of a smooth backdrop
rises gently (1.1 to 1.3 on crops of the real photographs' backdrops, where without this 55 of 234 had a rope)."""


@dataclass(frozen=True)
class Proposals:
    """The lines where ropes may be: bright bands, narrow dark bands (looked for only in front of a lit wall: a
    rope darker than the wall needs a wall brighter than a rope; a wider one shows its texture, and a wide
    rope's dark strand valleys are no ropes) and textured bands."""

    bright: list[RopeLine]
    dark: list[RopeLine]
    textured: list[RopeLine]


def rope_lines(gray: np.ndarray, darkest: np.ndarray | None, textures: np.ndarray, options: Settings,
               camera: CameraIntrinsics, slope: float) -> Proposals:
    """The lines in ``gray`` (``textures``: its ``texture_profiles``; ``darkest``: the view's darkest channel, where
    the dark bands are looked for, None where none are: see ``lit_wall``), found in the view sheared upright by
    ``slope``."""
    if abs(slope) < LEVEL_SLOPE:
        return _proposals(gray, darkest, textures, options, camera)
    upright = sheared(gray, slope)
    found = _proposals(upright, None if darkest is None else sheared(darkest, slope), texture_profiles(upright), options, camera)
    return Proposals(*([_leaned(line, slope) for line in lines] for lines in (found.bright, found.dark, found.textured)))


def bright_rope_lines(gray: np.ndarray, options: Settings, camera: CameraIntrinsics, slope: float) -> list[RopeLine]:
    """The bright lines of ``rope_lines`` alone (``bright_lines`` in the view sheared upright by ``slope``, leaned
    back), for a caller that knows the ropes are bright bands and needs neither the dark nor the textured ones."""
    if abs(slope) < LEVEL_SLOPE:
        return bright_lines(gray, options, camera)
    return [_leaned(line, slope) for line in bright_lines(sheared(gray, slope), options, camera)]


def lit_wall(gray: np.ndarray) -> bool:
    """Whether the view's wall is lit enough for a rope to be darker than it (``LIT_WALL_LEVEL``)."""
    return float(np.median(gray[::4, ::4])) >= LIT_WALL_LEVEL


def _proposals(gray: np.ndarray, darkest: np.ndarray | None, textures: np.ndarray, options: Settings,
               camera: CameraIntrinsics) -> Proposals:
    dark = [] if darkest is None else [line for line in bright_lines(255 - darkest, options, camera) if line.width_px <= NARROW_PX]
    return Proposals(bright_lines(gray, options, camera), dark, textured_lines(textures, gray.shape[0]))


def view_slope(lines: list[RopeLine]) -> float | None:
    """The lean of the view from the lines of narrow ropes found in it (a wide rope's line follows its strands'
    highlights more than its edges): their median slope, None without any."""
    narrow = [line.slope for line in lines if line.strips >= LEANING_STRIPS and line.width_px <= NARROW_PX]
    return float(statistics.median(narrow)) if narrow else None


def edges_lean(gray: np.ndarray) -> float | None:
    """The lean of the view (columns per row) that stands its long edges upright: the shear, within
    ``EDGES_LEAN_MAX``, whose column means of the horizontal gradient have the most energy (the projection
    profile of document deskewing), at half resolution, searched coarse then fine (``EDGES_LEAN_STEPS``); None
    at the search's end (there a close rope's slanting strands outweigh its edges). Unlike the lines' slopes it
    does not hinge on a first look's lines following one rope each: a row of narrow ropes leaning by more than
    their spacing over the view was proposed as level lines that stepped from rope to rope."""
    small = cv2.resize(gray, (gray.shape[1] // 2, gray.shape[0] // 2), interpolation=cv2.INTER_AREA).astype(np.float32)
    across = np.abs(cv2.Sobel(small, cv2.CV_32F, 1, 0, ksize=3))
    coarse, fine = EDGES_LEAN_STEPS
    slopes = np.arange(-EDGES_LEAN_MAX, EDGES_LEAN_MAX + coarse / 2, coarse)
    best = float(slopes[int(np.argmax([_upright_energy(across, slope) for slope in slopes]))])
    if abs(best) >= EDGES_LEAN_MAX - coarse / 2:
        return None
    slopes = np.arange(best - coarse, best + coarse + fine / 2, fine)
    energies = [_upright_energy(across, slope) for slope in slopes]
    peak = int(np.argmax(energies))
    if peak in (0, len(energies) - 1):
        return float(slopes[peak])
    before, at, after = energies[peak - 1:peak + 2]
    curvature = before - 2 * at + after
    return float(slopes[peak] + (0.5 * (before - after) / curvature * fine if curvature < 0 else 0.0))


def _upright_energy(across: np.ndarray, slope: float) -> float:
    """The energy of the column means of ``across`` (a gradient image) sheared upright by ``slope``, its top and
    bottom eighths left out (where the shear replicates the border the most)."""
    height = across.shape[0]
    profile = sheared(across, slope)[height // 8:height - height // 8].mean(axis=0)
    return float(profile @ profile)


def sheared(gray: np.ndarray, slope: float) -> np.ndarray:
    """``gray`` with each row shifted so that a line leaning by ``slope`` through the middle row stands upright."""
    middle = float(gray.shape[0] // 2)
    shear = np.float32([[1.0, slope, -slope * middle], [0.0, 1.0, 0.0]])
    return cv2.warpAffine(gray, shear, (gray.shape[1], gray.shape[0]), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_REPLICATE)


def _leaned(line: RopeLine, slope: float) -> RopeLine:
    """A line of the upright view back in the leaning one (the shear keeps the middle row)."""
    return RopeLine(line.centre_px, line.slope + slope, line.middle_row_px, line.first_row, line.last_row, line.width_px, line.strips)


def _level_lines(gray: np.ndarray, textures: np.ndarray, options: Settings, camera: CameraIntrinsics) -> tuple[list[RopeLine], list[RopeLine]]:
    return bright_lines(gray, options, camera), textured_lines(textures, gray.shape[0])


def bright_lines(gray: np.ndarray, options: Settings, camera: CameraIntrinsics) -> list[RopeLine]:
    """Straight bright bands no wider than a rope can be, seen in at least ``min_strips`` strips (dark bands in
    the inverted view)."""
    height_px = gray.shape[0]
    widest_px = width_range_px(options, camera)[1]
    runs = bright_runs(wall_tophat(strip_profiles(gray, options.strips), int(math.ceil(widest_px)) + 2), options.band_contrast_min)
    keep = (runs.width_px >= 1.5) & (runs.width_px <= widest_px)
    runs = runs.subset(keep)
    strip_rows = height_px / options.strips
    lines = [line for line in merge_collinear(runs, chain_runs(runs, JOIN_PX), strip_rows, height_px)
             if line.strips >= options.min_strips and abs(line.slope) <= STEEPEST_SLOPE]
    return border_lines_levelled(lines, camera.width_px, JOIN_PX)


def close_rope_line(gray: np.ndarray, options: Settings, camera: CameraIntrinsics, slope: float) -> RopeLine | None:
    """The widest bright band of the view (sheared upright by ``slope``), if it is wider than any band ``bright_lines``
    looks for: a rope a few cm from the camera, filling much of the view and perhaps cut by its border. Its columns
    are those whose mean (rows of the middle three quarters) is above half-way from the wall's level to the face's
    (``WALL_PERCENTILE``, ``FACE_PERCENTILE``), the face at least ``CLOSE_CONTRAST`` times the wall; the line spans
    the whole view."""
    upright = gray if abs(slope) < LEVEL_SLOPE else sheared(gray, slope)
    height_px = upright.shape[0]
    means = cv2.blur(upright[height_px // 8:height_px - height_px // 8].mean(axis=0, dtype=np.float32)[None, :], (3, 1))[0]
    wall, face = np.percentile(means, (WALL_PERCENTILE, FACE_PERCENTILE))
    if face - wall < options.band_contrast_min or face < CLOSE_CONTRAST * wall:
        return None
    above = np.concatenate(([0], (means >= (wall + face) / 2).astype(np.int8), [0]))
    starts, ends = np.flatnonzero(np.diff(above) == 1), np.flatnonzero(np.diff(above) == -1)
    widest = int(np.argmax(ends - starts))
    start_px, end_px = int(starts[widest]), int(ends[widest])
    if end_px - start_px <= width_range_px(options, camera)[1]:
        return None
    return RopeLine((start_px + end_px - 1) / 2, slope, float(height_px // 2), 0, height_px - 1, float(end_px - start_px),
                    options.strips)


def textured_lines(textures: np.ndarray, height_px: int) -> list[RopeLine]:
    """Straight runs of textured columns, at least ``TEXTURED_MIN_PX`` wide, seen in at least two strips."""
    runs = textured_runs(textures, TEXTURED_MIN_PX)
    strip_rows = height_px / textures.shape[0]
    lines = merge_collinear(runs, chain_runs(runs, JOIN_PX), strip_rows, height_px)
    return [line for line in lines if line.strips >= 2 and abs(line.slope) <= STEEPEST_SLOPE]
