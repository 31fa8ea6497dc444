"""One analysis per frame, shared by every hook that is asked about that frame.

The host asks for the ropes of a frame, then for the distance of each of them, then (post-flight) for
their diameters and defects: recognition runs once per frame and the other hooks look its results up.
Ranging needs every rope of the frame anyway (the spacing of neighbours), so it is done here too.
Post-flight the host tells the hooks every rope the flight recorded in the frame: they are looked for
there (``recorded``), and the whole view is searched only when one is not where it was recorded.

In flight (frames come with telemetry, in sequence) the analysis also keeps a memory of the flight
(``tracking.FlightMemory``): where each rope was, so that the next frame looks for it in a band around
there instead of searching the whole view, and the strand pitch the flight has measured.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from mission.api import Defect, Frame, RopeDetection, Telemetry
from plugins.default.colour import colour_defects, frame_grey
from plugins.default.options import DefaultOptions, Settings
from plugins.default.pitch import Pitch, combined
from plugins.default.profiles import brightest_channel_u8
from plugins.default.ranges import RopeRange, rope_ranges
from plugins.default.recognition import RopeBand, find_rope_bands
from plugins.default.recorded import found_as_recorded, recorded_bands
from plugins.default.tracking import flight_memory, settings_prior, told_flown_pitch

_ANALYSES: "weakref.WeakKeyDictionary[Frame, FrameAnalysis]" = weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class FrameAnalysis:
    """The ropes of one frame, left to right, with each one's range (None where no cue reaches it)."""

    settings: Settings
    bands: tuple[RopeBand, ...]
    ranges: tuple[RopeRange | None, ...]
    gray: np.ndarray
    colours: dict[int, list[Defect]] = field(default_factory=dict, compare=False, repr=False)
    """Each band's rust and rouge, found once for the defect and the diameter hooks alike."""
    greys: dict[str, np.ndarray | None] = field(default_factory=dict, compare=False, repr=False)
    """The grey the frame's ropes share, once asked for (``ropes_grey``)."""

    def colour_defects_of(self, index: int, frame: Frame, options: DefaultOptions) -> list[Defect]:
        """The rust and rouge on band ``index`` of ``frame`` (``colour.colour_defects``)."""
        if index not in self.colours:
            self.colours[index] = colour_defects(frame, self.bands[index], options, lambda: self.ropes_grey(frame))
        return self.colours[index]

    def ropes_grey(self, frame: Frame) -> np.ndarray | None:
        """The grey of all the frame's ropes (``colour.frame_grey``), found once, when a rope coloured all over asks."""
        if "ropes" not in self.greys:
            self.greys["ropes"] = frame_grey(frame, self.bands)
        return self.greys["ropes"]

    def band_of(self, detection: RopeDetection) -> int | None:
        """Index of the recognised rope a detection stands for, or None: of the bands that can be it
        (``recorded.found_as_recorded``: the axis within half the detection's width, the width within
        ``tracking.WIDTH_CHANGE``), the nearest. A band much wider than the detection is not its rope, however near
        its axis: one wide band found over two leaning ropes had both ropes' defects read off it."""
        near = [i for i, band in enumerate(self.bands) if found_as_recorded(band, detection)]
        return min(near, key=lambda i: abs(self.bands[i].center_px - detection.center_x_px)) if near else None


def frame_analysis(frame: Frame, settings: Settings, telemetry: Telemetry | None = None,
                   recorded: Sequence[RopeDetection] = ()) -> FrameAnalysis:
    """The analysis of ``frame`` under ``settings``, made on first request and kept while the frame lives.

    With ``telemetry`` the frame is one of a flight's: its ropes are tracked from the last frame's and ranged
    by the pitch the flight has measured (see ``tracking``). Without, ``recorded`` are the ropes a flight
    recorded in it (post-flight): found where they were (``recorded.recorded_bands``), else by a search of
    the whole view."""
    known = _ANALYSES.get(frame)
    if known is not None and (known.settings is settings or known.settings == settings):
        return known
    gray = brightest_channel_u8(frame.image)
    if telemetry is None:
        found = recorded_bands(frame, gray, recorded, settings)
        bands = tuple(find_rope_bands(frame, gray, settings) if found is None else found)
        ranges = rope_ranges(bands, None, settings, frame.intrinsics, known_pitch(settings))
    else:
        memory = flight_memory(settings, frame)
        slope = math.tan(telemetry.roll_rad)
        found, carried = memory.bands(frame, gray, slope, lambda: find_rope_bands(frame, gray, settings, slope))
        bands = tuple(found)
        ranges = memory.ranged(rope_ranges(bands, telemetry, settings, frame.intrinsics, memory.pitch.best(), memory.pitch, carried))
    analysis = FrameAnalysis(settings, bands, tuple(ranges), gray)
    _ANALYSES[frame] = analysis
    return analysis


def known_analysis(frame: Frame, options: DefaultOptions) -> FrameAnalysis | None:
    """The analysis already made of ``frame`` with these options (whatever the rope geometry), or None."""
    known = _ANALYSES.get(frame)
    return known if known is not None and known.settings.tuning == options else None


def known_pitch(settings: Settings) -> Pitch | None:
    """The pitch a frame outside a flight is ranged by: the prior, and what the flight measured where the host
    tells it (a flight's post-flight inspection, in its own process or a later one alike)."""
    return combined(settings_prior(settings), told_flown_pitch(settings))
