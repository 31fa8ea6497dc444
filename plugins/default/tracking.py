"""A flight's memory: where each rope was, so that the next frame finds it in a band around there, and the
strand pitch the flight has measured.

In flight the executive asks for the ropes of every frame. Searching the whole view each time is what
costs (strip profiles, every candidate verified); a rope seen in the last frame is, in this one, within a
few pixels of where it moved to. So each rope is looked for in a band around its predicted place: its
edges found on that band's straightened profile, its strands timed for its range. The whole view is
searched again every ``FULL_SEARCH_EVERY`` frames (a rope coming into view), and at once when a rope is not
where it should be, when the frames do not follow on, or when no rope is being tracked.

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

from mission.types import CameraIntrinsics, Frame
from plugins.default.aligned import align_rope
from plugins.default.geometry import axis_column_px
from plugins.default.options import Settings
from plugins.default.pitch import FlightPitch, told_pitch
from plugins.default.recognition import RopeBand, band_edges_in_view, face_columns
from plugins.default.strands import strand_texture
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
FLIGHTS_KEPT = 8


@dataclass
class _Track:
    band: RopeBand
    velocity_px: float = 0.0
    """Axis motion per frame, px (right positive), from the last two frames."""


class FlightMemory:
    """What one flight's frames have shown so far: the ropes last seen, and the strand pitch."""

    def __init__(self, settings: Settings) -> None:
        self.pitch = FlightPitch(told_pitch(settings.lay_length_mm, settings.strands) if settings.construction_told else None)
        self.settings = settings
        self._tracks: list[_Track] = []
        self._seq: int | None = None
        self._time_s = -math.inf
        self._tracked_frames = 0

    def bands(self, frame: Frame, gray: np.ndarray, slope: float | None, search: Callable[[], list[RopeBand]]) -> list[RopeBand]:
        """The ropes of the flight's next frame: the tracked ones where they moved to, else ``search()``'s."""
        follows = self._seq is not None and 0 < frame.seq - self._seq <= MAX_GAP_FRAMES and frame.time_s >= self._time_s
        found: list[RopeBand] | None = None
        if follows and self._tracks and self._tracked_frames < FULL_SEARCH_EVERY:
            steps = frame.seq - self._seq
            tracked = [tracked_band(frame, gray, track.band, track.velocity_px * steps, slope, self.settings) for track in self._tracks]
            if all(band is not None for band in tracked):
                found = tracked
                self._tracked_frames += 1
        if found is None:
            found = search()
            self._tracked_frames = 0
        self._remember(frame, found, follows)
        return found

    def _remember(self, frame: Frame, bands: list[RopeBand], follows: bool) -> None:
        previous = [track.band.center_px for track in self._tracks] if follows else []
        steps = max(1, frame.seq - self._seq) if follows and self._seq is not None else 1
        tracks = []
        for band in bands:
            nearest = min(previous, key=lambda px: abs(px - band.center_px), default=None)
            moved = 0.0 if nearest is None or abs(nearest - band.center_px) > band.width_px else (band.center_px - nearest) / steps
            tracks.append(_Track(band, moved))
        self._tracks, self._seq, self._time_s = tracks, frame.seq, frame.time_s


_MEMORIES: "OrderedDict[tuple[Settings, CameraIntrinsics], FlightMemory]" = OrderedDict()


def flight_memory(settings: Settings, camera: CameraIntrinsics) -> FlightMemory:
    """The memory of the flight whose frames come with these settings and camera (the last few are kept)."""
    key = (settings, camera)
    memory = _MEMORIES.get(key)
    if memory is None:
        memory = _MEMORIES[key] = FlightMemory(settings)
        while len(_MEMORIES) > FLIGHTS_KEPT:
            _MEMORIES.popitem(last=False)
    _MEMORIES.move_to_end(key)
    return memory


def tracked_band(frame: Frame, gray: np.ndarray, band: RopeBand, shift_px: float, slope: float | None,
                 settings: Settings) -> RopeBand | None:
    """``band`` found again in the next frame, ``shift_px`` from where it was (its lean ``slope`` if known, else
    its own), or None if it is not there: no edges, or a width or strand period changed past belief."""
    camera = frame.intrinsics
    line = band.line
    predicted = replace(line, centre_px=band.center_px + shift_px, slope=line.slope if slope is None else slope)
    reach_px = max(SEARCH_PX, SEARCH_WIDTHS * band.width_px)
    half_px = int(math.ceil(band.width_px / 2 + reach_px))
    aligned = align_rope(gray, predicted, half_px, line.first_row, line.last_row)
    origin_px = aligned.image_column_px(0.0, predicted.middle_row_px)
    left_found, right_found = band_edges_in_view(aligned.pixels, band.polarity, origin_px, camera.width_px)
    if left_found is None and right_found is None:
        return None
    left_px = None if left_found is None else origin_px + left_found.px
    right_px = None if right_found is None else origin_px + right_found.px
    if left_px is None:
        left_px = right_px - band.width_px
    if right_px is None:
        right_px = left_px + band.width_px
    width_px = right_px - left_px
    if not band.width_px / WIDTH_CHANGE <= width_px <= band.width_px * WIDTH_CHANGE:
        return None
    centre_px = axis_column_px(left_px, right_px, camera)
    if abs(centre_px - predicted.centre_px) > reach_px:
        return None
    upright = RopeLine(centre_px, predicted.slope, predicted.middle_row_px, line.first_row, line.last_row, width_px, line.strips)
    offset = int(round((left_px + right_px) / 2 - origin_px))
    columns = face_columns(aligned, width_px) - aligned.half_px + offset
    columns = columns[(columns >= 0) & (columns < aligned.pixels.shape[1]) & (origin_px + columns >= 0) & (origin_px + columns <= camera.width_px - 1)]
    period_px = band.texture.period_px
    texture = band.texture
    if period_px is not None and columns.size:
        timed = strand_texture(aligned.pixels[:, columns], (period_px / PERIOD_CHANGE, period_px * PERIOD_CHANGE))
        texture = timed if timed.period_px is not None else replace(band.texture, period_px=None)
    ramp_px = max(edge.ramp_px for edge in (left_found, right_found) if edge is not None)
    return RopeBand(upright, left_px, right_px, centre_px, texture, aligned, columns, ramp_px, band.guessed, band.polarity)
