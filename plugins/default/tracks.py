"""Runs of consecutive strips joined into straight rope lines (a tilted camera tilts every rope alike)."""

from __future__ import annotations

import statistics
from dataclasses import dataclass, replace

import numpy as np

from plugins.default.profiles import StripRuns


@dataclass(frozen=True)
class RopeLine:
    """A rope's axis as ``u = centre_px + slope * (v - middle_row_px)`` over rows ``first_row..last_row``."""

    centre_px: float
    slope: float
    middle_row_px: float
    first_row: int
    last_row: int
    width_px: float
    strips: int

    def column_at_px(self, row_px: np.ndarray | float) -> np.ndarray | float:
        """The axis column on image row(s) ``row_px``, in float64 (one row without numpy's per-call cost, the same
        arithmetic: recognition and the detectors ask for hundreds a frame)."""
        if isinstance(row_px, (int, float)):
            return np.float64(self.centre_px + self.slope * (float(row_px) - self.middle_row_px))
        return self.centre_px + self.slope * (np.asarray(row_px, np.float64) - self.middle_row_px)


def chain_runs(runs: StripRuns, join_px: float) -> list[np.ndarray]:
    """Indices of runs joined strip to strip where a run's centre is within ``join_px`` (or half its width)
    of a chain's prediction; a chain may skip one strip.

    Runs go strip by strip, so only the chains that ended one or two strips back can take a run: the others
    are left out of the search (a textured view has hundreds of short runs). Plain Python on lists: numpy's
    per-element indexing costs more than the arithmetic."""
    order = np.lexsort((runs.centre_px, runs.strip)).tolist()
    strips, centres, widths = runs.strip.tolist(), runs.centre_px.tolist(), runs.width_px.tolist()
    chains: list[list[int]] = []
    open_chains: list[list[int]] = []
    open_strip = None
    for run in order:
        strip, centre = strips[run], centres[run]
        if strip != open_strip:  # a chain opened or extended in this strip stays open through it
            open_chains = [chain for chain in open_chains if strip - strips[chain[-1]] <= 2]
            open_strip = strip
        best, best_error = None, max(join_px, 0.5 * widths[run])
        for chain in open_chains:
            last = chain[-1]
            gap = strip - strips[last]
            if gap < 1:
                continue
            drift = centres[last] - centres[chain[-2]] if len(chain) > 1 else 0.0
            error = abs(centre - centres[last] - drift * gap)
            if error < best_error:
                best, best_error = chain, error
        if best is None:
            chains.append([run])
            open_chains.append(chains[-1])
        else:
            best.append(run)
    return [np.array(chain) for chain in chains]


def merge_collinear(runs: StripRuns, chains: list[np.ndarray], strip_rows: float, height_px: int) -> list[RopeLine]:
    """The lines of chains that are pieces of one rope (broken where a defect dimmed it) joined: their lines
    cross the middle row within half a rope width of each other. Left to right."""
    lines = sorted(((fit_line(runs, chain, strip_rows, height_px), chain) for chain in chains), key=lambda item: item[0].centre_px)
    merged: list[tuple[RopeLine, np.ndarray]] = []
    for line, chain in lines:
        if merged and abs(line.centre_px - merged[-1][0].centre_px) < 0.5 * max(line.width_px, merged[-1][0].width_px):
            joined = np.concatenate([merged[-1][1], chain])
            merged[-1] = (fit_line(runs, joined, strip_rows, height_px), joined)
        else:
            merged.append((line, chain))
    return [line for line, _chain in merged]


def fit_line(runs: StripRuns, chain: np.ndarray, strip_rows: float, height_px: int) -> RopeLine:
    """The straight axis through a chain's run centres (least squares over the strips' middle rows).

    A chain has a few runs (one per strip): plain Python on them beats numpy's per-call overhead."""
    strips = runs.strip[chain].tolist()
    centres = runs.centre_px[chain].tolist()
    middle = float(height_px // 2)
    offsets = [(strip + 0.5) * strip_rows - 0.5 - middle for strip in strips]
    count = len(offsets)
    mean_offset, mean_centre = sum(offsets) / count, sum(centres) / count
    spread = sum((o - mean_offset) ** 2 for o in offsets)
    slope = sum((o - mean_offset) * (c - mean_centre) for o, c in zip(offsets, centres)) / spread if spread > 0 else 0.0
    centre = mean_centre - slope * mean_offset
    first = int(min(strips) * strip_rows)
    last = int(min(height_px, (max(strips) + 1) * strip_rows)) - 1
    width = statistics.median(runs.width_px[chain].tolist())
    return RopeLine(float(centre), float(slope), middle, first, last, float(width), count)


def border_lines_levelled(lines: list[RopeLine], width_px: int, reach_px: float) -> list[RopeLine]:
    """The lines, those of bands reaching within ``reach_px`` of the image's sides given the median slope of
    the others: a band cut by the border has its run centres on the part in view, which narrows along the
    rope as it leaves the view, while the camera's roll tilts every rope alike."""
    at_border = [_reaches_border(line, width_px, reach_px) for line in lines]
    inner_slopes = [line.slope for line, cut in zip(lines, at_border) if not cut]
    if not inner_slopes or len(inner_slopes) == len(lines):
        return lines
    slope = statistics.median(inner_slopes)
    return [replace(line, slope=slope) if cut else line for line, cut in zip(lines, at_border)]


def _reaches_border(line: RopeLine, width_px: int, reach_px: float) -> bool:
    ends = (line.column_at_px(line.first_row), line.column_at_px(line.last_row))
    return bool(min(ends) - line.width_px / 2 <= reach_px or max(ends) + line.width_px / 2 >= width_px - 1 - reach_px)
