"""A flight's memory: where each rope was, so that the next frame finds it in a band around there, and the
strand pitch the flight has measured.

In flight the executive asks for the ropes of every frame. Searching the whole view each time is what
costs (strip profiles, every candidate verified). A rope seen in the last frame is, in this one, within a
few pixels of where it moved to, and leans by the drone's roll: so the view is sheared upright once, and
each rope's edges are found on the row-mean profile of a slice of it around the rope's predicted place
(no resampling per rope). One rope's strands are timed again per frame, in turn; in between, a rope's
range is its last one from its strands scaled by how much wider or narrower it looks (``carried_range``),
and a fresh one is fused with that prediction (``fused_ranges``).

The whole view is searched again every ``FULL_SEARCH_EVERY`` frames (a rope coming into view), and at once
when a rope is not where it should be, when the frames do not follow on, or when no rope is tracked.
Frames belong to one flight while their sequence numbers rise by at most ``MAX_GAP_FRAMES`` and their time
does not go back; the memory is keyed by the rope geometry and the camera, so two flights in one process
(a campaign's) do not share tracks.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from mission.api import CameraIntrinsics, Frame, RopeConstruction
from plugins.default.aligned import AlignedRope
from plugins.default.candidates import DARK
from plugins.default.geometry import axis_column_px
from plugins.default.options import Settings
from plugins.default.pitch import FlightPitch, Pitch, prior_pitch
from plugins.default.profiles import darkest_channel_u8
from plugins.default.proposals import sheared
from plugins.default.ranges import RopeRange
from plugins.default.recognition import FACE_FRACTION, RopeBand, band_edges_in_view
from plugins.default.strands import StrandTexture, strand_texture
from plugins.default.tracks import RopeLine

FULL_SEARCH_EVERY = 8
"""Frames tracked between two searches of the whole view (under half a second at 18 fps)."""
MAX_GAP_FRAMES = 3
"""A gap of more frames than this (a blackout, dropped frames) ends the tracks."""
SEARCH_PX, SEARCH_WIDTHS = 8.0, 0.6
"""How far from its predicted axis a rope is looked for: this many px, or this many of its widths."""
WIDTH_CHANGE = 1.35
"""Largest factor by which a tracked rope's width may change from one frame to the next."""
PERIOD_CHANGE = 1.4
"""Largest factor by which a tracked rope's strand period may change from one frame to the next."""
CARRY_SIGMA = 0.01
"""Relative uncertainty a carried range gains per frame (the width ratio's noise)."""
LEVEL_SMEAR_PX = 0.5
"""A lean that moves a rope by less than this over the view's height needs no shear (a row-mean over the whole
height smears a leaning rope's edges: 0.6 degrees read an 8.6 px rope 0.7 px wide)."""
FLIGHTS_KEPT = 8
_NONE = np.empty(0)


@dataclass
class _Track:
    band: RopeBand
    velocity_px: float = 0.0
    """Axis motion per frame, px (right positive), from the last two frames."""
    anchor: RopeRange | None = None
    """The rope's last range from its strands (or a search), and its width and the frames since then."""
    anchor_width_px: float = 0.0
    frames_since: int = 0


class FlightMemory:
    """What one flight's frames have shown so far: the ropes last seen, and the strand pitch."""

    def __init__(self, settings: Settings) -> None:
        self.pitch = FlightPitch(settings_prior(settings))
        self.settings = settings
        self._tracks: list[_Track] = []
        self._timed: int | None = None
        self._predicted: list[RopeRange | None] = []
        self._seq: int | None = None
        self._time_s = -math.inf
        self._tracked_frames = 0

    def bands(self, frame: Frame, gray: np.ndarray, slope: float | None, search: Callable[[], list[RopeBand]]
              ) -> tuple[list[RopeBand], list[RopeRange | None]]:
        """The ropes of the flight's next frame, and the range each one carries from the last frame (None where
        it must be ranged afresh): the tracked ones where they moved to, else ``search()``'s."""
        follows = self._seq is not None and 0 < frame.seq - self._seq <= MAX_GAP_FRAMES and frame.time_s >= self._time_s
        if follows and self._tracks and self._tracked_frames < FULL_SEARCH_EVERY:
            steps = frame.seq - self._seq
            timed = self._tracked_frames % len(self._tracks)  # one rope's strands timed per frame, in turn
            tracked = tracked_bands(frame, gray, self._tracks, steps, slope, timed)
            if tracked is not None:
                self._tracked_frames += 1
                predicted = [carried_range(track, band, steps) for track, band in zip(self._tracks, tracked)]
                self._remember(frame, tracked, follows)
                self._timed, self._predicted = timed, predicted
                return tracked, [None if i == timed else p for i, p in enumerate(predicted)]
        found = search()
        self._tracked_frames = 0
        self._remember(frame, found, follows)
        self._timed, self._predicted = None, [None] * len(found)
        return found, [None] * len(found)

    def started_before(self, frame: Frame) -> bool:
        """Whether ``frame`` comes from a later flight: its sequence number does not follow this memory's."""
        return self._seq is not None and frame.seq <= self._seq

    def ranged(self, ranges: list[RopeRange | None]) -> list[RopeRange | None]:
        """The ranges of the frame last given by ``bands``, made final: the rope whose strands were timed has
        its new range fused with what its last one predicted; every fresh range anchors its rope's next ones."""
        final = list(ranges)
        for i, (track, reading) in enumerate(zip(self._tracks, ranges)):
            if i == self._timed and reading is not None:
                final[i] = reading = fused_ranges(reading, self._predicted[i])
            if i == self._timed or self._timed is None:
                track.anchor, track.anchor_width_px, track.frames_since = reading, track.band.width_px, 0
        return final

    def _remember(self, frame: Frame, bands: list[RopeBand], follows: bool) -> None:
        previous = {id(track.band): track for track in self._tracks} if follows else {}
        steps = max(1, frame.seq - self._seq) if follows and self._seq is not None else 1
        tracks = []
        for band in bands:
            nearest = min(previous.values(), key=lambda t: abs(t.band.center_px - band.center_px), default=None)
            close = nearest is not None and abs(nearest.band.center_px - band.center_px) <= band.width_px
            moved = (band.center_px - nearest.band.center_px) / steps if close else 0.0
            tracks.append(_Track(band, moved, nearest.anchor, nearest.anchor_width_px, nearest.frames_since + steps) if close
                          else _Track(band))
        self._tracks, self._seq, self._time_s = tracks, frame.seq, frame.time_s


_MEMORIES: "OrderedDict[tuple[Settings, CameraIntrinsics], FlightMemory]" = OrderedDict()


def flight_memory(settings: Settings, frame: Frame) -> FlightMemory:
    """The memory of the flight whose frames come with these settings and camera (the last few are kept). A
    frame numbered at or before the last one starts a new flight, so no flight inherits another's pitch."""
    key = (settings, frame.intrinsics)
    memory = _MEMORIES.get(key)
    if memory is None or memory.started_before(frame):
        memory = _MEMORIES[key] = FlightMemory(settings)
        while len(_MEMORIES) > FLIGHTS_KEPT:
            _MEMORIES.popitem(last=False)
    _MEMORIES.move_to_end(key)
    return memory


def carried_range(track: _Track, band: RopeBand, steps: int) -> RopeRange | None:
    """A tracked rope's last range from its strands scaled by how much wider it looks now than then (its
    diameter does not change over a few frames' climb), a little less certain for every frame since."""
    last = track.anchor
    if last is None or band.width_px <= 0 or track.anchor_width_px <= 0:
        return None
    ratio = track.anchor_width_px / band.width_px
    grow = CARRY_SIGMA * (track.frames_since + steps)
    scale = None if last.scale_m is None else last.scale_m * ratio
    scale_sigma = None if last.scale_sigma_m is None else math.hypot(last.scale_sigma_m * ratio, (scale or 0.0) * grow)
    return RopeRange(last.distance_m * ratio, math.hypot(last.sigma_m * ratio, last.distance_m * ratio * grow), scale, scale_sigma)


def fused_ranges(fresh: RopeRange, predicted: RopeRange | None) -> RopeRange:
    """A rope's fresh range and the one its last range predicted, combined by inverse variance (the scale too)."""
    if predicted is None:
        return fresh

    def fuse(a: float, sa: float, b: float, sb: float) -> tuple[float, float]:
        wa, wb = 1 / max(sa, 1e-6) ** 2, 1 / max(sb, 1e-6) ** 2
        return (wa * a + wb * b) / (wa + wb), 1 / math.sqrt(wa + wb)

    distance, sigma = fuse(fresh.distance_m, fresh.sigma_m, predicted.distance_m, predicted.sigma_m)
    scale, scale_sigma = fresh.scale_m, fresh.scale_sigma_m
    if scale is not None and scale_sigma is not None and predicted.scale_m is not None and predicted.scale_sigma_m is not None:
        scale, scale_sigma = fuse(scale, scale_sigma, predicted.scale_m, predicted.scale_sigma_m)
    return RopeRange(distance, sigma, scale, scale_sigma)


def tracked_bands(frame: Frame, gray: np.ndarray, tracks: list[_Track], steps: int, slope: float | None,
                  timed: int) -> list[RopeBand] | None:
    """Every tracked rope found again in ``frame`` (None if one is not where it should be), the strands of the
    ``timed``-th timed for its range."""
    lean = slope if slope is not None else float(np.median([track.band.line.slope for track in tracks]))
    level = abs(lean) * gray.shape[0] < LEVEL_SMEAR_PX
    upright = {polarity: image if level else sheared(image, lean) for polarity, image in _looked_in(frame, gray, tracks).items()}
    bands = []
    for i, track in enumerate(tracks):
        band = tracked_band(frame, upright[track.band.polarity], track.band, track.velocity_px * steps, 0.0 if level else lean,
                            i == timed)
        if band is None:
            return None
        bands.append(band)
    return bands


def _looked_in(frame: Frame, gray: np.ndarray, tracks: list[_Track]) -> dict[int, np.ndarray]:
    """The image each tracked rope's polarity is found in, as the search found it: dark ropes in the darkest
    channel, the others in ``gray``."""
    polarities = {track.band.polarity for track in tracks}
    return {polarity: darkest_channel_u8(frame.image) if polarity == DARK else gray for polarity in polarities}


def tracked_band(frame: Frame, upright: np.ndarray, band: RopeBand, shift_px: float, lean: float,
                 time_strands: bool) -> RopeBand | None:
    """``band`` found again in the upright view of the next frame, ``shift_px`` from where it was, or None if it
    is not there (no edges, or a width changed past belief). ``lean``: the slope ``upright`` was sheared by."""
    camera = frame.intrinsics
    reach_px = max(SEARCH_PX, SEARCH_WIDTHS * band.width_px)
    half_px = int(math.ceil(band.width_px / 2 + reach_px))
    centre = int(round(band.center_px + shift_px))
    first, last = centre - half_px, centre + half_px + 1
    if last <= 0 or first >= upright.shape[1]:
        return None
    if 0 <= first and last <= upright.shape[1]:
        pixels = upright[:, first:last].astype(np.float32)
    else:  # the border column repeated beyond the image, as ``align_rope`` does
        columns_in_view = np.clip(np.arange(first, last), 0, upright.shape[1] - 1)
        pixels = upright[:, columns_in_view].astype(np.float32)
    line = RopeLine(float(centre), lean, float(upright.shape[0] // 2), 0, upright.shape[0] - 1, band.width_px, band.line.strips)
    aligned = AlignedRope(pixels, 0, half_px, line)
    origin_px = float(first)
    left_found, right_found = band_edges_in_view(pixels, band.polarity, origin_px, camera.width_px)
    if left_found is None and right_found is None:
        return None
    left_px = origin_px + left_found.px if left_found is not None else None
    right_px = origin_px + right_found.px if right_found is not None else None
    left_px = right_px - band.width_px if left_px is None else left_px
    right_px = left_px + band.width_px if right_px is None else right_px
    width_px = right_px - left_px
    if not band.width_px / WIDTH_CHANGE <= width_px <= band.width_px * WIDTH_CHANGE:
        return None
    centre_px = axis_column_px(left_px, right_px, camera)
    if abs(centre_px - (band.center_px + shift_px)) > reach_px:
        return None
    offset = int(round((left_px + right_px) / 2 - origin_px)) - half_px
    reach_columns = max(1, int(FACE_FRACTION * width_px / 2))
    low = max(0, half_px + offset - reach_columns, -first)
    high = min(pixels.shape[1] - 1, half_px + offset + reach_columns, camera.width_px - 1 - first)
    columns = np.arange(low, high + 1)
    texture = band.texture
    if time_strands and texture.period_px is not None and columns.size:
        timed = strand_texture(pixels[:, columns], (texture.period_px / PERIOD_CHANGE, texture.period_px * PERIOD_CHANGE))
        texture = timed if timed.period_px is not None else replace(texture, period_px=None)
    elif not time_strands:
        texture = StrandTexture(texture.period_px, texture.snr, texture.modulation, _NONE, _NONE, texture.prominence,
                                texture.helix, texture.advance_rad)  # not timed this frame
    ramp_px = max(edge.ramp_px for edge in (left_found, right_found) if edge is not None)
    moved = RopeLine(float(centre_px), lean, line.middle_row_px, line.first_row, line.last_row, width_px, line.strips)
    return RopeBand(moved, left_px, right_px, centre_px, texture, aligned, columns, ramp_px, band.guessed, band.polarity)


def settings_prior(settings: Settings) -> Pitch | None:
    """The pitch prior of ``settings``' told construction (``pitch.prior_pitch``)."""
    return prior_pitch(settings.lay_length_mm if settings.lay_told else None, settings.told_strands,
                       settings.nominal_diameter_mm, settings.strands)


def told_flown_pitch(settings: Settings) -> Pitch | None:
    """The pitch the flight measured, as the host tells its post-flight inspection (``ropes.measured``), or None:
    the same in the flight's process and in a later ``ropescout inspect``."""
    measured = settings.measured
    if measured is None or measured.strand_pitch_mm is None or not measured.strand_pitch_sigma_mm:
        return None
    return Pitch(measured.strand_pitch_mm / 1000, measured.strand_pitch_sigma_mm / measured.strand_pitch_mm, measured.measurements)


def flown_pitch(settings: Settings) -> Pitch | None:
    """What the last flight with these settings measured of the pitch (any camera), or None."""
    memory = next((m for (known, _camera), m in reversed(_MEMORIES.items()) if known == settings), None)
    return None if memory is None else memory.pitch.measured()


def measured_construction(settings: Settings) -> RopeConstruction | None:
    """The strand pitch the last flight with these settings measured (and the lay length, with the strands
    told), or None if it measured none."""
    measured = flown_pitch(settings)
    if measured is None:
        return None
    strands = settings.told_strands
    pitch_mm, sigma_mm = 1000 * measured.pitch_m, 1000 * measured.sigma_m
    return RopeConstruction(pitch_mm, sigma_mm, strands, None if strands is None else pitch_mm * strands,
                            None if strands is None else sigma_mm * strands, measured.samples)
