"""Post-flight: a recorded frame's ropes found where the flight recorded them, instead of searching the view.

The flight found the ropes of every frame and recorded each one's edges and box. After landing the same
frame is decoded again for its diameters and defects, and its ropes are where the record says. The
whole-view search (``recognition.find_rope_bands``) spends its time verifying every line its strip profiles
propose (rails, highlights, the wall's texture, a dark and a textured reading of every band) and looking for
textured lines at all: here the bright lines are proposed as it proposes them (in the level view, then in the
view sheared upright by their lean when it leans), and only those that lie on a recorded rope are verified,
as it verifies them (``recognition.bands_on_lines``). The bands are then the search's own wherever the
search would have found the recorded ropes as bright bands.

A recorded rope that is not found there (no bright line on it, no rope along the lines, or one narrower,
wider or off its recorded axis by more than half its width) gives no bands, and the caller searches the
whole view: a rope is never measured anywhere but where this frame shows it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mission.api import Frame, RopeDetection
from plugins.default.options import Settings
from plugins.default.proposals import LEVEL_SLOPE, bright_rope_lines, view_slope
from plugins.default.recognition import RopeBand, bands_on_lines
from plugins.default.tracking import WIDTH_CHANGE
from plugins.default.tracks import RopeLine


def recorded_bands(frame: Frame, gray: np.ndarray, recorded: Sequence[RopeDetection], settings: Settings
                   ) -> list[RopeBand] | None:
    """The ropes of ``frame`` (``gray``: its gray levels) found on the ropes the flight recorded in it, left
    to right, or None if one of them is not found where it was recorded (the caller then searches the view)."""
    if not recorded:
        return None
    ordered = sorted(recorded, key=lambda d: d.center_x_px)
    lines = lines_on(bright_rope_lines(gray, settings, frame.intrinsics, 0.0), ordered)
    slope = view_slope(lines)
    if abs(slope) >= LEVEL_SLOPE:  # as the search does: the lines again in the view sheared upright
        lines = lines_on(bright_rope_lines(gray, settings, frame.intrinsics, slope), ordered)
    bands = bands_on_lines(frame, gray, lines, settings)
    if len(bands) != len(ordered) or not all(found_as_recorded(b, d) for b, d in zip(bands, ordered)):
        return None
    return bands


def lines_on(lines: list[RopeLine], recorded: Sequence[RopeDetection]) -> list[RopeLine]:
    """The proposed lines that cross the middle row between a recorded rope's edges (every one of them: the
    search verifies them all and keeps the wider of two readings of one rope)."""
    return [line for line in lines if any(d.left_px <= line.centre_px <= d.right_px for d in recorded)]


def found_as_recorded(band: RopeBand, detection: RopeDetection) -> bool:
    """Whether ``band`` is the rope ``detection`` recorded: its axis within half the recorded width of the
    recorded axis (as ``FrameAnalysis.band_of`` matches a detection to a band) and its width within
    ``tracking.WIDTH_CHANGE`` of the recorded one."""
    width_px = max(detection.width_px, 1e-6)
    return (abs(band.center_px - detection.center_x_px) <= max(1.0, width_px / 2)
            and width_px / WIDTH_CHANGE <= band.width_px <= width_px * WIDTH_CHANGE)
