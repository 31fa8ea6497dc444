"""Post-flight: a recorded frame's ropes found as the flight recorded them, without searching the whole view.

The flight found the ropes of every frame and recorded each one's edges and box. After landing the same
frame is decoded again for its diameters and defects. The whole-view search (``recognition.find_rope_bands``)
proposes lines three ways (bright bands, dark bands, textured runs), verifies every proposal, and first looks
at the view level to learn its lean. Where every recorded rope is a bright band, only the first of those is
needed: the bright lines are proposed as the search proposes them (in the level view, then in the view
sheared upright by the lean of the lines on and beside the recorded ropes, which the flight verified were
ropes) and verified as it verifies them (``recognition.bands_on_lines``). The bands are then the search's
own; a rope the flight did not record (one that came into view at a side while the flight tracked the
others) is found too, as ranging and the wire detector count it as a neighbour.

A recorded rope that is not found (no bright line on it, no rope along its line, or one narrower, wider or
off its recorded axis by more than half its width) sends the frame to the whole-view search: a rope is never
measured anywhere but where this frame shows it.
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
    """The ropes of ``frame`` (``gray``: its gray levels), left to right, found as bright bands, or None if one of
    the ``recorded`` ropes is not found where it was recorded (or none was recorded): the caller then searches."""
    if not recorded:
        return None
    lines = bright_rope_lines(gray, settings, frame.intrinsics, 0.0)
    slope = view_slope(lines_on(lines, recorded))
    if slope is not None and abs(slope) >= LEVEL_SLOPE:  # as the search does: the lines again in the view sheared upright
        lines = bright_rope_lines(gray, settings, frame.intrinsics, slope)
    bands = bands_on_lines(frame, gray, lines, settings)
    return bands if all(any(found_as_recorded(b, d) for b in bands) for d in recorded) else None


def lines_on(lines: list[RopeLine], recorded: Sequence[RopeDetection]) -> list[RopeLine]:
    """The lines the view's lean is taken from, as the search takes it from the lines of the ropes it finds:
    those that cross the middle row between a recorded rope's edges, and those beyond the outermost recorded
    ropes (where a rope the flight did not record comes into view; a rail between ropes is left out)."""
    first_px, last_px = min(d.left_px for d in recorded), max(d.right_px for d in recorded)
    return [line for line in lines if not first_px < line.centre_px < last_px
            or any(d.left_px <= line.centre_px <= d.right_px for d in recorded)]


def found_as_recorded(band: RopeBand, detection: RopeDetection) -> bool:
    """Whether ``band`` is the rope ``detection`` recorded: its axis within half the recorded width of the
    recorded axis (as ``FrameAnalysis.band_of`` matches a detection to a band) and its width within
    ``tracking.WIDTH_CHANGE`` of the recorded one."""
    width_px = max(detection.width_px, 1e-6)
    return (abs(band.center_px - detection.center_x_px) <= max(1.0, width_px / 2)
            and width_px / WIDTH_CHANGE <= band.width_px <= width_px * WIDTH_CHANGE)
