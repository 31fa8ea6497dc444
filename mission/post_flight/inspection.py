"""Post-flight inspection: run the defect detectors over a recorded flight and turn per-frame defects into
per-rope findings by height, a diameter profile, coverage and a verdict per rope (by ``mission.verdicts``).

Geometry: a frame taken at height ``h`` from distance ``d`` sees the rope over the image rows 0..H, and
image row ``r`` lies at height ``h + d * (cy - r) / fy`` (rows above the principal point are higher).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import statistics
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Protocol, Sequence

import numpy as np

from mission.post_flight.evidence import EvidenceSite, px_per_mm
from mission.record.records import FlightEvent, detection_from_dict
from mission.record.recording import FlightRecording
from mission.load.mission_file import Mission
from mission.types import (
    CameraIntrinsics, Defect, Frame, Reading, RopeConstruction, RopeDetection, TrustEnvelope, as_reading, nominal_width_px,
)
from mission.post_flight.verdicts import (
    MONITOR, REPLACE, UNREGISTERED_RULE, BrokenWireCount, BrokenWireLimits, DefectKindSpec, Reason, RopeVerdict, WireSighting,
    broken_wire_reason, builtin_kinds, combine, count_broken_wires, densest, diameter_reason, extent_reason, local_thinning_reason,
    mission_broken_wire_limits, unseen_spans_m, wire_slices,
)

Span = tuple[float, float]  # (from_m, to_m), heights above take-off



class DefectSource(Protocol):
    """One defect detector: its findings on one rope in one recorded frame (``detections``: every rope the frame's
    record holds, ``detection`` among them)."""

    def defects(self, frame: Frame, detection: RopeDetection, distance_cm: float | None,
                detections: Sequence[RopeDetection]) -> list[Defect]: ...


class InspectionPlugins(Protocol):
    """The post-flight plugin jobs (``mission.host.pipeline.Pipeline`` is one): each defect detector by name, so
    that a failure can be pinned on its plugin, the diameter measurement, and the defect kinds plugins registered.

    Optional, used when present: ``diameter_reading`` (the diameter as a ``Reading`` with its uncertainty, used
    instead of ``diameter_mm``), ``trust() -> TrustEnvelope`` (where the distance and diameter readings hold;
    default everywhere), ``rope_construction() -> RopeConstruction | None`` (what was measured of the ropes'
    construction in flight, asked as the flight's record is closed) and ``told_measured(construction)`` (the
    same plugins told that, for the flight's inspection)."""

    defect_kinds: Sequence[DefectKindSpec]

    def defect_sources(self) -> list[tuple[str, DefectSource]]: ...

    def diameter_mm(self, frame: Frame, detection: RopeDetection, distance_cm: float | None,
                    detections: Sequence[RopeDetection]) -> Reading | float | None: ...


UNDERSIZE_WINDOW_M = 0.1
"""Half-height of the stretch of rope each point of the diameter profile is the median of."""
PROFILE_STEP_M = 0.05
"""Height between two points of the diameter profile."""
PROFILE_MIN_READINGS = 3
"""Readings a profile point needs: one frame's width is a pixel or two, a thin section reads thin in every frame."""
PROFILE_NEIGHBOURS_M = 2 * UNDERSIZE_WINDOW_M
"""Points of the profile this close are neighbours, their stretches of readings touching: the profile holds between them."""
MAD_TO_SIGMA = 1.4826
"""A normal spread's standard deviation over its median absolute deviation."""
WANDER_MIN_POINTS = 10
"""Profile points needed before their scatter along the rope says anything (half a metre of rope)."""
HUE_KINDS = ("rust", "rouge")
"""Corrosion told apart by hue alone: a patch near their boundary reads one in some frames, the other in the rest."""
PATCH_OVERLAP = 0.5
"""Share of the shorter of two findings the longer must cover for them to be one patch."""
LOCAL_REFERENCE_M = 3.0
"""A rope filmed too narrow to gauge is judged against its own readings up to this far either side: their
error repeats from frame to frame (a 5.6 px rope's edges read it 6 % thin) and cancels in the ratio."""
LOCAL_MIN_LAYS = 3
"""Lay lengths a local thinning must hold over (a gauged diameter: one). These readings' errors repeat over the
frames one disturbance lasts, not only along the rope: re-inspected, 19 campaign flights with misses gave four
false thinnings 10 to 15 cm long over 4 or 5 frames (two of them on two ropes at one height), where their 13
true ones held over 35 cm to 1 m."""
VIEW_FIT_MIN_READINGS = 50
"""Readings a rope needs before the part of their error that follows the view is fitted (``view_error_removed``)."""
HUBER_K = 1.345
"""Huber's tuning constant, in robust standard deviations: 95 % efficiency on normal residuals."""
LOCAL_GAP_M = 0.6
"""The readings this near the height judged are left out of its reference, so that a thin section up to 1.2 m
long (and, by the median, one up to twice that) is not measured against itself."""

@dataclass(frozen=True, eq=False)
class Observation:
    """One defect seen on one rope in one frame, placed by height, with a crop of the frame around it."""

    rope: int
    kind: str
    from_m: float
    to_m: float
    severity: float
    seq: int
    site: EvidenceSite


@dataclass(frozen=True, eq=False)
class Finding:
    """A defect on one rope over a height range, merged from the frames that saw it."""

    rope: int
    kind: str
    from_m: float
    to_m: float
    severity: float  # median over the observations
    frames: int
    evidence_seq: int  # the frame with the highest severity
    site: EvidenceSite  # where the defect is in that frame
    verdict: str = "monitor"  # what this finding alone asks for
    wires: int = 0  # broken_wire: the broken wires counted in it
    wires_per_lay: int = 0  # broken_wire: the most of them within one lay length
    local: bool = False  # undersize: thinner than the rope either side of it, its diameter not measured (severity: that share)
    evidence_image: np.ndarray | None = None  # the evidence frame, if the caller has it (else the report reads it back)


@dataclass(frozen=True)
class DiameterReading:
    """One frame's diameter of one rope, at the height of the frame's middle row."""

    height_m: float
    diameter_mm: float
    seq: int
    site: EvidenceSite
    sigma_mm: float | None = None  # the reading's standard deviation, as the plugin said it (None: not said)
    bearing_deg: float = 0.0  # how far off the camera's axis the rope was seen
    nominal_px: float | None = None  # the width a rope of the nominal diameter shows at the frame's distance


@dataclass(frozen=True)
class DiameterProfile:
    """The diameter along the rope: (height, median of the readings within ``UNDERSIZE_WINDOW_M``) every
    ``PROFILE_STEP_M``, its median and the smallest diameter it holds over a lay length (``held_minimum``);
    all None (and no points) when nothing measured it."""

    median_mm: float | None = None
    min_mm: float | None = None
    min_at_m: float | None = None
    points: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class Coverage:
    """How much of ``[0, rope_length_m]`` was seen, as merged spans, metres and fraction."""

    rope_length_m: float
    spans_m: list[Span]
    inspected_m: float
    fraction: float


@dataclass(frozen=True)
class RopeInspection:
    """Everything the inspection concluded about one rope."""

    index: int
    verdict: RopeVerdict
    coverage: Coverage
    diameter: DiameterProfile
    findings: list[Finding]
    broken_wires: BrokenWireCount = BrokenWireCount()


@dataclass(frozen=True)
class Inspection:
    """The result of a post-flight inspection, ready for the report."""

    coverage: Coverage
    ropes: list[RopeInspection]
    events: list[FlightEvent]
    recorded_s: float  # time from the first to the last recorded frame
    last_battery_pct: float | None  # battery in the last recorded frame
    kinds: tuple[DefectKindSpec, ...] = ()  # the defect kinds known to the verdicts: built-in and registered
    broken_wire_limits: BrokenWireLimits | None = None
    construction: RopeConstruction | None = None  # what the distance plugin measured of the ropes' lay in flight


def row_height_m(row_px: float, height_m: float, distance_m: float, camera: CameraIntrinsics) -> float:
    """Height of the rope point imaged on ``row_px`` (rows above the principal point are higher)."""
    return height_m + distance_m * (camera.cy_px - row_px) / camera.fy_px


def view_span_m(height_m: float, distance_m: float, camera: CameraIntrinsics) -> Span:
    """The stretch of rope a whole frame covers, about ``height_m +- distance * tan(vfov / 2)``."""
    return (row_height_m(camera.height_px, height_m, distance_m, camera), row_height_m(0, height_m, distance_m, camera))


def box_span_m(box_px: tuple[int, int, int, int], height_m: float, distance_m: float | None, camera: CameraIntrinsics) -> Span:
    """The heights an (x, y, w, h) box covers; just ``height_m`` when the distance is unknown."""
    _x, y, _w, h = box_px
    if distance_m is None:
        return (height_m, height_m)
    return (row_height_m(y + h, height_m, distance_m, camera), row_height_m(y, height_m, distance_m, camera))


def merge_spans_m(spans: Iterable[Span], gap_m: float = 0.0) -> list[Span]:
    """The union of ``spans`` as sorted disjoint spans, also joining spans less than ``gap_m`` apart."""
    merged: list[Span] = []
    for lo, hi in sorted(spans):
        if merged and lo - merged[-1][1] < max(gap_m, 1e-9):
            merged[-1] = (merged[-1][0], max(merged[-1][1], hi))
        else:
            merged.append((lo, hi))
    return merged


def coverage_of(spans: Iterable[Span], rope_length_m: float) -> Coverage:
    """Coverage of ``[0, rope_length_m]`` by ``spans``."""
    clipped = [(max(lo, 0.0), min(hi, rope_length_m)) for lo, hi in merge_spans_m(spans)]
    kept = [(lo, hi) for lo, hi in clipped if hi > lo]
    inspected_m = sum(hi - lo for lo, hi in kept)
    return Coverage(rope_length_m, kept, inspected_m, inspected_m / rope_length_m)


def group_findings(observations: Sequence[Observation], merge_gap_m: float, min_frames: int,
                   looks: dict[int, list[tuple[int, Span]]] | None = None, min_share: float = 0.0) -> list[Finding]:
    """Merge observations per rope and kind along the height, dropping groups seen in fewer than ``min_frames``
    frames or, given ``looks`` (per rope, the inspected frames' (seq, span of rope in view)), in less than
    ``min_share`` of the frames that looked at the group's stretch of that rope; a rust and a rouge finding over
    one stretch are one patch (``one_hue_per_patch``)."""
    by_rope_kind: dict[tuple[int, str], list[Observation]] = defaultdict(list)
    for observation in observations:
        by_rope_kind[(observation.rope, observation.kind)].append(observation)
    findings = []
    for (rope, kind), members in sorted(by_rope_kind.items()):
        for group in _height_groups(members, merge_gap_m):
            frames = {o.seq for o in group}
            from_m, to_m = min(o.from_m for o in group), max(o.to_m for o in group)
            looked = {seq for seq, (lo, hi) in (looks or {}).get(rope, []) if lo <= to_m and hi >= from_m} | frames
            if len(frames) < min_frames or len(frames) < min_share * len(looked):
                continue
            best = max(group, key=lambda o: o.severity)
            findings.append(Finding(
                rope=rope,
                kind=kind,
                from_m=from_m,
                to_m=to_m,
                severity=float(statistics.median(o.severity for o in group)),
                frames=len(frames),
                evidence_seq=best.seq,
                site=best.site,
            ))
    return one_hue_per_patch(findings)


def one_hue_per_patch(findings: list[Finding]) -> list[Finding]:
    """The findings without any rust or rouge finding that one of the other kind over the same stretch of its rope
    (``_one_patch``) outranks: more frames, then a higher severity, whatever order they come in. Each frame tells
    them by hue, and a patch near the boundary between them reads one in some frames and the other in the rest
    (seed 40 of the demo campaign: rouge placed on the outer rope of an 8-rope row, 35 degrees off the camera's
    axis, read rouge in 17 frames and rust in 12 over the same 0.6 m)."""
    def outranked(a: Finding) -> bool:
        return any(b.rope == a.rope and {a.kind, b.kind} == set(HUE_KINDS) and _one_patch(a, b)
                   and (a.frames, a.severity) < (b.frames, b.severity) for b in findings)

    return [finding for finding in findings if not outranked(finding)]


def _one_patch(a: Finding, b: Finding) -> bool:
    """Whether two findings share ``PATCH_OVERLAP`` or more of the shorter one's stretch."""
    shared_m = min(a.to_m, b.to_m) - max(a.from_m, b.from_m)
    return shared_m >= PATCH_OVERLAP * min(a.to_m - a.from_m, b.to_m - b.from_m)


def observations_in(findings: Sequence[Finding], observations: Sequence[Observation], rope: int, kind: str) -> list[Observation]:
    """The observations of ``kind`` on ``rope`` that lie inside one of ``findings`` of that kind: what the kept
    findings were made of, without the groups ``group_findings`` dropped."""
    spans = [(f.from_m, f.to_m) for f in findings if f.rope == rope and f.kind == kind]
    return [o for o in observations if o.rope == rope and o.kind == kind and any(lo <= o.from_m and o.to_m <= hi for lo, hi in spans)]


def _height_groups(observations: Sequence[Observation], merge_gap_m: float) -> list[list[Observation]]:
    groups: list[list[Observation]] = []
    top_m = 0.0
    for observation in sorted(observations, key=lambda o: o.from_m):
        if groups and observation.from_m - top_m < max(merge_gap_m, 1e-9):
            groups[-1].append(observation)
            top_m = max(top_m, observation.to_m)
        else:
            groups.append([observation])
            top_m = observation.to_m
    return groups


def diameter_profile(readings: Sequence[DiameterReading], lay_m: float) -> DiameterProfile:
    """The profile of one rope's readings (see ``DiameterProfile``); the smallest diameter it holds over a lay
    length ``lay_m``, not a single reading nor a single point, is the rope's minimum, so neither one frame's edge
    noise nor one point dipping across a line makes a rope thin."""
    if not readings:
        return DiameterProfile()
    heights = np.array([r.height_m for r in readings])
    order = np.argsort(heights)
    heights, ordered = heights[order], [readings[i] for i in order]
    points = []
    for centre_m in np.arange(heights[0], heights[-1] + PROFILE_STEP_M / 2, PROFILE_STEP_M):
        lo = np.searchsorted(heights, centre_m - UNDERSIZE_WINDOW_M - 1e-9, side="left")
        hi = np.searchsorted(heights, centre_m + UNDERSIZE_WINDOW_M + 1e-9, side="right")
        if hi - lo >= PROFILE_MIN_READINGS:
            points.append((float(centre_m), weighted_median_mm(ordered[lo:hi])))
    median = weighted_median_mm(ordered)
    held = held_minimum(points, lay_m)
    if held is None:
        return DiameterProfile(median, points=tuple(points))
    at_m, min_mm = held
    return DiameterProfile(median, min_mm, at_m, tuple(points))


def ungauged_spans_m(profile: DiameterProfile, rope_length_m: float) -> list[Span]:
    """The stretches of the rope its diameter profile does not hold (too few readings within ``UNDERSIZE_WINDOW_M``):
    a thin section there is found only as thinner than the rope either side of it, from readings too loose to gauge
    (``local_thinning_findings``: ropes filmed too narrow), and goes unseen where there are none (edges blurred by
    gusts that swung the drone, rust over the measured rows)."""
    gauged = [(run[0][0] - UNDERSIZE_WINDOW_M, run[-1][0] + UNDERSIZE_WINDOW_M) for run in neighbour_runs(profile.points)]
    return unseen_spans_m(gauged, rope_length_m)


def local_level_mm(points: Sequence[tuple[float, float]]) -> np.ndarray:
    """For each profile point, the median of the points ``LOCAL_GAP_M`` to ``LOCAL_REFERENCE_M`` away either side
    (NaN with fewer than ``WANDER_MIN_POINTS`` of them, or fewer than half of those on one side): the rope's own
    diameter around it, as its readings put it. Both sides, as the words "the rope either side" say: at the end
    of the filmed rope the readings there were taken as no others (campaign seed 136's last 20 cm, filmed in the
    landing with the pit floor behind, read 8 % under the rope above and gave a false thin section)."""
    heights = np.array([h for h, _mm in points])
    values = np.array([mm for _h, mm in points])
    levels = np.full(len(points), np.nan)
    for i, at_m in enumerate(heights):
        lo, hi = np.searchsorted(heights, [at_m - LOCAL_REFERENCE_M, at_m + LOCAL_REFERENCE_M + 1e-9])
        window = slice(lo, hi)
        offsets = heights[window] - at_m
        below, above = int(np.sum(offsets < -LOCAL_GAP_M)), int(np.sum(offsets > LOCAL_GAP_M))
        if below + above >= WANDER_MIN_POINTS and min(below, above) >= WANDER_MIN_POINTS / 2:
            levels[i] = float(np.median(values[window][np.abs(offsets) > LOCAL_GAP_M]))
    return levels


def view_error_removed(readings: Sequence[DiameterReading]) -> list[DiameterReading]:
    """The readings with the part of their error that follows how the rope was seen taken out: log diameter fitted
    (robustly, Huber) to the rope's bearing in the view, its square and the inverse of the width the nominal rope
    shows at the frame's distance, over the rope's own readings, and each reading divided by the fit's factor at
    its view over the factor at the readings' median view. Readings as they were with fewer than
    ``VIEW_FIT_MIN_READINGS`` positive ones (a plugin's zero or NaN is left as it said it, and not fitted).
    (Campaign seed 136: the loose readings of an outer rope filmed on the way up 28 degrees off the axis read
    9.9 mm, on the way down 16 degrees 8.9; at the height where the sampler took the descent's frames and the
    climb's either side, the rope read 10 % thin.)"""
    positive = [i for i, r in enumerate(readings) if math.isfinite(r.diameter_mm) and r.diameter_mm > 0]
    corrected = list(readings)
    if len(positive) >= VIEW_FIT_MIN_READINGS:
        for i, reading in zip(positive, _view_corrected([readings[i] for i in positive])):
            corrected[i] = reading
    return corrected


def _view_corrected(readings: Sequence[DiameterReading]) -> list[DiameterReading]:
    """``view_error_removed`` on readings that are all positive and enough to fit."""
    widths = [r.nominal_px for r in readings if r.nominal_px is not None]
    typical_px = statistics.median(widths) if widths else 1.0
    bearing = np.array([r.bearing_deg for r in readings])
    inverse_px = np.array([1.0 / (r.nominal_px if r.nominal_px is not None else typical_px) for r in readings])
    columns = [c - np.median(c) for c in (bearing, bearing**2, inverse_px) if np.ptp(c) > 0]
    if not columns:
        return list(readings)
    view = np.column_stack(columns)
    log_mm = np.log([r.diameter_mm for r in readings])
    slopes = _huber_slopes(view, log_mm)
    factors = np.exp(view @ slopes)
    return [dataclasses.replace(r, diameter_mm=r.diameter_mm / f, sigma_mm=None if r.sigma_mm is None else r.sigma_mm / f)
            for r, f in zip(readings, factors.tolist())]


def _huber_slopes(view: np.ndarray, values: np.ndarray, iterations: int = 10) -> np.ndarray:
    """Slopes of ``values`` on the (centred) columns of ``view``, by iteratively reweighted least squares with
    Huber's weights: a thin section's readings, a few percent of a rope's, pull the fit as outliers, not as data."""
    design = np.column_stack([np.ones(len(values)), view])
    weights = np.ones(len(values))
    for _ in range(iterations):
        root = np.sqrt(weights)
        coefficients = np.linalg.lstsq(design * root[:, None], values * root, rcond=None)[0]
        residuals = values - design @ coefficients
        scale = MAD_TO_SIGMA * float(np.median(np.abs(residuals - np.median(residuals)))) or 1e-12
        weights = np.minimum(1.0, HUBER_K * scale / np.maximum(np.abs(residuals), 1e-12))
    return coefficients[1:]


def against_either_side(readings: Sequence[DiameterReading], reference_mm: float, lay_m: float) -> list[DiameterReading]:
    """Each reading scaled by the reference over the rope's own level around its height (``local_level_mm``,
    of the nearest profile point): a section thinner than the rope either side of it reads as thin against the
    reference by as much, an error common to the rope's readings reads as none (and one that follows the view,
    fitted out first: ``view_error_removed``). Readings with no level go.
    Each carries the scaled readings' own scatter as its sigma (``MAD_TO_SIGMA`` times their median absolute
    deviation): what a reading states bounds its edges' error, most of which repeats from frame to frame and
    cancels here (campaign seed 120's 5.6 px ropes stated 9 % and scattered 2 %); what does not cancel along
    the rope is the profile's wander, which ``undersize_findings`` weighs."""
    readings = view_error_removed(readings)
    points = diameter_profile(readings, lay_m).points
    if not points:
        return []
    heights = np.array([h for h, _mm in points])
    levels = local_level_mm(points)
    nearest = np.minimum(np.searchsorted(heights, [r.height_m for r in readings]), len(heights) - 1)
    kept = [(reading, reference_mm / float(levels[i])) for reading, i in zip(readings, nearest) if not np.isnan(levels[i])]
    if not kept:
        return []
    ratios = np.array([reading.diameter_mm * factor / reference_mm for reading, factor in kept])
    scatter = MAD_TO_SIGMA * float(np.median(np.abs(ratios - np.median(ratios))))
    return [dataclasses.replace(reading, diameter_mm=reading.diameter_mm * factor, sigma_mm=scatter * reading.diameter_mm * factor)
            for reading, factor in kept]


def local_thinning_findings(rope: int, readings: Sequence[DiameterReading], gauged: DiameterProfile, limit_mm: float,
                            reference_mm: float, merge_gap_m: float, min_frames: int, lay_m: float,
                            rope_length_m: float) -> list[Finding]:
    """Under-size findings on rope its diameter profile does not gauge, from all the rope's readings, those the
    plugins do not trust as diameters among them (ropes narrower in the image than they allow, readings looser;
    the gauged ones are rope either side too: campaign seed 98's thin section, filmed loose above rope that was
    gauged, had no loose rope below it to be compared with): a stretch thinner than the rope
    either side of it by the discard share (``against_either_side``, then ``undersize_findings``' tests), to be
    measured by hand (``Finding.local``, verdict monitor), its severity the median loss of its readings (these
    readings scatter too widely for the profile's thinnest point to say it). A rope worn thin all along shows
    no such stretch."""
    scaled = against_either_side(readings, reference_mm, lay_m)
    found = undersize_findings(rope, scaled, diameter_profile(scaled, lay_m), limit_mm, reference_mm, merge_gap_m,
                               min_frames, LOCAL_MIN_LAYS * lay_m)
    ungauged = ungauged_spans_m(gauged, rope_length_m)
    return [dataclasses.replace(f, verdict=MONITOR, local=True, severity=1.0 - weighted_median_mm(
                [r for r in scaled if f.from_m <= r.height_m <= f.to_m]) / reference_mm)
            for f in found if _overlap_m((f.from_m, f.to_m), ungauged) > (f.to_m - f.from_m) / 2]


def one_finding_per_section(gauged: Sequence[Finding], local: Sequence[Finding]) -> list[Finding]:
    """The under-size findings of one rope, a section found both ways once: a local thinning that overlaps a
    gauged finding is that section where only part of it was gauged, so the gauged finding (its diameter
    measured, its verdict) stands over both spans (campaign seed 136 reported one 10 % section as a thinning
    over 11.75 to 12.8 m to be measured by hand and as 12.7 % under-size over 12.46 to 12.61 m)."""
    joined = []
    for finding in gauged:
        over = [f for f in local if _spans_meet(f, finding)]
        joined.append(dataclasses.replace(finding, from_m=min([finding.from_m, *(f.from_m for f in over)]),
                                          to_m=max([finding.to_m, *(f.to_m for f in over)])))
    alone = [f for f in local if not any(_spans_meet(f, g) for g in gauged)]
    return joined + alone


def _spans_meet(a: Finding, b: Finding) -> bool:
    """Whether two findings' height ranges overlap or touch."""
    return a.from_m <= b.to_m and a.to_m >= b.from_m


def _overlap_m(span: Span, spans: Iterable[Span]) -> float:
    """How much of ``span`` the ``spans`` cover (they do not overlap one another)."""
    return sum(max(0.0, min(span[1], b) - max(span[0], a)) for a, b in spans)


def held_minimum(points: Sequence[tuple[float, float]], length_m: float) -> tuple[float, float] | None:
    """(height, diameter) of the thinnest stretch of the profile at least ``length_m`` long: the largest
    diameter of the points in it, at its thinnest point. A rope's diameter over the crests is that of a whole
    lay (every strand passes each side of it once), so a stretch shorter than a lay is not a measure of it; a
    point dipping alone across a line is the readings' noise at it. None when no stretch of neighbouring points
    (``neighbour_runs``) is that long."""
    best: tuple[float, float, float] | None = None  # (held diameter, height, thinnest diameter)
    for run in neighbour_runs(points):
        for first in range(len(run)):
            last = next((i for i in range(first, len(run)) if run[i][0] - run[first][0] >= length_m - 1e-9), None)
            if last is None:  # the rest of the run is shorter than a lay
                break
            stretch = run[first : last + 1]
            held_mm = max(mm for _h, mm in stretch)
            thinnest_m, thinnest_mm = min(stretch, key=lambda point: point[1])
            if best is None or (held_mm, thinnest_mm) < (best[0], best[2]):
                best = (held_mm, thinnest_m, thinnest_mm)
    return None if best is None else (best[1], best[0])


def profile_wander_mm(points: Sequence[tuple[float, float]]) -> float:
    """How far the profile's points scatter along the rope (a robust standard deviation: ``MAD_TO_SIGMA`` times
    their median absolute deviation, which a thin section over a small part of the rope does not move): the part
    of the readings' error that repeats from frame to frame, and so does not average down within a stretch, as a
    narrow rope's edges placed by its shading do (seed 84 of the demo campaign: seven 12.52 mm ropes 7.1 to 7.8 px
    wide read 1 to 4 % thin, their profiles wandering 1.1 to 3 %, and gave 16 false under-size findings). 0 with
    fewer than ``WANDER_MIN_POINTS`` points."""
    if len(points) < WANDER_MIN_POINTS:
        return 0.0
    values = [mm for _h, mm in points]
    middle = statistics.median(values)
    return MAD_TO_SIGMA * statistics.median(abs(mm - middle) for mm in values)


def neighbour_runs(points: Sequence[tuple[float, float]]) -> list[list[tuple[float, float]]]:
    """The profile's points in runs of neighbours (``PROFILE_NEIGHBOURS_M`` apart at most): the stretches over
    which the profile holds."""
    runs: list[list[tuple[float, float]]] = []
    for point in points:
        if runs and point[0] - runs[-1][-1][0] <= PROFILE_NEIGHBOURS_M + 1e-9:
            runs[-1].append(point)
        else:
            runs.append([point])
    return runs


def weighted_median_mm(readings: Sequence[DiameterReading]) -> float:
    """The median of diameter readings weighted by their precision, 1 / (sigma^2 + tau^2): a reading twice as
    uncertain counts about a quarter as much. Readings that do not say their uncertainty are given the median of
    those that do (all alike if none does). ``tau^2`` is the spread the readings show beyond what their sigmas
    allow (``excess_variance``): where they disagree more than they say they could, the weights even out, so one
    overconfident frame (a range locked onto the wrong strand pitch in a gust) never outvotes the others. Where
    the weight splits exactly in half between two readings their mean is the median, as ``numpy.median``'s of an
    even count: taking the lower one would read every rope thin."""
    ordered, weights = _by_diameter_with_weights(readings)
    half, running = sum(weights) / 2, 0.0
    tie = 1e-9 * half
    for i, (sample, weight) in enumerate(zip(ordered, weights)):
        running += weight
        if abs(running - half) <= tie and i + 1 < len(ordered):
            return float(sample.diameter_mm + ordered[i + 1].diameter_mm) / 2
        if running > half:
            return float(sample.diameter_mm)
    return float(ordered[-1].diameter_mm)


def _by_diameter_with_weights(readings: Sequence[DiameterReading]) -> tuple[list[DiameterReading], list[float]]:
    """The readings from the thinnest up, each with its weight in the median (``weighted_median_mm``)."""
    stated = [s.sigma_mm for s in readings if s.sigma_mm is not None and s.sigma_mm > 0]
    typical = statistics.median(stated) if stated else 1.0
    ordered = sorted(readings, key=lambda s: s.diameter_mm)
    variances = [(s.sigma_mm if s.sigma_mm is not None and s.sigma_mm > 0 else typical) ** 2 for s in ordered]
    tau2 = excess_variance([s.diameter_mm for s in ordered], variances)
    return ordered, [1.0 / (variance + tau2) for variance in variances]


def median_sigma_mm(readings: Sequence[DiameterReading]) -> float:
    """The standard error of ``weighted_median_mm``: sqrt(pi / 2) over the root of the summed weights, the
    median's of normally spread readings; 0 where no reading states its uncertainty (nothing to judge by)."""
    if not any(r.sigma_mm is not None and r.sigma_mm > 0 for r in readings):
        return 0.0
    _ordered, weights = _by_diameter_with_weights(readings)
    return math.sqrt(math.pi / 2 / sum(weights))


def excess_variance(values: Sequence[float], variances: Sequence[float]) -> float:
    """The variance between readings beyond their own (DerSimonian and Laird's random-effects estimate): 0 when
    they agree within their sigmas, more the more they disagree."""
    if len(values) < 2:
        return 0.0
    weights = [1.0 / v for v in variances]
    total = sum(weights)
    mean = sum(w * x for w, x in zip(weights, values)) / total
    q = sum(w * (x - mean) ** 2 for w, x in zip(weights, values))
    scale = total - sum(w * w for w in weights) / total
    return max(0.0, (q - (len(values) - 1)) / scale) if scale > 0 else 0.0


def undersize_findings(rope: int, readings: Sequence[DiameterReading], profile: DiameterProfile, limit_mm: float,
                       reference_mm: float, merge_gap_m: float, min_frames: int, lay_m: float) -> list[Finding]:
    """The stretches where the profile stays below ``limit_mm`` for a lay length ``lay_m`` or more (see
    ``held_minimum``), joined across gaps up to ``merge_gap_m``, each a finding whose evidence is the thinnest
    reading in it and whose severity is the profile's loss there (a fraction of the reference). A stretch
    whose readings' weighted median is within its own standard error of the line is not one (in a 12-seed
    campaign over issue 10's shafts the two false ones were 0.04 and 0.08 standard errors under it, the ten
    true ones 1.9 to 6.5), nor one within the profile's own wander along the rope (``profile_wander_mm``)."""
    below = [list(group) for run in neighbour_runs(profile.points)  # neighbouring points, every one below the line
             for is_below, group in itertools.groupby(run, key=lambda point: point[1] < limit_mm) if is_below]
    runs: list[list[tuple[float, float]]] = []
    for run in (run for run in below if run[-1][0] - run[0][0] >= lay_m - 1e-9):
        if runs and run[0][0] - runs[-1][-1][0] <= merge_gap_m:
            runs[-1].extend(run)
        else:
            runs.append(run)
    wander_mm = profile_wander_mm(profile.points)
    findings = []
    for run in runs:
        from_m, to_m = run[0][0], run[-1][0]
        inside = [r for r in readings if from_m - UNDERSIZE_WINDOW_M <= r.height_m <= to_m + UNDERSIZE_WINDOW_M]
        frames = {r.seq for r in inside}
        if len(frames) < min_frames:
            continue
        within = [r for r in readings if from_m <= r.height_m <= to_m] or inside
        if weighted_median_mm(within) + math.hypot(median_sigma_mm(within), wander_mm) >= limit_mm:  # a dip their uncertainty explains
            continue
        thinnest = min(inside, key=lambda r: r.diameter_mm)
        smallest_mm = min(mm for _h, mm in run)
        findings.append(Finding(rope, "undersize", from_m, to_m, 1.0 - smallest_mm / reference_mm, len(frames),
                                thinnest.seq, thinnest.site, verdict=REPLACE))
    return findings


@dataclass
class _Collector:
    """What the frame loop accumulates."""

    camera: CameraIntrinsics
    nominal_mm: float
    sources: list[tuple[str, DefectSource]]
    diameter: Callable[[Frame, RopeDetection, float | None, Sequence[RopeDetection]], Reading | float | None]
    known_kinds: set[str]
    trust: TrustEnvelope = TrustEnvelope()
    seen_any: list[Span] = field(default_factory=list)
    seen_by_rope: dict[int, list[Span]] = field(default_factory=lambda: defaultdict(list))
    looks: dict[int, list[tuple[int, Span]]] = field(default_factory=lambda: defaultdict(list))
    """Per rope, each inspected frame's (seq, stretch of that rope in view): what a finding's share is out of."""
    diameters: dict[int, list[DiameterReading]] = field(default_factory=lambda: defaultdict(list))
    loose_diameters: dict[int, list[DiameterReading]] = field(default_factory=lambda: defaultdict(list))
    """Readings too loose to gauge the rope (a rope narrower than the envelope of trust allows, otherwise inside it;
    a reading looser than its ``max_relative_sigma``): compared only with the rope either side (``local_thinning_findings``)."""
    observations: list[Observation] = field(default_factory=list)
    events: list[FlightEvent] = field(default_factory=list)
    failed_plugins: set[str] = field(default_factory=set)
    unregistered_kinds: set[str] = field(default_factory=set)
    last_distance_m: float | None = None
    but_width: TrustEnvelope = field(init=False)
    """``trust`` without its width bound: where a narrow rope's reading is still kept, apart (``loose_diameters``)."""

    def __post_init__(self) -> None:
        self.but_width = dataclasses.replace(self.trust, min_width_px=None)

    def add_frame(self, record: dict[str, Any], image: np.ndarray | None) -> None:
        """Count the frame's view towards coverage and, if its image is given, run the detectors on it."""
        if record["height_m"] is None:  # no height estimate (written as null): the frame cannot be placed
            return
        height_m = float(record["height_m"])
        if record["distance_cm"] is not None:
            self.last_distance_m = float(record["distance_cm"]) / 100.0
        distance_m = self.last_distance_m  # ropes hang in one plane: the last distance stands in for a missing one
        detections = [detection_from_dict(entry) for entry in record["detections"]]
        ropes_seen = {d.index for d in detections if d.index is not None}
        if record.get("tracked") is not None:
            ropes_seen.add(int(record["tracked"]))
        if distance_m is not None and (detections or ropes_seen):
            view = view_span_m(height_m, distance_m, self.camera)
            self.seen_any.append(view)
            for rope in ropes_seen:
                self.seen_by_rope[rope].append(view)
        if image is None:
            return
        frame = Frame(image=image, time_s=float(record["t_s"]), seq=int(record["seq"]), intrinsics=self.camera)
        for detection in detections:
            if detection.index is not None:
                self.looks[detection.index].append((frame.seq, box_span_m(detection.box_px, height_m, distance_m, self.camera)))
                self._add_defects(frame, detection, detection.index, detections, record["distance_cm"], height_m, distance_m)

    def _site(self, box_px: tuple[int, int, int, int], detection: RopeDetection, distance_m: float | None) -> EvidenceSite:
        scale = px_per_mm(self.camera.fx_px, None if distance_m is None else 100 * distance_m, detection.width_px, self.nominal_mm)
        return EvidenceSite(tuple(int(v) for v in box_px), detection.left_px, detection.right_px, scale)  # type: ignore[arg-type]

    def _add_defects(self, frame: Frame, detection: RopeDetection, rope: int, detections: Sequence[RopeDetection],
                     recorded_cm: float | None, height_m: float, distance_m: float | None) -> None:
        """The defects and the diameter of rope ``rope`` (``detection``, one of the frame's recorded ``detections``)."""
        for defect in self._defects(frame, detection, detections, recorded_cm):
            box = defect.box_px or detection.box_px
            from_m, to_m = box_span_m(box, height_m, distance_m, self.camera)
            self._check_kind(defect.kind, frame)
            self.observations.append(Observation(rope, defect.kind, from_m, to_m, float(defect.severity), frame.seq,
                                                 self._site(box, detection, distance_m)))
        self._add_diameter(frame, detection, rope, detections, recorded_cm, height_m, distance_m)

    def _check_kind(self, kind: str, frame: Frame) -> None:
        """A kind no plugin registered is judged by eye: say so once."""
        if kind not in self.known_kinds and kind not in self.unregistered_kinds:
            self.unregistered_kinds.add(kind)
            self.events.append(FlightEvent(frame.time_s, f"a defect plugin reported kind {kind!r}, which no plugin registers "
                                                         "(ropescout_defect_kinds): shown grey, and the rope is to be monitored"))

    def _add_diameter(self, frame: Frame, detection: RopeDetection, rope: int, detections: Sequence[RopeDetection],
                      recorded_cm: float | None, height_m: float, distance_m: float | None) -> None:
        """One diameter reading at the middle row's height, with its uncertainty, if the rope was seen inside
        the plugins' envelope of trust, tight enough to gauge the rope (``TrustEnvelope.gauges``); a reading
        outside it only by the rope's width or its own looseness is kept apart (``loose_diameters``)."""
        trusted = self.trust.admits(detection, recorded_cm, self.camera, self.nominal_mm)
        if not trusted and not self.but_width.admits(detection, recorded_cm, self.camera):
            return
        try:
            reading = as_reading(self.diameter(frame, detection, recorded_cm, detections))
        except Exception as exc:  # a plugin's bug (a wrong answer type too) must not end the inspection
            self._plugin_failed("diameter", frame, exc)
            return
        if reading is None:
            return
        x, _y, w, _h = detection.box_px
        middle_box = (x, frame.intrinsics.height_px // 2 - 4, w, 8)
        kept = self.diameters if trusted and self.trust.gauges(reading) else self.loose_diameters
        nominal_px = None if not recorded_cm else nominal_width_px(self.nominal_mm, recorded_cm, self.camera)
        kept[rope].append(DiameterReading(height_m, float(reading.value), frame.seq, self._site(middle_box, detection, distance_m),
                                          reading.sigma, self.camera.bearing_deg(detection.center_x_px), nominal_px))

    def _defects(self, frame: Frame, detection: RopeDetection, detections: Sequence[RopeDetection], distance_cm: float | None
                 ) -> list[Defect]:
        """Every defect plugin's findings; one that raises, or returns anything but ``Defect``s, is an event
        and gives none for this frame (the other plugins' findings stand)."""
        found: list[Defect] = []
        for name, source in self.sources:
            try:
                answer = list(source.defects(frame, detection, distance_cm, detections))
                wrong = [item for item in answer if not isinstance(item, Defect)]
                if wrong:
                    raise TypeError(f"returned {type(wrong[0]).__name__} {wrong[0]!r:.60}, not a mission.api.Defect")
                found.extend(answer)
            except Exception as exc:  # a plugin's bug must not end the inspection
                self._plugin_failed(name, frame, exc)
        return found

    def _plugin_failed(self, name: str, frame: Frame, exc: Exception) -> None:
        """Log a plugin's failure once per plugin and go on."""
        if name not in self.failed_plugins:
            self.failed_plugins.add(name)
            self.events.append(FlightEvent(frame.time_s, f"defect plugin {name} failed on frame {frame.seq}: {type(exc).__name__}: {exc}"))


class HeightSampler:
    """Picks, per ``step_m`` of height, the recorded frame that saw the ropes best (every frame for 0).

    Consecutive frames overlap almost wholly, so running the detectors on each adds time, not
    evidence. The best view is not simply the closest (close to the torch the steel clips and the strands
    wash out): it is the one with the most ropes inside the plugins' envelope of trust (``frame_quality``),
    the sharpest of those, then the closest.
    """

    def __init__(self, records: Sequence[dict[str, Any]], step_m: float, camera: CameraIntrinsics,
                 trust: TrustEnvelope = TrustEnvelope(), nominal_mm: float | None = None) -> None:
        self.step_m = step_m
        anywhere = dataclasses.replace(trust, max_bearing_deg=None)  # see frame_quality
        best: dict[int, tuple[tuple[float, float, float], int]] = {}
        for record in records:
            if step_m <= 0 or record.get("height_m") is None or not record.get("detections"):
                continue
            height_bin = round(float(record["height_m"]) / step_m)
            rank = frame_quality(record, anywhere, camera, nominal_mm)
            if height_bin not in best or rank > best[height_bin][0]:
                best[height_bin] = (rank, record["video_index"])
        self._chosen = {video_index for _rank, video_index in best.values()}

    def __call__(self, record: dict[str, Any]) -> bool:
        return self.step_m <= 0 or record["video_index"] in self._chosen


def frame_quality(record: dict[str, Any], trust: TrustEnvelope, camera: CameraIntrinsics,
                  nominal_mm: float | None = None) -> tuple[float, float, float]:
    """How good a recorded frame is for measuring its ropes, larger is better: (ropes inside the envelope,
    minus their edges' mean blur, minus the distance in cm: of two equally sharp views the closer one has
    more pixels across each millimetre of rope). ``HeightSampler`` passes the envelope without its bearing: that
    bounds where limbs are measured, and a rope whole in view far to the side still shows its rust and its wires
    (counted out, the outer ropes of a long row were looked at in frames that cut them, and read rouge as rust)."""
    distance_cm = record.get("distance_cm")
    detections = [detection_from_dict(entry) for entry in record["detections"]]
    inside = [d for d in detections if trust.admits(d, distance_cm, camera, nominal_mm)]
    blurs = [d.edge_blur_px for d in inside if d.edge_blur_px is not None]
    blur = sum(blurs) / len(blurs) if blurs else 0.0
    return float(len(inside)), -blur, -(math.inf if distance_cm is None else float(distance_cm))


def mission_camera(mission: Mission) -> CameraIntrinsics:
    """The intrinsics the mission file's camera section describes."""
    spec = mission.drone.camera
    return CameraIntrinsics.from_fov(spec.width_px, spec.height_px, spec.hfov_deg, spec.vfov_deg)


def inspect_flight(
    recording: FlightRecording, mission: Mission, plugins: InspectionPlugins, progress: Callable[[int, int], None] | None = None,
) -> Inspection:
    """Run every defect detector over every recorded rope and conclude per rope: findings, diameter, coverage, verdict.

    ``progress(frames done, frames in all)`` is called after each recorded frame (decoded or not), for a progress bar.
    """
    camera = recording.camera or mission_camera(mission)  # no camera.json only when no frame was recorded
    measured = recording.summary.rope_construction if recording.summary is not None else None
    if hasattr(plugins, "told_measured"):  # as the flight's record says: in the flight's process or later alike
        plugins = plugins.told_measured(measured)
    kinds = builtin_kinds(mission) + tuple(plugins.defect_kinds)
    trust = plugins.trust() if hasattr(plugins, "trust") else TrustEnvelope()
    diameter = getattr(plugins, "diameter_reading", plugins.diameter_mm)
    collector = _Collector(camera, mission.ropes.nominal_diameter_mm, plugins.defect_sources(), diameter, {k.name for k in kinds}, trust)
    sampler = HeightSampler(recording.records, mission.inspection.height_step_cm / 100, camera, trust,
                            mission.ropes.nominal_diameter_mm)
    for done, (record, image) in enumerate(recording.frames(decode=sampler), start=1):
        collector.add_frame(record, image)
        if progress is not None:
            progress(done, len(recording.records))
    length_m = mission.building.rope_length_m
    rules = mission.inspection
    findings = group_findings(collector.observations, rules.merge_gap_m, rules.min_frames, collector.looks, rules.min_frame_share)
    limits = mission_broken_wire_limits(mission)
    judge = _RopeJudge(mission, {kind.name: kind for kind in kinds}, limits)
    lay_m = mission.ropes.lay_length_mm / 1000  # the stretch a diameter over the crests is measured over
    reference_mm = mission.ropes.reference_mm
    ropes = []
    for index in sorted(set(range(mission.ropes.count)) | set(collector.seen_by_rope) | {f.rope for f in findings}):
        readings = collector.diameters.get(index, [])
        profile = diameter_profile(readings, lay_m)
        gauged = undersize_findings(index, readings, profile, judge.replace_below_mm, reference_mm, rules.merge_gap_m,
                                    rules.min_frames, lay_m)
        local = local_thinning_findings(index, collector.loose_diameters.get(index, []) + readings, profile, judge.replace_below_mm,
                                        reference_mm, rules.merge_gap_m, rules.min_frames, lay_m, length_m)
        rope_findings = [f for f in findings if f.rope == index and f.kind != "undersize"] + one_finding_per_section(gauged, local)
        ropes.append(judge.rope(index, coverage_of(collector.seen_by_rope.get(index, []), length_m), profile,
                                sorted(rope_findings, key=lambda f: (f.from_m, f.kind)),
                                observations_in(rope_findings, collector.observations, index, "broken_wire")))
    records = recording.records
    return Inspection(
        coverage=coverage_of(collector.seen_any, length_m),
        ropes=ropes,
        events=collector.events,
        recorded_s=float(records[-1]["t_s"] - records[0]["t_s"]) if records else 0.0,
        last_battery_pct=records[-1].get("battery_pct") if records else None,
        kinds=kinds,
        broken_wire_limits=limits,
        construction=measured,
    )


@dataclass(frozen=True)
class _RopeJudge:
    """Applies the discard criteria (``mission.verdicts``) to one rope's profile, findings and wire sightings."""

    mission: Mission
    kinds: dict[str, DefectKindSpec]
    limits: BrokenWireLimits

    @property
    def replace_below_mm(self) -> float:
        return self.mission.ropes.reference_mm * (1 - self.mission.inspection.undersize_pct / 100)

    def rope(self, index: int, coverage: Coverage, profile: DiameterProfile, findings: list[Finding],
             wire_observations: list[Observation]) -> RopeInspection:
        ropes, rules = self.mission.ropes, self.mission.inspection
        d_m = ropes.nominal_diameter_mm / 1000
        sightings = [WireSighting((o.from_m + o.to_m) / 2, o.seq) for o in wire_observations]
        wires = count_broken_wires(sightings, d_m, rules.min_frames)
        wire_reason = broken_wire_reason(wires, self.limits)
        reasons = [
            diameter_reason(profile.min_mm, profile.min_at_m, ropes.nominal_diameter_mm, ropes.reference_mm, rules.monitor_pct, rules.undersize_pct,
                            significant=any(finding.kind == "undersize" for finding in findings)),
            wire_reason,
        ]
        judged = []
        for finding in findings:
            verdict = self._finding_verdict(finding, wire_reason)
            if finding.kind == "broken_wire":
                slices = wire_slices([s for s in sightings if finding.from_m <= s.height_m <= finding.to_m], d_m, rules.min_frames)
                lay_slices = max(1, round(ropes.lay_length_mm / ropes.nominal_diameter_mm))
                finding = dataclasses.replace(finding, wires=sum(slices.values()), wires_per_lay=densest(slices, lay_slices)[0])
            elif finding.local:
                reasons.append(local_thinning_reason(finding.severity, finding.from_m, finding.to_m, ropes.reference_mm))
            elif finding.kind != "undersize":
                spec = self.kinds.get(finding.kind)
                label = spec.label if spec is not None else finding.kind
                reasons.append(extent_reason(label, finding.severity, finding.from_m, finding.to_m, spec.rule if spec and spec.rule
                                             else UNREGISTERED_RULE, ropes.nominal_diameter_mm))
            judged.append(dataclasses.replace(finding, verdict=verdict))
        verdict = combine(reasons, unseen_spans_m(coverage.spans_m, coverage.rope_length_m))
        return RopeInspection(index, verdict, coverage, profile, judged, wires)

    def _finding_verdict(self, finding: Finding, wire_reason: Reason) -> str:
        if finding.kind == "undersize":
            return MONITOR if finding.local else REPLACE
        if finding.kind == "broken_wire":
            return wire_reason.verdict
        spec = self.kinds.get(finding.kind)
        rule = spec.rule if spec is not None and spec.rule is not None else UNREGISTERED_RULE
        return rule.judge(finding.severity, finding.to_m - finding.from_m, self.mission.ropes.nominal_diameter_mm)
