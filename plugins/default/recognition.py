"""Rope recognition: bright bands in strip profiles, joined into straight lines, kept only if they look
like a rope: they carry the strand texture, or (when motion blur or a clipped camera hides it) they
are round (limb-darkened), clipped with the wall dark beside them, or glaring (far brighter than any rail
or cable can be), where rails and cables are flat and dull, or (close up, the strand period too long to time)
their face's texture slants as laid strands do; sub-pixel edges on the middle row.

A frame without such a band has no rope: a black frame and a bare wall give no band, a guide rail or a
travelling cable gives a band without strands, flat across, and wider than a rope when it is clipped.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, replace

import cv2
import numpy as np

from mission.api import CameraIntrinsics, Frame, RopeDetection, position_class
from plugins.default.aligned import AlignedRope, align_rope
from plugins.default.candidates import BRIGHT, DARK, TEXTURE_EDGED, Candidate, extent_px, extent_width_px, overlapping
from plugins.default.edges import SHARP_RAMP_PX, Edge, left_edge_of, right_edge_of
from plugins.default.geometry import (FRONT_DEPTH_RADII, axis_column_px, bearing_rad, completed_edges_px,
                                      distance_from_period_m)
from plugins.default.options import Settings
from plugins.default.plain_rows import GROUP_WIDEST_PX, in_rows, open_wall_level, wall_gap
from plugins.default.profiles import darkest_channel_u8
from plugins.default.proposals import LEVEL_SLOPE, Proposals, close_rope_line, edges_lean, lit_wall, rope_lines, view_slope
from plugins.default.rows import regular_row
from plugins.default.strands import PROMINENCE, StrandTexture, is_helical, strand_texture
from plugins.default.textured import (MIN_WALL_PX, WALL_FLOOR, crop_texture, texture_along_px, texture_edges_px, texture_profiles,
                                      wall_texture)
from plugins.default.tracks import RopeLine

CLIPPED_LEVEL = 230
"""A channel this bright is at the camera's ceiling (clipped steel reads 255 in red, clipped rust 235)."""
CLIPPED_FRACTION = 0.5
DARK_BESIDE = 0.5
"""A clipped band needs the wall beside it darker than this fraction of its peak (see ``dark_beside``)."""
STANDING_OUT = 3.0
"""A textureless round band must be this many times brighter than the wall beside it."""
FLAT_MODULATION = 0.04
"""Median row-to-row deviation, relative to the local level, below which a band shows no texture."""
GLARING = 8.0
"""A textureless band this many times brighter than the wall either side, and at least ``GLARING_LEVEL``, is a
rope close to the torch (its strands washed out, or smeared by motion blur along it)."""
GLARING_LEVEL = 150
"""Gray level a glaring band reaches: a rope's bright steel (albedo 0.8) near the torch does; a rail (0.45) or a
travelling cable (black) hanging in front of a far wall can stand out as far from it, but stays dull."""
WALL_MARGIN_PX = 4
"""Columns of wall kept either side of a rope when it is straightened."""
WIDE_MARGIN = 0.3
"""Columns of wall looked at either side of a dark band whose edge the first crop missed, in its line's widths."""
LAID_MIN_PX, LAID_COHERENCE, LAID_ANGLES_DEG = 30.0, 0.6, (20.0, 80.0)
"""A band this wide whose face's texture is this coherent, slanting this far off the axis, is a rope laid of
strands (``laid_strands``)."""
FACE_FRACTION = 0.85
"""Columns whose strands are timed: those within this fraction of the radius from the axis."""
TEXTURELESS_SCORE = 0.5
"""Score of a rope recognised without its strands (clipped or blurred): a textured one scores its SNR / 100."""
GUESSED_WIDTH = 1.5
"""Width of a lone border-cut rope without strands, in widths of the part in view (see ``_guessed_band``)."""
TEXTURED_MARGIN = 0.3
"""Columns of wall kept either side of a rope found by its texture, in its widths (its run's width is rough)."""
GAP_WALL = (1.5, 1.5)
"""(wall multiple, levels above the wall): a column this smooth inside a textured band may be wall between two ropes."""
GAP_FRACTION = 0.1
"""A run of such columns this long, in widths of the band (or 2 px), is: a wide rope's dark valleys are shorter."""
TEXTURED, RICHLY_TEXTURED = (3.0, 5.0), (5.0, 10.0)
"""(times, levels) a band found by its texture must be above the wall's: with a strand period, and without."""
ADJACENT_PX, ADJACENT_FRACTION = 3.0, 0.05
"""A bright band this close to a textured band's edge (px, or fraction of its width) is on that rope: the limb's
highlight may lie outside the texture's edge."""
BESIDE_PX = 3.0
"""Columns out of a bright band's edge (beyond its ramp) where the wall beside it is looked at."""
SEEN_FRACTION = 0.5
"""A textured line on which a bright band of this fraction of its width lies is not looked at again."""
SAME_ROPE_FRACTION = 0.8
"""A bright band at least this fraction of the width of a textured band it lies in is that rope (seen brighter);
a narrower one with the rope's texture either side is its highlight (a greased or shiny rope's dark limbs are
textured, the wall between two ropes is smooth)."""
STRANDS_CLEARER = 4.0
"""How many times more clearly a dark band must show strands than the bright band it overlaps to be the rope."""
CROWN_SLACK = 1.5
"""How many times the longest strand period a band's width allows a stronger fundamental of the period found is
looked for (``strands.strand_texture``): a band that caught only a round rope's crown is narrower than its
strands say, and the period its width allows is their second harmonic."""
DUPLICATE_OVERLAP, DUPLICATE_WIDTH_RATIO = 0.5, 1.5
"""Two bands that share this fraction of the narrower one's width, their widths within this ratio, are one rope
found twice (a wide rope's line followed both its highlight and its edges, or a bright and a textured line):
ropes never overlap in the image, whatever the camera."""
FRAGMENT_FRACTION = 0.1
"""A bright band narrower than this fraction of a textured band it lies in is a highlight on that rope's strands
(ropes side by side are each a sixth of their group's width or more), unless they hang in a row (``_row_of_ropes``)."""
ROW_GAP_WALL = (2.0, 10.0)
"""(ratio, levels): the gaps between the ropes of a row are wall, at most this many times the open wall's level beyond
the row or this many levels above it (a torch lights the wall between the ropes more than beyond: 1.5 times in the
standard sweep), where a close rope's face between its crests is 10 to 20 times its wall."""
STRANDS_FIT = 1.25
"""How far a rope's width may be from the width its strands' distance gives it (ropes of the randomised sets: 0.83
to 1.30 of it; a close rope's crests found as bands: 1.35 to 2.85)."""


@dataclass(frozen=True)
class RopeBand:
    """One recognised rope: its axis, edges on the middle row (image px), strand texture (``period_px`` None when
    the strands do not show) and straightened gray."""

    line: RopeLine
    left_px: float
    right_px: float
    center_px: float
    texture: StrandTexture
    aligned: AlignedRope
    face_columns: np.ndarray
    """Crop columns whose strands were timed (matching ``texture.column_frequency``)."""
    edge_ramp_px: int = 1
    """The wider of its edges' ramps in view (see ``edges.Edge``): motion blur across the rope spreads them."""
    guessed: bool = False
    """Whether a side cut off by the border was guessed (no strands, no neighbours): its width is no measure."""
    polarity: int = 1
    """``BRIGHT``, ``DARK`` or ``TEXTURE_EDGED``: how its edges are found (the diameter finds them alike)."""

    @property
    def width_px(self) -> float:
        return self.right_px - self.left_px


def find_rope_bands(frame: Frame, gray: np.ndarray, options: Settings, slope: float | None = None) -> list[RopeBand]:
    """Every rope in ``frame`` (``gray``: its gray levels), left to right: bright bands, dark bands (in the view's
    darkest channel: ``profiles.darkest_channel_u8``), and textured bands of any brightness where no bright one
    was found. ``slope`` is the view's lean if known (columns per row:
    ``tan`` of the camera's roll), else it is found: from the narrow ropes a level look finds; where it finds
    none (a rolled view smears narrow ropes past verifying), from the view's long edges (``edges_lean``) and from
    the lines it proposed (on a lit wall or clutter these follow the wall's marks as much as the ropes), and where
    it finds only level ones, from the edges (level lines may step from rope to rope of a leaning row): each look in
    the view sheared so is weighed against the level one by ``_surer_look``. A view with none of these may be
    filled by one rope a few cm away (``_close_rope``)."""
    camera = frame.intrinsics
    told_slope = slope
    textures = texture_profiles(gray)
    darkest = darkest_channel_u8(frame.image) if lit_wall(gray) else None  # no rope is darker than a dark wall
    if slope is None:
        level = rope_lines(gray, darkest, textures, options, camera, 0.0)
        candidates = _candidates(frame.image, gray, darkest, textures, options, camera, level)
        found = view_slope([c.aligned.line for c in candidates])
        if found is not None and abs(found) >= LEVEL_SLOPE:  # the narrow ropes found say the lean
            candidates = _candidates(frame.image, gray, darkest, textures, options, camera,
                                     rope_lines(gray, darkest, textures, options, camera, found))
        else:  # level ropes (their lines may have stepped from rope to rope), or none: ask the edges, and the lines
            lines_slope = None if found is not None else view_slope(level.bright + level.dark + level.textured)
            candidates = _surer_look(frame.image, gray, darkest, textures, options, camera, candidates,
                                     [edges_lean(gray), lines_slope])
    else:
        lines = rope_lines(gray, darkest, textures, options, camera, slope)
        candidates = _candidates(frame.image, gray, darkest, textures, options, camera, lines)
    bands = _bands_of(candidates, options, camera)
    return bands or _bands_of(_close_rope(gray, options, camera, told_slope), options, camera)


def _surer_look(image: np.ndarray, gray: np.ndarray, darkest: np.ndarray | None, textures: np.ndarray, options: Settings,
                camera: CameraIntrinsics, level: list[Candidate], slopes: list[float | None]) -> list[Candidate]:
    """The ropes of the look, among the level one (``level``, which found no narrow rope) and those in the view
    sheared by each of ``slopes`` that is not level (the view's long edges', the proposed lines'), that is surest:
    a sheared look replaces the level one if this found nothing, or if its narrow ropes lean as it was sheared and
    it finds no fewer; of two such, the one whose ropes lean as sheared, then the one with more, then the first."""
    best, best_key = level, None
    tried: list[float] = []
    for slope in slopes:
        if slope is None or abs(slope) < LEVEL_SLOPE or any(abs(slope - other) < LEVEL_SLOPE for other in tried):
            continue
        tried.append(slope)
        leaned = _candidates(image, gray, darkest, textures, options, camera, rope_lines(gray, darkest, textures, options, camera, slope))
        consistent = _leans_as(leaned, slope)
        if level and not (consistent and len(leaned) >= len(level)):
            continue
        key = (consistent, len(leaned))
        if best_key is None or key > best_key:
            best, best_key = leaned, key
    return best


def _leans_as(candidates: list[Candidate], slope: float) -> bool:
    """Whether the narrow ropes among ``candidates`` lean by ``slope`` (within ``LEVEL_SLOPE``)."""
    found = view_slope([c.aligned.line for c in candidates])
    return found is not None and abs(found - slope) < LEVEL_SLOPE


def bands_on_lines(frame: Frame, gray: np.ndarray, lines: list[RopeLine], options: Settings) -> list[RopeBand]:
    """The bright ropes along ``lines`` (the proposals the caller picked: those on the ropes a flight recorded
    in the frame), left to right, verified as ``find_rope_bands`` verifies the lines it proposes: the same
    crops, edges, strand timing and tests (strands, round, clipped, glaring, or a row of plain narrow bands),
    without verifying every other proposal. A line with no rope along it gives no band."""
    plain: list[Candidate] = []
    banded = _verified(frame.image, gray, lines, options, frame.intrinsics, BRIGHT, plain)
    return _bands_of(banded + in_rows(plain, banded, gray), options, frame.intrinsics)


def _bands_of(candidates: list[Candidate], options: Settings, camera: CameraIntrinsics) -> list[RopeBand]:
    """The ropes of a frame's candidates in image columns, each once, left to right: a side cut off by the
    border completed from the ropes' radius and forward depth (``_rope_band``)."""
    radius_m = _rope_radius_m(candidates, options, camera)
    depth_m = _forward_depth_m(candidates, options, camera)
    bands = [band for c in candidates for band in [_rope_band(c, radius_m, depth_m, options, camera)] if band is not None]
    return sorted(_distinct(bands), key=lambda band: band.center_px)


def _distinct(bands: list[RopeBand]) -> list[RopeBand]:
    """The bands with each rope once: of two that are one rope found twice (``DUPLICATE_OVERLAP``), the wider."""
    kept: list[RopeBand] = []
    for band in sorted(bands, key=lambda b: b.width_px, reverse=True):
        if not any(_duplicates(band, other) for other in kept):
            kept.append(band)
    return kept


def _duplicates(a: RopeBand, b: RopeBand) -> bool:
    narrow, wide = sorted((max(a.width_px, 1e-6), max(b.width_px, 1e-6)))
    shared_px = min(a.right_px, b.right_px) - max(a.left_px, b.left_px)
    return shared_px >= DUPLICATE_OVERLAP * narrow and wide <= DUPLICATE_WIDTH_RATIO * narrow


def _candidates(image: np.ndarray, gray: np.ndarray, darkest: np.ndarray | None, textures: np.ndarray, options: Settings,
                camera: CameraIntrinsics, lines: Proposals) -> list[Candidate]:
    """The bands along the proposed ``lines`` that look like ropes, one per rope (the dark ones in ``darkest``)."""
    plain: list[Candidate] = []
    bright = _verified(image, gray, lines.bright, options, camera, BRIGHT, plain)
    dark = [] if darkest is None else _verified(image, darkest, lines.dark, options, camera, DARK, plain)
    bright = [b for b in bright if not wall_gap(b, [c for c in plain + dark if c.polarity == DARK], gray)]
    dark = [c for c in dark if all(_plainer(b, c) for b in bright if overlapping(b, *extent_px(c)))]
    banded = [b for b in bright if not any(overlapping(b, *extent_px(c)) for c in dark)] + dark
    banded += in_rows(plain, banded, gray)
    textured = [c for line in lines.textured if not _seen_bright(line, banded)
                for c in [_textured_candidate(gray, line, options, camera)] if c is not None]
    return _one_per_rope(banded, textured, textures, gray, options, camera)


def _verified(image: np.ndarray, gray: np.ndarray, lines: list[RopeLine], options: Settings, camera: CameraIntrinsics,
              polarity: int, plain: list[Candidate]) -> list[Candidate]:
    """The bands along ``lines`` that look like ropes of ``polarity`` (``_candidate``, which adds the plain narrow
    ones to ``plain``), in the order of ``lines``."""
    return [c for line in lines for c in [_candidate(image, gray, line, options, camera, polarity, plain)] if c is not None]


def _candidate(image: np.ndarray, gray: np.ndarray, line: RopeLine, options: Settings, camera: CameraIntrinsics,
               polarity: int, plain: list[Candidate]) -> Candidate | None:
    """The band along ``line`` (in ``gray``: the brightest channel), brighter than the wall (``BRIGHT``) or
    darker (``DARK``), if it looks like a rope: strands, or (bright only) round, clipped or glaring. A whole
    narrow band that is none of these is added to ``plain`` (a row of them may be ropes: ``in_rows``)."""
    for margin_px in (WALL_MARGIN_PX, max(WALL_MARGIN_PX, WIDE_MARGIN * line.width_px)):
        aligned = align_rope(gray, line, int(math.ceil(line.width_px / 2 + margin_px)), line.first_row, line.last_row)
        profile = aligned.pixels.mean(axis=0) if polarity == BRIGHT else 255.0 - aligned.pixels.mean(axis=0)
        origin_px = aligned.image_column_px(0.0, line.middle_row_px)
        left_found, right_found = edges_in_view(profile, origin_px, camera.width_px)
        if polarity == BRIGHT or not _edge_missing_in_view(left_found, right_found, origin_px, profile.size, camera):
            break
    else:
        return None  # a dark band with a side that has no edge inside the view: a close rope's strand valley
    if left_found is None and right_found is None:
        return None
    left = None if left_found is None else left_found.px
    right = None if right_found is None else right_found.px
    if (left is None or right is None) and _edge_past_axis(left, right, aligned.half_px):
        return None  # the one edge found is another band's: this line has no band of its own to complete
    columns = face_columns(aligned, line.width_px, origin_px, camera.width_px)
    face = aligned.pixels[:, columns]
    ramp_px = max(edge.ramp_px for edge in (left_found, right_found) if edge is not None)
    texture = strand_texture(face, _period_range_px(aligned, left, right, options, camera, ramp_px), CROWN_SLACK)
    clipped = (texture.modulation <= FLAT_MODULATION and clipped_fraction(image, line, columns.size) >= CLIPPED_FRACTION
               and dark_beside(profile, left, right))
    textured = strands_show(texture, line.width_px if left is None or right is None else right - left, options) and not clipped
    whole = left is not None and right is not None
    if not textured and whole and right - left <= GROUP_WIDEST_PX:
        plain.append(Candidate(aligned, left, right, replace(texture, period_px=None), False, columns, ramp_px, polarity))
    if polarity == DARK:  # a dark band without strands may be a cable, or the wall between two bright ropes
        return Candidate(aligned, left, right, texture, False, columns, ramp_px, DARK) if textured else None
    round_ = (not (textured or clipped) and whole
              and limb_darkening(profile, left, right) >= options.roundness_min and stands_out(profile))
    glaring = (not (textured or clipped or round_) and whole and profile.max() >= GLARING_LEVEL
               and stands_out(profile, GLARING))
    laid = (not (textured or clipped or round_ or glaring) and whole and right - left >= LAID_MIN_PX
            and stands_out(profile) and laid_strands(face))
    if not (textured or clipped or round_ or glaring or laid):
        return None
    if plain and plain[-1].aligned is aligned:  # a rope on its own merits after all
        plain.pop()
    if not textured:  # what little texture shows is no measure of the pitch
        texture = replace(texture, period_px=None)
    return Candidate(aligned, left, right, texture, clipped, columns, ramp_px, BRIGHT)


def _close_rope(gray: np.ndarray, options: Settings, camera: CameraIntrinsics, slope: float | None) -> list[Candidate]:
    """The rope a few cm from the camera that fills much of a view in which no rope was found, if there is one
    (``slope``: the view's lean if told, else None): the view's widest bright band, wider than the bands looked for
    (``proposals.close_rope_line``), whose face shows laid strands (``laid_strands``; its strand period is longer
    than the view can time). Neither the wall beside it nor a side cut off by the border is asked about: a torch
    this close lights the wall too, and the band is wider than any rail."""
    if slope is None:  # the lean is the view's long edges' (a close rope's lines follow its slanting crests), sought
        line = close_rope_line(gray, options, camera, 0.0)  # only where the level view has a band this wide
        lean = None if line is None else edges_lean(gray)
        if lean:  # a lean under LEVEL_SLOPE leaves the view as it is: the same band, leaning
            line = close_rope_line(gray, options, camera, lean) if abs(lean) >= LEVEL_SLOPE else replace(line, slope=lean)
    else:
        line = close_rope_line(gray, options, camera, slope)
    if line is None:
        return []
    aligned = align_rope(gray, line, int(math.ceil(line.width_px / 2 + WALL_MARGIN_PX)), line.first_row, line.last_row)
    profile = aligned.pixels.mean(axis=0)
    origin_px = aligned.image_column_px(0.0, line.middle_row_px)
    left_found, right_found = edges_in_view(profile, origin_px, camera.width_px)
    if left_found is None and right_found is None:
        return []
    columns = face_columns(aligned, line.width_px, origin_px, camera.width_px)
    face = aligned.pixels[:, columns]
    if not laid_strands(face):
        return []
    left = None if left_found is None else left_found.px
    right = None if right_found is None else right_found.px
    ramp_px = max(edge.ramp_px for edge in (left_found, right_found) if edge is not None)
    texture = strand_texture(face, _period_range_px(aligned, left, right, options, camera, ramp_px), CROWN_SLACK)
    return [Candidate(aligned, left, right, replace(texture, period_px=None), False, columns, ramp_px, BRIGHT)]


def laid_strands(face: np.ndarray) -> bool:
    """Whether a band's face shows strands laid at a slant, coherently (the structure tensor of its texture, each
    column's mean taken out: coherence at least ``LAID_COHERENCE``, stripes ``LAID_ANGLES_DEG`` off the axis): a
    close rope whose strand period is longer than the view can time; a rail's or a cable's face has no slanting
    stripes, and a wall's edges and beams run along or across the view."""
    texture = cv2.GaussianBlur(face.astype(np.float32) - face.mean(axis=0, keepdims=True), (0, 0), 1.0)
    gx, gy = cv2.Sobel(texture, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(texture, cv2.CV_32F, 0, 1, ksize=3)
    xx, yy, xy = float((gx * gx).sum()), float((gy * gy).sum()), float((gx * gy).sum())
    coherence = math.hypot(xx - yy, 2 * xy) / max(xx + yy, 1e-9)
    stripe_deg = 90.0 - abs(0.5 * math.degrees(math.atan2(2 * xy, xx - yy)))  # the stripes' angle off the axis
    low, high = LAID_ANGLES_DEG
    return coherence >= LAID_COHERENCE and low <= stripe_deg <= high


def strands_show(texture: StrandTexture, width_px: float, options: Settings) -> bool:
    """Whether the texture of a band ``width_px`` wide is a measure of its strand pitch: a strong period, and
    either enough modulation (JPEG's blocks give a weak period of their own) or crests that advance across
    the columns as helical strands' do (``is_helical``)."""
    if texture.period_px is None or texture.snr < options.texture_snr_min:
        return False
    helical = is_helical(texture, width_px, options.told_strands)
    return helical or (texture.prominence >= PROMINENCE and texture.modulation >= options.texture_modulation_min)


def edges_in_view(profile: np.ndarray, origin_px: float, width_px: int) -> tuple[Edge | None, Edge | None]:
    """The band's edges in crop columns (column 0 at image column ``origin_px``), found on the part of the
    profile inside the image; None for a side cut off by the border: where the crop runs past the border,
    the side's wall must be in view, darker than half-way from the profile's darkest level to its peak."""
    values = profile.tolist()
    size = len(values)
    first = max(0, math.ceil(0.5 - origin_px))
    last = min(size - 1, math.floor(width_px - 1.5 - origin_px))
    seen = values[first : last + 1]
    if len(seen) < 3:
        return None, None
    half_level = (min(values) + max(values)) / 2
    left = None if first > 0 and seen[0] >= half_level else left_edge_of(seen)
    right = None if last < size - 1 and seen[-1] >= half_level else right_edge_of(seen)
    return (None if left is None else Edge(first + left.px, left.ramp_px)), (None if right is None else Edge(first + right.px, right.ramp_px))


def band_edges_in_view(pixels: np.ndarray, polarity: int, origin_px: float, width_px: int) -> tuple[Edge | None, Edge | None]:
    """The edges of a straightened band (rows x columns) found as its ``polarity`` says: where its row-mean
    rises out of the wall (``BRIGHT``), sinks below it (``DARK``), or where its texture starts."""
    if polarity == TEXTURE_EDGED:
        return texture_edges_in_view(crop_texture(pixels), origin_px, width_px)
    profile = cv2.reduce(pixels, 0, cv2.REDUCE_AVG)[0]
    return edges_in_view(profile if polarity == BRIGHT else 255.0 - profile, origin_px, width_px)


def texture_edges_in_view(texture: np.ndarray, origin_px: float, width_px: int) -> tuple[Edge | None, Edge | None]:
    """``edges_in_view`` of a band found by its texture (any brightness): where the texture rises out of the wall's."""
    first = max(0, math.ceil(0.5 - origin_px))
    last = min(texture.size - 1, math.floor(width_px - 1.5 - origin_px))
    left, right = texture_edges_px(texture, first, last)
    return tuple(None if px is None else Edge(px, SHARP_RAMP_PX) for px in (left, right))


def _edge_past_axis(left_px: float | None, right_px: float | None, axis_px: float) -> bool:
    """Whether a band's left edge lies right of its line's axis, or its right edge left of it (crop columns)."""
    return (left_px is not None and left_px >= axis_px) or (right_px is not None and right_px <= axis_px)


def _edge_missing_in_view(left: Edge | None, right: Edge | None, origin_px: float, size: int, camera: CameraIntrinsics) -> bool:
    """Whether a side of a band has no edge although its crop ends inside the image: only the border may cut a
    rope off (a close rope's dark strand valley, its crop within the rope's bright face, has no wall to sink from)."""
    seen = _in_view(origin_px, size, camera.width_px)
    return (left is None and seen.start == 0) or (right is None and seen.stop == size)


def _in_view(origin_px: float, size: int, width_px: int) -> slice:
    """The columns of a straightened crop (column 0 at image column ``origin_px``) that lie inside the image."""
    return slice(max(0, math.ceil(0.5 - origin_px)), min(size, math.floor(width_px - 0.5 - origin_px)))


def _bright_band(profile: np.ndarray) -> bool:
    """Whether a band is brighter than the wall on both sides by ``STANDING_OUT``: its brightness edges are then
    its silhouette (placed by area); a rope no brighter than the wall is placed by its texture."""
    quarter = profile.size // 4
    face = float(np.median(profile[quarter : profile.size - quarter]))
    return face >= STANDING_OUT * max(float(profile[:2].mean()), float(profile[-2:].mean()), 1.0)


def _texture_fills(texture: np.ndarray, left: float | None, right: float | None, seen: slice) -> bool:
    """Whether the texture stays above the wall's all across the band: two ropes side by side, found as one
    textured run, have the smooth wall between them; a wide rope's dark strand valleys may be as smooth, but
    only over a few columns (``GAP_FRACTION`` of its width)."""
    low = 0 if left is None else int(math.ceil(left)) + 1
    high = texture.size - 1 if right is None else int(math.floor(right)) - 1
    inside = texture[low : high + 1]
    if inside.size < 3:
        return False
    wall = _wall_beside(texture, left, right, seen)
    smooth = np.concatenate([[0], (inside <= max(GAP_WALL[0] * wall, GAP_WALL[1] + wall)).view(np.int8), [0]])
    steps = np.diff(smooth)
    longest = int((np.flatnonzero(steps == -1) - np.flatnonzero(steps == 1)).max(initial=0))
    return longest < max(2, GAP_FRACTION * inside.size)


def _wall_beside(texture: np.ndarray, left: float | None, right: float | None, seen: slice) -> float:
    """The texture of the wall beside a band: the smoother of the margins' medians on the sides in view (only
    the columns in view, ``seen``, count, and not those next to the edge; the other side may see the next
    rope, or something caught on this one)."""
    walls = []
    if left is not None and int(left) - 1 - seen.start >= MIN_WALL_PX:
        walls.append(float(np.median(texture[seen.start : int(left) - 1])))
    if right is not None and seen.stop - int(math.ceil(right)) - 2 >= MIN_WALL_PX:
        walls.append(float(np.median(texture[int(math.ceil(right)) + 2 : seen.stop])))
    return max(min(walls, default=WALL_FLOOR), WALL_FLOOR)


def _textured_above_wall(texture: np.ndarray, left: float | None, right: float | None, seen: slice,
                         above: tuple[float, float]) -> bool:
    """Whether a band is more textured than the wall beside it by ``above`` = (times, levels): wires and
    strands, where a rail's or a cable's face shows only the sensor's noise and a lens flare a soft glow."""
    low = 0 if left is None else int(math.ceil(left))
    high = texture.size - 1 if right is None else int(math.floor(right))
    face = float(np.median(texture[low : high + 1]))
    wall = _wall_beside(texture, left, right, seen)
    return face >= max(above[0] * wall, wall + above[1])


def _plainer(bright: Candidate, dark: Candidate) -> bool:
    """Whether a bright band a dark one overlaps shows its strands ``STRANDS_CLEARER`` times less clearly (the peak
    over the spectrum's floor): a crown's glint along a rope darker than the wall, the dark band the rope."""
    return dark.whole and dark.texture.snr >= STRANDS_CLEARER * max(bright.texture.snr, 1e-6)


def _seen_bright(line: RopeLine, bright: list[Candidate]) -> bool:
    """Whether a textured line is a rope (or ropes) already found bright: a bright band of at least
    ``SEEN_FRACTION`` of its width lies on it (a textured run is a little wider than its rope)."""
    half_px = line.width_px / 2
    return any(overlapping(b, line.centre_px - half_px, line.centre_px + half_px) and extent_width_px(b) >= SEEN_FRACTION * line.width_px
               for b in bright)


def _one_per_rope(bright: list[Candidate], textured: list[Candidate], textures: np.ndarray, gray: np.ndarray,
                  options: Settings, camera: CameraIntrinsics) -> list[Candidate]:
    """The candidates with each rope once. A bright band in (or just beside) a textured band is a highlight on
    that rope's strands if it is far narrower (``FRAGMENT_FRACTION``) or has the rope's texture, not a smooth
    wall, on both sides, unless the bright bands there hang in a row (``_row_of_ropes``); any other bright band
    there is a rope of its own, and the textured band (the ropes of a group seen together, or the same rope)
    gives way to it."""
    height_px = gray.shape[0]
    wall = float(np.mean([wall_texture(profile) for profile in textures]))
    kept_textured, fragments = [], set()
    for t in textured:
        t_left, t_right = extent_px(t)
        reach_px = max(ADJACENT_PX, ADJACENT_FRACTION * (t_right - t_left))
        near = [i for i, b in enumerate(bright) if overlapping(b, t_left - reach_px, t_right + reach_px)]
        limbs = [i for i in near if _straddles(bright[i], t_left, t_right, t_right - t_left)]
        inner = [bright[i] for i in near if i not in limbs]
        if (any(not _highlight_of(b, t_right - t_left, textures, height_px, wall) for b in inner)
                or _row_of_ropes(inner, gray, options, camera)):
            continue
        kept_textured.append(_widened(t, [bright[i] for i in limbs]))
        fragments.update(near)
    return [b for i, b in enumerate(bright) if i not in fragments] + kept_textured


def _row_of_ropes(bands: list[Candidate], gray: np.ndarray, options: Settings, camera: CameraIntrinsics) -> bool:
    """Whether bright bands whose strands range them where their widths say (``_strands_fit_width``) hang in a regular
    row (``rows.regular_row``) with wall between them, about as dark as the open wall beyond the row (``ROW_GAP_WALL``):
    the ropes of a group that one textured band spans, however narrow beside it (six 9 px ropes 10 px apart are
    a twelfth of their band each), not the crests of one close rope, which have its face between them."""
    ropes = [b for b in bands if _strands_fit_width(b, options, camera)]
    row = [ropes[i] for i in regular_row([sum(extent_px(b)) / 2 for b in ropes])]
    wall = open_wall_level(row, gray) if row else None
    if wall is None:
        return False
    extents = sorted(extent_px(b) for b in row)
    height = gray.shape[0]
    gaps = [gray[height // 3:2 * height // 3, int(math.ceil(right)):int(next_left)].ravel()
            for (_left, right), (next_left, _right) in zip(extents, extents[1:]) if next_left - right >= 1]
    if not gaps:
        return False
    ratio, levels = ROW_GAP_WALL
    return float(np.median(np.concatenate(gaps))) <= max(ratio * wall, wall + levels)


def _strands_fit_width(c: Candidate, options: Settings, camera: CameraIntrinsics) -> bool:
    """Whether a band's strands range it within ``STRANDS_FIT`` of where its width ranges a rope of the diameters
    looked for."""
    if c.texture.period_px is None:
        return False
    distance_m = distance_from_period_m(c.texture.period_px, 0.0, 0.0, options, camera)
    thinnest_px, thickest_px = (camera.fx_px * diameter_m / distance_m for diameter_m in options.diameters_m)
    return thinnest_px / STRANDS_FIT <= extent_width_px(c) <= thickest_px * STRANDS_FIT


def _straddles(b: Candidate, t_left: float, t_right: float, width_px: float) -> bool:
    """Whether a bright band narrower than ``SAME_ROPE_FRACTION`` of a textured band crosses one of its edges,
    most of it outside: the rope's lit limb, which its texture's edge fell short of (a rope of a group seen
    as one textured band lies mostly inside it)."""
    left, right = extent_px(b)
    if right - left >= SAME_ROPE_FRACTION * width_px:
        return False
    half = (right - left) / 2
    return (left < t_left < right and t_left - left > half) or (left < t_right < right and right - t_right > half)


def _widened(t: Candidate, limbs: list[Candidate]) -> Candidate:
    """A textured band's edges moved out to the outer edges of the lit limbs that straddle them."""
    if not limbs:
        return t
    origin_px = t.aligned.image_column_px(0.0, t.aligned.line.middle_row_px)
    lefts = [extent_px(b)[0] - origin_px for b in limbs]
    rights = [extent_px(b)[1] - origin_px for b in limbs]
    left = t.left if t.left is None else max(0.0, min([t.left] + lefts))
    right = t.right if t.right is None else min(float(t.aligned.pixels.shape[1] - 1), max([t.right] + rights))
    return replace(t, left=left, right=right)


def _highlight_of(b: Candidate, rope_width_px: float, textures: np.ndarray, height_px: int, wall: float) -> bool:
    """Whether a bright band is a highlight on a textured rope ``rope_width_px`` wide rather than a rope."""
    left, right = extent_px(b)
    if right - left < FRAGMENT_FRACTION * rope_width_px:
        return True
    if right - left >= SAME_ROPE_FRACTION * rope_width_px:
        return False
    reach_px = BESIDE_PX + b.edge_ramp_px
    smooth = max(GAP_WALL[0] * wall, GAP_WALL[1] + wall)
    axis_px = b.aligned.line.centre_px
    beside = [texture_along_px(textures, height_px, b.aligned.line, px - axis_px) for px in (left - reach_px, right + reach_px)]
    return all(level > smooth for level in beside if level > 0)  # 0: beyond the border, where the rope may go on


def clipped_fraction(image: np.ndarray, line: RopeLine, face_px: int) -> float:
    """Share of the rope's face pixels (around the axis's middle-row column) with a channel at the camera's ceiling."""
    axis_px = int(round(float(line.column_at_px(line.middle_row_px))))
    x0, x1 = max(0, axis_px - face_px // 2), min(image.shape[1], axis_px + face_px // 2 + 1)
    if x1 <= x0:
        return 0.0
    region = image[line.first_row : line.last_row + 1, x0:x1]
    brightest = np.maximum(np.maximum(region[..., 0], region[..., 1]), region[..., 2])
    return float(np.count_nonzero(brightest >= CLIPPED_LEVEL)) / brightest.size


def dark_beside(profile: np.ndarray, left: float | None, right: float | None) -> bool:
    """Whether the wall is dark beside the band's edges in view (at most ``DARK_BESIDE`` of its peak), as beside a
    clipped rope; a clipped rail is wider than the band recognised on it, and as bright beside it."""
    walls = ([float(profile[:2].mean())] if left is not None else []) + ([float(profile[-2:].mean())] if right is not None else [])
    return max(walls, default=0.0) <= DARK_BESIDE * float(profile.max())


def stands_out(profile: np.ndarray, ratio: float = STANDING_OUT) -> bool:
    """Whether the band is ``ratio`` times brighter than the wall either side, as a torch-lit rope in front of a
    wall is (a lit patch of the wall itself only rises gently). The wall on a side is its darkest margin
    column: motion blur across the rope spreads its edge over the first few."""
    wall = max(float(profile[:WALL_MARGIN_PX].min()), float(profile[-WALL_MARGIN_PX:].min()), 1.0)
    return float(profile.max()) >= ratio * wall


def limb_darkening(profile: np.ndarray, left: float, right: float) -> float:
    """1 - (mean of the outer parts) / (mean of the middle third) between the edges: a cylinder under a torch
    is darker towards its limbs, a rail's or a cable's flat face is not."""
    centre, half = (left + right) / 2, (right - left) / 2
    offset = np.abs(np.arange(profile.size) - centre) / max(half, 1e-6)
    middle, outer = profile[offset <= 1 / 3], profile[(offset > 1 / 3) & (offset <= 0.75)]
    if middle.size == 0 or outer.size == 0:
        return 0.0
    wall = min(float(profile[:2].mean()), float(profile[-2:].mean()))
    return 1.0 - (float(outer.mean()) - wall) / max(float(middle.mean()) - wall, 1e-6)


def _textured_candidate(gray: np.ndarray, line: RopeLine, options: Settings, camera: CameraIntrinsics) -> Candidate | None:
    """The band along a textured line if it is a rope: smooth wall beside it, the texture filling it edge to edge,
    and either the strand period or texture far above the wall's. Its edges are the brightness edges of a band
    brighter than the wall either side, else where the texture rises out of the wall's."""
    half_px = int(math.ceil(line.width_px / 2 + max(WALL_MARGIN_PX, TEXTURED_MARGIN * line.width_px)))
    aligned = align_rope(gray, line, half_px, line.first_row, line.last_row)
    origin_px = aligned.image_column_px(0.0, line.middle_row_px)
    texture = crop_texture(aligned.pixels)
    profile = aligned.pixels.mean(axis=0)
    bright = _bright_band(profile)
    if bright:
        left_found, right_found = edges_in_view(profile, origin_px, camera.width_px)
    else:
        left_found, right_found = texture_edges_in_view(texture, origin_px, camera.width_px)
    if left_found is None and right_found is None:
        return None
    left = None if left_found is None else left_found.px
    right = None if right_found is None else right_found.px
    seen = _in_view(origin_px, texture.size, camera.width_px)
    if not _texture_fills(texture, left, right, seen):
        return None
    columns = face_columns(aligned, line.width_px if left is None or right is None else right - left, origin_px,
                           camera.width_px, left, right)
    strands = strand_texture(aligned.pixels[:, columns], _period_range_px(aligned, left, right, options, camera))
    periodic = strands_show(strands, line.width_px if left is None or right is None else right - left, options)
    laid = (not periodic and bright and left is not None and right is not None and right - left >= LAID_MIN_PX
            and stands_out(profile) and laid_strands(aligned.pixels[:, columns]))
    if not laid and not _textured_above_wall(texture, left, right, seen, TEXTURED if periodic else RICHLY_TEXTURED):
        return None
    if not periodic:
        strands = replace(strands, period_px=None)
    ramp_px = max(edge.ramp_px for edge in (left_found, right_found) if edge is not None)
    return Candidate(aligned, left, right, strands, False, columns, ramp_px, BRIGHT if bright else TEXTURE_EDGED)


def _rope_radius_m(candidates: list[Candidate], options: Settings, camera: CameraIntrinsics) -> float:
    """The ropes' radius: nominal if given, else the median over whole, textured ropes of distance x half-angle,
    else the middle of the diameters looked for."""
    if options.nominal_diameter_mm is not None:
        return options.nominal_diameter_mm / 2000
    radii = []
    for c in candidates:
        if c.whole and c.texture.period_px is not None:
            left_rad, right_rad, axis_rad = _bearings(c, camera)
            half = (right_rad - left_rad) / 2
            radii.append(distance_from_period_m(c.texture.period_px, axis_rad, half, options, camera) * math.sin(half))
    return float(statistics.median(radii)) if radii else math.sqrt(options.diameter_range_mm[0] * options.diameter_range_mm[1]) / 2000


def _bearings(c: Candidate, camera: CameraIntrinsics) -> tuple[float, float, float]:
    """Bearings of a whole candidate's left edge, right edge and axis."""
    origin_px = c.aligned.image_column_px(0.0, c.aligned.line.middle_row_px)
    left_rad, right_rad = bearing_rad(origin_px + c.left, camera), bearing_rad(origin_px + c.right, camera)
    return left_rad, right_rad, (left_rad + right_rad) / 2


def _forward_depth_m(candidates: list[Candidate], options: Settings, camera: CameraIntrinsics) -> float | None:
    """The forward depth of the rope plane from the strands of the whole, textured ropes (median); without
    strands in view, from the widths of the whole ropes if their nominal diameter is known; else None."""
    depths, widths = [], []
    for c in candidates:
        if c.whole:
            left_rad, right_rad, axis_rad = _bearings(c, camera)
            half_rad = (right_rad - left_rad) / 2
            if c.texture.period_px is not None:
                depths.append(distance_from_period_m(c.texture.period_px, axis_rad, half_rad, options, camera) * math.cos(axis_rad))
            elif options.nominal_diameter_mm is not None:
                widths.append(options.nominal_diameter_mm / 2000 / math.sin(max(half_rad, 1e-6)) * math.cos(axis_rad))
    chosen = depths or widths
    return float(statistics.median(chosen)) if chosen else None


def _rope_band(c: Candidate, radius_m: float, depth_m: float | None, options: Settings, camera: CameraIntrinsics) -> RopeBand | None:
    """The rope of a candidate in image columns, a side cut off by the border completed from the rope's
    radius and its strand distance (or, where its strands do not show, the forward depth ``depth_m`` of the
    ropes beside it: they hang in one plane); None if it cannot be completed or its axis is out of view."""
    line = c.aligned.line
    origin_px = c.aligned.image_column_px(0.0, line.middle_row_px)
    if c.whole:
        left_px, right_px = origin_px + c.left, origin_px + c.right
    else:
        seen_is_left = c.left is not None
        seen_px = origin_px + (c.left if seen_is_left else c.right)
        seen_rad = bearing_rad(seen_px, camera)
        if c.texture.period_px is not None:
            distance_m = distance_from_period_m(c.texture.period_px, seen_rad, 0.0, options, camera) + radius_m
        elif depth_m is not None:
            distance_m = depth_m / math.cos(seen_rad) + radius_m
        else:
            return _guessed_band(c, seen_px, seen_is_left, camera)
        left_px, right_px = completed_edges_px(seen_px, seen_is_left, distance_m, radius_m, camera)
    center_px = axis_column_px(left_px, right_px, camera)
    if not 0 <= center_px <= camera.width_px - 1:
        return None
    return RopeBand(line, left_px, right_px, center_px, c.texture, c.aligned, c.face_columns, c.edge_ramp_px, polarity=c.polarity)


def _guessed_band(c: Candidate, seen_px: float, seen_is_left: bool, camera: CameraIntrinsics) -> RopeBand:
    """A lone rope cut by the border whose strands do not show (close to a glaring torch): only one edge and
    the border are known. Its axis is taken to be in view (or it would hardly be a rope in view), so the
    part in view is between half and all of its width: 1.5 times that part is the guess, off by at most a
    quarter of the width (the axis within half a width, where a detection is judged; the position class
    exact, since the unseen edge is beyond the border either way)."""
    seen_part_px = (camera.width_px - 0.5 - seen_px) if seen_is_left else (seen_px + 0.5)
    other_px = seen_px + GUESSED_WIDTH * seen_part_px * (1 if seen_is_left else -1)
    left_px, right_px = (seen_px, other_px) if seen_is_left else (other_px, seen_px)
    center_px = axis_column_px(left_px, right_px, camera)
    return RopeBand(c.aligned.line, left_px, right_px, center_px, c.texture, c.aligned, c.face_columns, c.edge_ramp_px,
                    guessed=True, polarity=c.polarity)


def face_columns(aligned: AlignedRope, width_px: float, origin_px: float, image_width_px: int,
                 left: float | None = None, right: float | None = None) -> np.ndarray:
    """Columns of a straightened rope (column 0 at image column ``origin_px``) that see its face, within
    ``FACE_FRACTION`` of the radius from its centre (between ``left`` and ``right`` when both are known, else the
    crop's middle column), and lie inside the image's ``image_width_px`` columns."""
    reach_px = max(1, int(FACE_FRACTION * width_px / 2))
    centre = aligned.half_px if left is None or right is None else int(round((left + right) / 2))
    columns = np.arange(centre - reach_px, centre + reach_px + 1)
    return columns[(origin_px + columns >= 0) & (origin_px + columns <= image_width_px - 1)]


def _period_range_px(aligned: AlignedRope, left: float | None, right: float | None, options: Settings,
                     camera: CameraIntrinsics, ramp_px: int = 1) -> tuple[float, float]:
    """Strand periods to search, from the angle the band's edges subtend: a rope's strand pitch is a fixed
    fraction of its diameter (``Settings.pitch_ratio_range``), so its period is that fraction of the
    diameter seen at the face's forward depth, whatever the distance. Motion blur across (``ramp_px``) may
    have widened the band by up to its length. A rope cut by the border is at least as wide as its part in
    view, and may be any wider."""
    low, high = options.pitch_ratio_range
    rows = aligned.pixels.shape[0]
    origin_px = aligned.image_column_px(0.0, aligned.line.middle_row_px)
    if left is None or right is None:
        seen_px = (camera.width_px - 0.5 - (origin_px + left)) if left is not None else (origin_px + right + 0.5) if right is not None else 1.0
        centre_px = origin_px + aligned.half_px
        return min(low * _diameter_period_px(centre_px, max(1.0, seen_px), camera), rows / 4), rows / 2
    centre_px, width_px = origin_px + (left + right) / 2, right - left
    blurred_px = max(1.0, width_px - max(0, ramp_px - SHARP_RAMP_PX))
    return (min(low * _diameter_period_px(centre_px, blurred_px, camera), rows / 4),
            min(high * _diameter_period_px(centre_px, width_px, camera), rows / 2))


def _diameter_period_px(centre_px: float, width_px: float, camera: CameraIntrinsics) -> float:
    """The rows one rope diameter spans along a rope ``width_px`` wide centred on column ``centre_px``, at the
    forward depth of its face (``FRONT_DEPTH_RADII`` radii in front of its axis)."""
    half_rad = (bearing_rad(centre_px + width_px / 2, camera) - bearing_rad(centre_px - width_px / 2, camera)) / 2
    sin_half = math.sin(max(half_rad, 1e-6))
    axis_rad = bearing_rad(centre_px, camera)
    return camera.fy_px * 2 * sin_half / (math.cos(axis_rad) * (1 - FRONT_DEPTH_RADII * sin_half))


def detection_of(band: RopeBand, camera: CameraIntrinsics) -> RopeDetection:
    """The host's view of a recognised rope: edges on the middle row, score, box over the rows it covers."""
    line = band.line
    ends = line.column_at_px(np.array([line.first_row, line.last_row]))
    x0 = int(max(0, math.floor(min(ends) - band.width_px / 2)))
    x1 = int(min(camera.width_px, math.ceil(max(ends) + band.width_px / 2) + 1))
    score = TEXTURELESS_SCORE if band.texture.period_px is None else float(min(1.0, band.texture.snr / 100))
    return RopeDetection(
        center_x_px=band.center_px,
        left_px=band.left_px,
        right_px=band.right_px,
        score=score,
        box_px=(x0, line.first_row, x1 - x0, line.last_row - line.first_row + 1),
        position_class=position_class(band.left_px, band.right_px, camera.width_px),
        edge_blur_px=float(band.edge_ramp_px),
    )
