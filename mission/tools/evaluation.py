"""Scoring a perception pipeline against labelled frames, as ``ropescout eval`` prints it (DESIGN.md, "eval --json").

Detections are matched to labelled ropes by position (nearest centres first, one to one, within half the
labelled width or ``MATCH_MIN_PX``), never by index. Detection counts every frame whose ropes all have a
labelled axis, rope-absent frames included (any detection there is a false positive). Distance, diameter
and defects are scored on matched ropes with a label for them; a defect reported on a detection that
matches no rope is a false positive. A figure that the folder cannot measure is None (null in JSON).

Every frame whose ropes are labelled at all (positions or not, as for a real photograph) is also scored
at frame level (``frame_level``): is a rope in view, and is each defect kind anywhere in the frame.

Perception is told of each frame's ropes what its labels say (nominal diameter, strands, lay length), as a
mission would; where a label is silent, what the base mission states (a construction the mission file
does not state is not told: the file's defaults are not this rope's).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

import cv2
import numpy as np
import pluggy

from mission.tools.labelled_frames import FrameLabel, RopeTruth, image_intrinsics, read_camera, read_image, read_labels
from mission.load.mission_file import Mission, PipelineSettings
from mission.host.pipeline import Pipeline
from mission.types import DEFECT_KINDS, Frame, RopeDetection, TrustEnvelope, position_class

MATCH_MIN_PX = 3.0
"""A detection matches a labelled rope within half its labelled width, and never less than this."""
UNDERSIZE_WIDTH_BUCKETS_PX = (8, 12, 16)
"""Labelled rope widths (px) the under-size counts are split at: the same loss is fewer pixels on a narrower rope."""
UNDERSIZE_WIDTH_BUCKETS = (f"<{UNDERSIZE_WIDTH_BUCKETS_PX[0]}",
                           *(f"{low}-{high}" for low, high in zip(UNDERSIZE_WIDTH_BUCKETS_PX, UNDERSIZE_WIDTH_BUCKETS_PX[1:])),
                           f">={UNDERSIZE_WIDTH_BUCKETS_PX[-1]}")
COLOUR_AND_WIRE_KINDS = ("rust", "rouge", "broken_wire")
"""Defect kinds the detectors report; under-size is judged from the diameter, as the host does in flight."""


# ---------------------------------------------------------------------------------------- pipeline


def default_set_name() -> str:
    """The plugin set ``eval`` uses unless told: the one a mission file uses unless it says otherwise."""
    return PipelineSettings().recognition


def evaluation_mission(name: str, base: Mission | None = None) -> Mission:
    """``base`` (default: a minimal one-stage mission) with plugin set ``name`` doing every perception job."""
    if base is None:
        base = Mission.model_validate({"mission": f"eval-{name}", "building": {"rope_length_m": 10}, "stages": [{"name": "takeoff"}]})
    jobs = {"recognition": name, "distance": name, "diameter": name, "defects": [name]}
    return base.model_copy(update={"pipeline": base.pipeline.model_copy(update=jobs)})


def pipeline_for_set(pm: pluggy.PluginManager, name: str, base: Mission | None = None) -> Pipeline:
    """A Pipeline with plugin set ``name`` for every job, on ``base``'s ropes and plugin options; raises ``PluginError``.

    A folder of frames mixes rope counts and spacings, so perception is told neither; see
    ``folder_pipeline`` for the construction."""
    return folder_pipeline(Pipeline.from_mission(pm, evaluation_mission(name, base)))


def folder_pipeline(pipeline: Pipeline) -> Pipeline:
    """``pipeline`` as a folder of frames is scored with: told no rope count or spacing (a folder mixes them);
    the lay length and strands, as in flight, only if the mission file states them (each frame's labels may
    tell them, ``_FramePipelines``)."""
    return replace(pipeline, ropes=replace(pipeline.ropes, count=None, spacing_mm=None))


@dataclass(frozen=True)
class FrameRopes:
    """What one frame's labels say of its ropes' construction, told to perception (None: not said)."""

    nominal_diameter_mm: float | None = None
    strands: int | None = None
    lay_length_mm: float | None = None

    @classmethod
    def of(cls, labels: list[FrameLabel]) -> "FrameRopes":
        """The median labelled nominal diameter and the first labelled strands and lay length of some frames."""
        ropes = [rope for label in labels for rope in label.ropes or ()]
        nominals = [rope.nominal_diameter_mm for rope in ropes if rope.nominal_diameter_mm is not None]
        return cls(statistics.median(nominals) if nominals else None,
                   next((rope.strands for rope in ropes if rope.strands is not None), None),
                   next((rope.lay_length_mm for rope in ropes if rope.lay_length_mm is not None), None))

    def or_else(self, other: "FrameRopes") -> "FrameRopes":
        """These, with ``other``'s where these say nothing."""
        return FrameRopes(*(mine if mine is not None else theirs for mine, theirs in
                            zip((self.nominal_diameter_mm, self.strands, self.lay_length_mm),
                                (other.nominal_diameter_mm, other.strands, other.lay_length_mm))))


class _FramePipelines:
    """The pipeline re-bound to ropes that are what a frame's labels say (detectors may scale by it)."""

    def __init__(self, pipeline: Pipeline, folder: FrameRopes) -> None:
        self.pipeline = pipeline
        self.folder = folder
        self._bound: dict[FrameRopes, Pipeline] = {}

    def for_frame(self, label: FrameLabel) -> Pipeline:
        """The pipeline told this frame's ropes (the folder's median nominal where the frame has none)."""
        told = FrameRopes.of([label])
        told = replace(told, nominal_diameter_mm=told.nominal_diameter_mm or self.folder.nominal_diameter_mm)
        if told not in self._bound:
            self._bound[told] = self._bind(told)
        return self._bound[told]

    def _bind(self, told: FrameRopes) -> Pipeline:
        geometry = self.pipeline.ropes
        if told.nominal_diameter_mm is not None:
            geometry = replace(geometry, nominal_diameter_mm=told.nominal_diameter_mm, reference_diameter_mm=told.nominal_diameter_mm)
        for name in ("strands", "lay_length_mm"):
            if getattr(told, name) is not None:
                geometry = replace(geometry, **{name: getattr(told, name)})
        if geometry == self.pipeline.ropes:
            return self.pipeline
        return replace(self.pipeline, ropes=geometry)


@contextmanager
def one_opencv_thread() -> Iterator[None]:
    """OpenCV on one thread while inside (times per frame are quoted for one core)."""
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        yield
    finally:
        cv2.setNumThreads(threads)


# ------------------------------------------------------------------------------------ running it


@dataclass(frozen=True)
class RopeReading:
    """What the pipeline made of one detected rope."""

    detection: RopeDetection
    distance_cm: float | None
    diameter_mm: float | None
    defect_kinds: frozenset[str]


@dataclass(frozen=True)
class FrameReading:
    """The pipeline's readings of one frame and the time each part took."""

    ropes: tuple[RopeReading, ...]
    recognition_ms: float
    """Finding the ropes and ranging every one."""
    defects_ms: float
    """Measuring every rope's diameter and running every defect detector on it."""


def read_frame(pipeline: Pipeline, frame: Frame, trust: TrustEnvelope) -> FrameReading:
    """Run the whole pipeline on one frame, timing recognition + distance apart from diameter + defects; a
    diameter reading too loose to gauge the rope by ``trust`` (the pipeline's) is no diameter, as in the host's profile."""
    start_s = time.perf_counter()
    detections = pipeline.find_ropes(frame, None)
    distances_cm = [pipeline.distance_cm(frame, detection, None) for detection in detections]
    ranged_s = time.perf_counter()
    readings = [pipeline.diameter_reading(frame, d, cm) for d, cm in zip(detections, distances_cm)]
    diameters_mm = [None if r is None or not trust.gauges(r) else r.value for r in readings]
    kinds = [frozenset(defect.kind for defect in pipeline.defects(frame, d, cm)) for d, cm in zip(detections, distances_cm)]
    done_s = time.perf_counter()
    ropes = tuple(RopeReading(*reading) for reading in zip(detections, distances_cm, diameters_mm, kinds))
    return FrameReading(ropes, 1000 * (ranged_s - start_s), 1000 * (done_s - ranged_s))


def match_ropes(truths: tuple[RopeTruth, ...], detections: list[RopeDetection]) -> list[tuple[int, int]]:
    """One-to-one (truth index, detection index) pairs, nearest centres first, each within its rope's tolerance.

    Every truth must have a ``center_x_px``."""
    if not truths or not detections:
        return []
    truth_px = np.array([truth.center_x_px for truth in truths], float)
    tolerance_px = np.array([_match_tolerance_px(truth) for truth in truths])
    detected_px = np.array([detection.center_x_px for detection in detections], float)
    offset_px = np.abs(truth_px[:, None] - detected_px[None, :])
    candidates = np.argwhere(offset_px <= tolerance_px[:, None])
    pairs: list[tuple[int, int]] = []
    taken_truths: set[int] = set()
    taken_detections: set[int] = set()
    for t, d in candidates[np.argsort(offset_px[candidates[:, 0], candidates[:, 1]], kind="stable")]:
        if t not in taken_truths and d not in taken_detections:
            pairs.append((int(t), int(d)))
            taken_truths.add(t)
            taken_detections.add(d)
    return pairs


def _match_tolerance_px(truth: RopeTruth) -> float:
    if truth.left_px is None or truth.right_px is None:
        return MATCH_MIN_PX
    return max(MATCH_MIN_PX, (truth.right_px - truth.left_px) / 2)


# ----------------------------------------------------------------------------------------- scoring


@dataclass
class _Counts:
    """True positives, false positives and false negatives of one yes/no question."""

    tp: int = 0
    fp: int = 0
    fn: int = 0

    def add(self, present: bool, predicted: bool) -> None:
        self.tp += present and predicted
        self.fp += predicted and not present
        self.fn += present and not predicted

    def precision(self) -> float | None:
        return _ratio(self.tp, self.tp + self.fp)

    def recall(self) -> float | None:
        return _ratio(self.tp, self.tp + self.fn)


@dataclass
class _Tally:
    """Everything the figures are computed from, gathered frame by frame."""

    undersize_pct: float
    frames: int = 0
    frames_without_rope: int = 0
    frames_unscored: int = 0
    detection: _Counts = field(default_factory=_Counts)
    position_hits: list[bool] = field(default_factory=list)
    distance_true_cm: list[float] = field(default_factory=list)
    distance_read_cm: list[float] = field(default_factory=list)
    distance_unanswered: int = 0
    diameter_error_pct: list[float] = field(default_factory=list)
    diameter_unanswered: int = 0
    defects: dict[str, _Counts] = field(default_factory=lambda: {kind: _Counts() for kind in DEFECT_KINDS})
    undersize_by_width: dict[str, _Counts] = field(default_factory=lambda: {name: _Counts() for name in UNDERSIZE_WIDTH_BUCKETS})
    recognition_ms: list[float] = field(default_factory=list)
    defects_ms: list[float] = field(default_factory=list)
    frame_level_frames: int = 0
    frame_rope: _Counts = field(default_factory=_Counts)
    frame_defects: dict[str, _Counts] = field(default_factory=lambda: {kind: _Counts() for kind in DEFECT_KINDS})


@dataclass(frozen=True)
class Evaluation:
    """The figures of DESIGN.md's ``eval --json`` and the counts behind them (for the table)."""

    figures: dict[str, Any]
    counts: dict[str, Any]


def evaluate(frames_dir: Path, pipeline: Pipeline, undersize_pct: float = 6.0) -> dict[str, Any]:
    """The ``eval --json`` figures of ``pipeline`` on a labelled-frames folder."""
    return evaluate_with_counts(frames_dir, pipeline, undersize_pct).figures


def evaluate_with_counts(frames_dir: Path, pipeline: Pipeline, undersize_pct: float = 6.0) -> Evaluation:
    """The figures and the counts behind them; raises ``FramesFolderError`` for a folder that cannot be read."""
    return evaluate_by(frames_dir, pipeline, lambda seq, label: [""], undersize_pct)[""]


def evaluate_by(frames_dir: Path, pipeline: Pipeline, groups: Callable[[int, FrameLabel], list[str]],
                undersize_pct: float = 6.0) -> dict[str, Evaluation]:
    """The figures of each group of frames, ``groups(seq, label)`` naming the groups a frame counts in (a
    benchmark breaks a sweep down by its conditions this way); raises ``FramesFolderError``."""
    labels = read_labels(frames_dir)
    camera = read_camera(frames_dir)
    pipelines = _FramePipelines(pipeline, FrameRopes.of(labels))
    trust = pipeline.trust()  # the plugins' options, not the frame's ropes, set it
    tallies: dict[str, _Tally] = {}
    with one_opencv_thread():
        for seq, label in enumerate(labels):
            image = read_image(frames_dir, label)
            frame = Frame(image, 0.0, seq, image_intrinsics(label.camera or camera, image, label.image))
            bound = pipelines.for_frame(label)
            reading = read_frame(bound, frame, trust)
            reference_mm = bound.ropes.reference_diameter_mm or bound.ropes.nominal_diameter_mm
            for group in groups(seq, label):
                _score_frame(tallies.setdefault(group, _Tally(undersize_pct)), label, frame, reading, reference_mm)
    return {group: Evaluation(_figures(tally, pipeline.name), _counts(tally)) for group, tally in tallies.items()}


def _score_frame(tally: _Tally, label: FrameLabel, frame: Frame, reading: FrameReading, nominal_mm: float | None) -> None:
    """Add one frame's detections, position class, distances, diameters, defects and times to the tally."""
    tally.frames += 1
    tally.frames_without_rope += label.ropes == ()
    tally.recognition_ms.append(reading.recognition_ms)
    tally.defects_ms.append(reading.defects_ms)
    _score_frame_level(tally, label, reading, nominal_mm)
    if label.position_class is not None:
        tally.position_hits.append(_read_position_class(reading, frame) == label.position_class)
    if not label.positions_known:
        tally.frames_unscored += 1
        return
    truths = label.ropes or ()
    pairs = match_ropes(truths, [rope.detection for rope in reading.ropes])
    matched = {t: reading.ropes[d] for t, d in pairs}
    tally.detection.tp += len(pairs)
    tally.detection.fp += len(reading.ropes) - len(pairs)
    tally.detection.fn += len(truths) - len(pairs)
    for t, truth in enumerate(truths):
        _score_rope(tally, truth, matched.get(t))
    matched_detections = {d for _t, d in pairs}
    for d, rope in enumerate(reading.ropes):
        if d not in matched_detections:
            for kind in _flagged_kinds(rope, nominal_mm, tally.undersize_pct):
                tally.defects[kind].add(present=False, predicted=True)


def _score_frame_level(tally: _Tally, label: FrameLabel, reading: FrameReading, nominal_mm: float | None) -> None:
    """Add whether the frame shows a rope, and each defect kind anywhere in it, against what was read."""
    if label.ropes is None:
        return
    tally.frame_level_frames += 1
    tally.frame_rope.add(bool(label.ropes), bool(reading.ropes))
    flagged = set().union(*(_flagged_kinds(rope, nominal_mm, tally.undersize_pct) for rope in reading.ropes))
    labelled = label.defect_kinds
    undersize = [_is_undersize(rope.diameter_mm, rope.nominal_diameter_mm, tally.undersize_pct) for rope in label.ropes]
    present: dict[str, bool | None] = {kind: None if labelled is None else kind in labelled for kind in COLOUR_AND_WIRE_KINDS}
    present["undersize"] = True if any(undersize) else (None if not label.ropes or None in undersize else False)
    for kind, there in present.items():
        if there is not None:
            tally.frame_defects[kind].add(there, kind in flagged)


def _score_rope(tally: _Tally, truth: RopeTruth, rope: RopeReading | None) -> None:
    """Add one labelled rope's distance, diameter and defects (``rope`` is its matched reading, or None)."""
    if rope is not None and truth.distance_cm is not None:
        if rope.distance_cm is None:
            tally.distance_unanswered += 1
        else:
            tally.distance_true_cm.append(truth.distance_cm)
            tally.distance_read_cm.append(rope.distance_cm)
    if rope is not None and truth.diameter_mm:
        if rope.diameter_mm is None:
            tally.diameter_unanswered += 1
        else:
            tally.diameter_error_pct.append(100 * abs(rope.diameter_mm - truth.diameter_mm) / truth.diameter_mm)
    flagged = set() if rope is None else _flagged_kinds(rope, truth.nominal_diameter_mm, tally.undersize_pct)
    present_kinds = _present_kinds(truth, tally.undersize_pct)
    for kind, present in present_kinds.items():
        if present is not None:
            tally.defects[kind].add(present, kind in flagged)
    if present_kinds["undersize"] is not None and truth.left_px is not None and truth.right_px is not None:
        bucket = UNDERSIZE_WIDTH_BUCKETS[sum(truth.right_px - truth.left_px >= edge for edge in UNDERSIZE_WIDTH_BUCKETS_PX)]
        tally.undersize_by_width[bucket].add(present_kinds["undersize"], "undersize" in flagged)


def _present_kinds(truth: RopeTruth, undersize_pct: float) -> dict[str, bool | None]:
    """Whether each defect kind is on the labelled rope (None where the label cannot tell)."""
    present: dict[str, bool | None] = {
        kind: None if truth.defect_kinds is None else kind in truth.defect_kinds for kind in COLOUR_AND_WIRE_KINDS
    }
    present["undersize"] = _is_undersize(truth.diameter_mm, truth.nominal_diameter_mm, undersize_pct)
    return present


def _flagged_kinds(rope: RopeReading, nominal_mm: float | None, undersize_pct: float) -> set[str]:
    """The defect kinds the pipeline reports on a rope, under-size judged from its diameter against ``nominal_mm``."""
    flagged = set(rope.defect_kinds) & set(COLOUR_AND_WIRE_KINDS)
    if _is_undersize(rope.diameter_mm, nominal_mm, undersize_pct):
        flagged.add("undersize")
    return flagged


def _is_undersize(diameter_mm: float | None, nominal_mm: float | None, undersize_pct: float) -> bool | None:
    if diameter_mm is None or nominal_mm is None:
        return None
    return diameter_mm < nominal_mm * (1 - undersize_pct / 100)


def _read_position_class(reading: FrameReading, frame: Frame) -> int | None:
    """The position class of the detection nearest the image centre, or None without a detection."""
    if not reading.ropes:
        return None
    nearest = min((rope.detection for rope in reading.ropes), key=lambda d: abs(d.center_x_px - frame.intrinsics.cx_px))
    if nearest.position_class is not None:
        return nearest.position_class
    return position_class(nearest.left_px, nearest.right_px, frame.intrinsics.width_px)


# ----------------------------------------------------------------------------------------- figures


def _figures(tally: _Tally, name: str) -> dict[str, Any]:
    """DESIGN.md's ``eval --json`` object (plus the two parts of the time per frame)."""
    total_ms = [a + b for a, b in zip(tally.recognition_ms, tally.defects_ms)]
    return {
        "frames": tally.frames,
        "pipeline": name,
        "ms_per_frame_median": _median(total_ms, 3),
        "ms_per_frame_recognition_median": _median(tally.recognition_ms, 3),
        "ms_per_frame_defects_median": _median(tally.defects_ms, 3),
        "detection": {"precision": tally.detection.precision(), "recall": tally.detection.recall()},
        "position_accuracy": _ratio(sum(tally.position_hits), len(tally.position_hits)),
        "distance_mae_cm": _mean_absolute_error(tally.distance_true_cm, tally.distance_read_cm),
        "distance_r2": _r_squared(tally.distance_true_cm, tally.distance_read_cm),
        "diameter_error_pct_median": _median(tally.diameter_error_pct, 3),
        "defects": {kind: {"precision": counts.precision(), "recall": counts.recall()} for kind, counts in tally.defects.items()},
        "frame_level": {
            "frames": tally.frame_level_frames,
            "rope_in_view": {"precision": tally.frame_rope.precision(), "recall": tally.frame_rope.recall()},
            "defects": {kind: {"precision": counts.precision(), "recall": counts.recall()} for kind, counts in tally.frame_defects.items()},
        },
    }


def _counts(tally: _Tally) -> dict[str, Any]:
    """How many frames, ropes and flags each figure rests on."""
    return {
        "frames_without_rope": tally.frames_without_rope,
        "frames_unscored": tally.frames_unscored,
        "detection": vars(tally.detection).copy(),
        "position_frames": len(tally.position_hits),
        "distance_ropes": len(tally.distance_true_cm),
        "distance_unanswered": tally.distance_unanswered,
        "diameter_ropes": len(tally.diameter_error_pct),
        "diameter_unanswered": tally.diameter_unanswered,
        "defects": {kind: {"labelled": c.tp + c.fn, "flagged": c.tp + c.fp} for kind, c in tally.defects.items()},
        "frame_level": {"rope_in_view": vars(tally.frame_rope).copy(),
                        "defects": {kind: {"labelled": c.tp + c.fn, "flagged": c.tp + c.fp} for kind, c in tally.frame_defects.items()}},
        "undersize_by_width_px": {name: {"precision": c.precision(), "recall": c.recall(), "labelled": c.tp + c.fn, "flagged": c.tp + c.fp}
                                  for name, c in tally.undersize_by_width.items()},
    }


def _ratio(part: int, whole: int) -> float | None:
    return round(part / whole, 4) if whole else None


def _median(values: list[float], digits: int) -> float | None:
    return round(statistics.median(values), digits) if values else None


def _mean_absolute_error(truth: list[float], read: list[float]) -> float | None:
    if not truth:
        return None
    return round(float(np.mean(np.abs(np.subtract(read, truth)))), 3)


def _r_squared(truth: list[float], read: list[float]) -> float | None:
    """1 - SS_res / SS_tot of the readings against the truth; None for fewer than two or constant truths."""
    y = np.asarray(truth, float)
    if y.size < 2 or np.ptp(y) == 0:
        return None
    residual = np.subtract(read, y)
    return round(1 - float(residual @ residual) / float(((y - y.mean()) ** 2).sum()), 4)


# ------------------------------------------------------------------------------------------- table


def format_table(evaluation: Evaluation) -> str:
    """The figures as the lines ``ropescout eval`` prints by default ("n/a" where not measurable)."""
    f, c = evaluation.figures, evaluation.counts
    det = c["detection"]
    lines = [
        f"{f['frames']} frames ({c['frames_without_rope']} without a rope, {c['frames_unscored']} without rope positions), pipeline {f['pipeline']}",
        f"  detection        precision {_show(f['detection']['precision'])}  recall {_show(f['detection']['recall'])}"
        f"   ({det['tp']} found, {det['fp']} false, {det['fn']} missed)",
        f"  position class   accuracy {_show(f['position_accuracy'])}   ({c['position_frames']} frames)",
        f"  distance         MAE {_show(f['distance_mae_cm'], ' cm')}  R^2 {_show(f['distance_r2'])}"
        f"   ({c['distance_ropes']} ropes; {c['distance_unanswered']} without an answer)",
        f"  diameter         median error {_show(f['diameter_error_pct_median'], ' %')}"
        f"   ({c['diameter_ropes']} ropes; {c['diameter_unanswered']} without an answer)",
        f"  defects          {'precision':>9}  {'recall':>6}  {'labelled':>8}  {'flagged':>7}",
    ]
    for kind, scores in f["defects"].items():
        counts = c["defects"][kind]
        lines.append(f"    {kind:<14} {_show(scores['precision']):>9}  {_show(scores['recall']):>6}  {counts['labelled']:>8}  {counts['flagged']:>7}")
        if kind == "undersize":
            lines.extend(f"      {bucket + ' px wide':<13}{_show(width['precision']):>9}  {_show(width['recall']):>6}  {width['labelled']:>8}  {width['flagged']:>7}"
                         for bucket, width in c["undersize_by_width_px"].items() if width["labelled"] or width["flagged"])
    frame_level, frame_counts = f["frame_level"], c["frame_level"]
    rope = frame_counts["rope_in_view"]
    lines.append(f"  frame level      {frame_level['frames']} frames with ropes labelled: rope in view precision "
                 f"{_show(frame_level['rope_in_view']['precision'])}  recall {_show(frame_level['rope_in_view']['recall'])}"
                 f"   ({rope['tp']} found, {rope['fp']} false, {rope['fn']} missed)")
    for kind, scores in frame_level["defects"].items():
        counts = frame_counts["defects"][kind]
        if counts["labelled"] or counts["flagged"]:
            lines.append(f"    {kind:<14} {_show(scores['precision']):>9}  {_show(scores['recall']):>6}  {counts['labelled']:>8}  {counts['flagged']:>7}")
    lines.append(
        f"  time per frame   median {_show(f['ms_per_frame_median'], ' ms')}: recognition + distance "
        f"{_show(f['ms_per_frame_recognition_median'], ' ms')}, diameter + defects {_show(f['ms_per_frame_defects_median'], ' ms')} (one core)"
    )
    return "\n".join(lines)


def _show(value: float | None, unit: str = "") -> str:
    return "n/a" if value is None else f"{value:.3f}{unit}"
