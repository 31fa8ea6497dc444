"""Perception accuracy and speed: the ``paper`` baseline and the ``default`` set on the same fresh frames.

Generates labelled frames with ``mission.sim.dataset`` (the sweep of issue 3: 10-40 cm, 1-6 ropes of 8-16 mm,
tilt, blur, noise, JPEG, torch power, one frame in five without a rope, defects placed) from seeds that
were never used while tuning, scores both plugin sets with ``mission.tools.evaluation`` on one core, and
prints them side by side with the targets the default set must meet. Then does the same at 640x360.

    python benchmarks/perception.py [--frames 1000] [--frames-hd 300] [--seed 7301]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

from mission.sim.dataset import write_dataset
from mission.tools.evaluation import Evaluation, evaluate_with_counts, pipeline_for_set
from mission.load.mission_file import Mission
from mission.host.manager import load_plugins

PAPER_DISTANCE = {"distance_a": -5.751, "distance_b": 61.443}
"""The paper's distance model fitted to the simulator's torch (benchmarks/fit_paper_distance.py): a fair baseline."""
DEFECT_KINDS = ("undersize", "rust", "rouge", "broken_wire")
TARGETS: list[tuple[str, str, float, str]] = [
    ("detection precision", "detection.precision", 0.995, ">="),
    ("detection recall", "detection.recall", 0.995, ">="),
    ("position class accuracy", "position_accuracy", 0.99, ">="),
    ("distance MAE cm", "distance_mae_cm", 0.5, "<="),
    ("diameter error % (median)", "diameter_error_pct_median", 2.0, "<="),
    *[(f"{kind} {what}", f"defects.{kind}.{what}", 0.95 if kind != "broken_wire" else 0.9, ">=")
      for kind in DEFECT_KINDS for what in ("precision", "recall")],
    ("ms recognition + distance", "ms_per_frame_recognition_median", 2.0, "<="),
    ("ms diameter + defects", "ms_per_frame_defects_median", 5.0, "<="),
]


def benchmark_mission(width_px: int, height_px: int) -> Mission:
    """The paper's camera (or a larger one) and the mission file's default ropes' lay (``pipeline_for_set`` tells
    perception the lay and strands and each frame's labelled nominal diameter, never the count or spacing)."""
    return Mission.model_validate({
        "mission": "perception-benchmark",
        "building": {"rope_length_m": 12},
        "drone": {"camera": {"width_px": width_px, "height_px": height_px}},
        "stages": [{"name": "takeoff"}],
        "pipeline": {"options": {"paper": PAPER_DISTANCE}},
    })


def figure(figures: dict[str, Any], path: str) -> float | None:
    """A nested figure by dotted path."""
    value: Any = figures
    for key in path.split("."):
        value = value.get(key) if isinstance(value, dict) else None
    return value


def scored(mission: Mission, frames: int, seed: int) -> tuple[dict[str, Evaluation], float]:
    """Both sets' evaluations on one fresh folder of ``frames`` frames, and the seconds it all took."""
    start = time.perf_counter()
    pm = load_plugins()
    with tempfile.TemporaryDirectory(prefix="ropescout-bench-") as folder:
        write_dataset(mission, Path(folder), frames, seed)
        results = {name: evaluate_with_counts(Path(folder), pipeline_for_set(pm, name, mission)) for name in ("paper", "default")}
    return results, time.perf_counter() - start


def show(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3f}"


def short(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.2f}"


def print_table(title: str, results: dict[str, dict[str, Any]]) -> None:
    """The two sets side by side, with the target and whether the default set meets it."""
    print(title)
    print(f"  {'figure':<28}{'paper':>9}{'default':>9}   target   met")
    for label, path, target, sense in TARGETS:
        paper, default = figure(results["paper"], path), figure(results["default"], path)
        met = default is not None and (default >= target if sense == ">=" else default <= target)
        print(f"  {label:<28}{show(paper):>9}{show(default):>9}   {sense} {target:<5}  {'yes' if met else 'NO'}")
    print(f"  {'distance R^2':<28}{show(figure(results['paper'], 'distance_r2')):>9}{show(figure(results['default'], 'distance_r2')):>9}")


def print_undersize_by_width(evaluations: dict[str, Evaluation]) -> None:
    """Under-size precision / recall of both sets by the labelled rope's width, and the ropes left unmeasured:
    what the per-frame figure rests on (the same loss is fewer pixels on a narrower rope)."""
    print(f"  {'undersize by rope width':<28}{'paper':>11}{'default':>11}   labelled")
    paper, default = (evaluations[name].counts for name in ("paper", "default"))
    for bucket, scores in default["undersize_by_width_px"].items():
        cells = [f"{short(c['precision'])}/{short(c['recall'])}" for c in (paper["undersize_by_width_px"][bucket], scores)]
        print(f"    {bucket + ' px':<26}{cells[0]:>11}{cells[1]:>11}   {scores['labelled']:>8}")
    for name, counts in (("paper", paper), ("default", default)):
        measured, unanswered = counts["diameter_ropes"], counts["diameter_unanswered"]
        print(f"  {name} set: no diameter for {unanswered} of {measured + unanswered} matched ropes")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1000, help="frames at 320x240 (the paper's camera)")
    parser.add_argument("--frames-hd", type=int, default=300, help="frames at 640x360 (0: skip)")
    parser.add_argument("--seed", type=int, default=7301, help="sweep seed; the default was never used while tuning")
    args = parser.parse_args()
    for (width, height), frames in (((320, 240), args.frames), ((640, 360), args.frames_hd)):
        if frames <= 0:
            continue
        evaluations, seconds = scored(benchmark_mission(width, height), frames, args.seed)
        print_table(f"{width}x{height}, {frames} frames, seed {args.seed} ({seconds:.0f} s, one core)",
                    {name: evaluation.figures for name, evaluation in evaluations.items()})
        print_undersize_by_width(evaluations)
        print()


if __name__ == "__main__":
    main()
