"""Perception accuracy and speed: the ``paper`` baseline and the ``default`` set on the same fresh frames.

1. The standard sweep (issue 3: 10-40 cm, 1-6 ropes of 8-16 mm, tilt, blur, noise, JPEG, torch power, one
   frame in five without a rope, defects placed) at 320x240.
2. The randomised sweep (``ropescout dataset --randomise``: field of view, construction, rope width 4-200 px,
   surface, torch or ambient light, dark/grey/cluttered backdrop, the camera's response), at 320x240 and at
   1280x720, with the figures broken down by condition.
3. Time per frame in flight: a rendered climb past the demo's ropes at 18 fps, its frames in sequence with
   telemetry (the default set tracks the ropes from frame to frame), at 320x240 and 1280x720, CPU time of
   one core per frame (median), the paper set's beside it.
4. The real photographs of ``../shared/real-rope/frames`` when present, scored at frame level as ``eval`` does
   (a rope in view; broken wires where labelled), and crops of their backdrop, which must show no rope.

Tuning has used seeds 11, 1001, 7301 (the default here), 31337 and 99101, 52817's 1280x720 frames, and the
photographs themselves (there are no others to hold back): give ``--seed`` one of your own for figures nobody
tuned to (the README quotes 52817 at 320x240, 60601 and 70707).

    python benchmarks/perception.py [--frames 1000] [--frames-hd 300] [--flight-frames 360] [--seed 7301] [--photos DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from mission.host.manager import load_plugins
from mission.host.pipeline import Pipeline
from mission.load.mission_file import Mission
from mission.sim.dataset import RANDOMISED, SWEEP_FILE, Sweep, camera_intrinsics, write_dataset
from mission.sim.render import Pose, render_view
from mission.sim.scene import Scene
from mission.sim.settings import SimSettings
from mission.tools.evaluation import Evaluation, evaluate_by, evaluate_with_counts, one_opencv_thread, pipeline_for_set
from mission.tools.labelled_frames import FrameLabel
from mission.types import Frame, Telemetry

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
]
CONDITIONS = ("light", "surface", "backdrop", "width", "distance", "blur", "jpeg")
"""What the randomised figures are broken down by (``sweep.jsonl``'s conditions, widths and distances bucketed)."""
WIDTH_BUCKETS_PX = (8, 16, 40, 100)
DISTANCE_BUCKETS_CM = (10, 25, 50)
REAL_PHOTOS = Path(__file__).resolve().parents[1].parent / "shared" / "real-rope" / "frames"
"""Where the photographs are beside a checkout in /work (``--photos`` for anywhere else)."""
BACKDROP_CROPS = [(248, y, 72, 54) for y in (0, 93, 186)]
"""(x, y, w, h) windows of each photograph that show only its backdrop (the rope reaches at most column 229)."""


def benchmark_mission(width_px: int, height_px: int) -> Mission:
    """The paper's camera (or a larger one); the lay and strands are each frame's labels', never the mission's."""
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


def show(value: float | None, digits: int = 3) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


# ------------------------------------------------------------------------------------ accuracy


def scored(mission: Mission, frames: int, seed: int, sweep: Sweep, groups: Callable[[dict[str, Any]], list[str]]
           ) -> tuple[dict[str, dict[str, Evaluation]], float]:
    """Both sets' evaluations, by group of frames (``groups`` of each frame's conditions), on one fresh folder."""
    start = time.perf_counter()
    pm = load_plugins()
    with tempfile.TemporaryDirectory(prefix="ropescout-bench-") as folder:
        write_dataset(mission, Path(folder), frames, seed, sweep)
        conditions = [json.loads(line) for line in (Path(folder) / SWEEP_FILE).read_text().splitlines()]

        def grouped(seq: int, label: FrameLabel) -> list[str]:
            return groups(conditions[seq])

        results = {name: evaluate_by(Path(folder), pipeline_for_set(pm, name, mission), grouped) for name in ("paper", "default")}
    return results, time.perf_counter() - start


def condition_groups(conditions: dict[str, Any]) -> list[str]:
    """All frames, and the frame's group under each of ``CONDITIONS`` (rope-absent frames count in all)."""
    width, distance = conditions.get("width_px"), conditions.get("distance_cm")
    values = {
        "light": conditions.get("light"), "surface": conditions.get("surface"), "backdrop": conditions.get("backdrop"),
        "width": None if width is None else _bucket(width, WIDTH_BUCKETS_PX, "px"),
        "distance": None if distance is None or conditions["content"] != "ropes" else _bucket(distance, DISTANCE_BUCKETS_CM, "cm"),
        "blur": "motion blur" if conditions.get("blur_px") else "sharp",
        "jpeg": "raw" if conditions.get("jpeg_quality") is None else ("JPEG < 60" if conditions["jpeg_quality"] < 60 else "JPEG >= 60"),
    }
    return ["all"] + [f"{key}: {value}" for key, value in values.items() if value is not None]


def _bucket(value: float, edges: tuple[float, ...], unit: str) -> str:
    for low, high in zip((0.0,) + edges, edges):
        if value < high:
            return f"{low:g}-{high:g} {unit}" if low else f"< {high:g} {unit}"
    return f">= {edges[-1]:g} {unit}"


def print_table(title: str, results: dict[str, dict[str, Evaluation]]) -> None:
    """The two sets' figures on all frames side by side, with the target and whether the default set meets it."""
    paper, default = (results[name]["all"].figures for name in ("paper", "default"))
    print(title)
    print(f"  {'figure':<28}{'paper':>9}{'default':>9}   target   met")
    for label, path, target, sense in TARGETS:
        p, d = figure(paper, path), figure(default, path)
        met = d is not None and (d >= target if sense == ">=" else d <= target)
        print(f"  {label:<28}{show(p):>9}{show(d):>9}   {sense} {target:<5}  {'yes' if met else 'NO'}")
    print(f"  {'distance R^2':<28}{show(figure(paper, 'distance_r2')):>9}{show(figure(default, 'distance_r2')):>9}")
    counts = results["default"]["all"].counts
    print(f"  default set: no diameter for {counts['diameter_unanswered']} of {counts['diameter_ropes'] + counts['diameter_unanswered']} matched ropes")


def print_conditions(results: dict[str, dict[str, Evaluation]]) -> None:
    """Detection, distance and diameter of both sets per condition (paper / default)."""
    print(f"  {'condition':<24}{'frames':>7}  {'detection P/R':>23}  {'distance MAE cm':>17}  {'diameter err %':>16}")
    for group in sorted(g for g in results["default"] if g != "all"):
        p, d = results["paper"][group].figures, results["default"][group].figures
        detection = f"{show(p['detection']['precision'], 2)}/{show(p['detection']['recall'], 2)} | " \
                    f"{show(d['detection']['precision'], 2)}/{show(d['detection']['recall'], 2)}"
        distance = f"{show(p['distance_mae_cm'], 1)} | {show(d['distance_mae_cm'], 2)}"
        diameter = f"{show(p['diameter_error_pct_median'], 1)} | {show(d['diameter_error_pct_median'], 2)}"
        print(f"  {group:<24}{d['frames']:>7}  {detection:>23}  {distance:>17}  {diameter:>16}")


# --------------------------------------------------------------------------------------- speed


def flight_frames(mission: Mission, count: int, seed: int) -> Iterator[tuple[Frame, Telemetry]]:
    """A climb past the mission's ropes at 0.3 m/s and 18 fps, swaying a few centimetres and degrees as a
    hovering drone does, each frame with the telemetry a drone would send with it (JPEG 80, noise 1 %)."""
    scene = Scene.from_mission(mission, seed)
    intrinsics = camera_intrinsics(mission.drone.camera)
    rng = np.random.default_rng(seed)
    lighting = SimSettings.of(mission).lighting
    for seq in range(count):
        t_s = seq / 18.0
        roll_rad = math.radians(3.0) * math.sin(0.9 * t_s)
        x_m = 0.03 * math.sin(0.5 * t_s)
        distance_m = 0.25 + 0.03 * math.sin(0.3 * t_s)
        height_m = 1.0 + 0.3 * t_s
        pose = Pose(x_m, scene.rope_y_m - distance_m, height_m, math.radians(1.5) * math.sin(0.4 * t_s), roll_rad)
        image = render_view(scene, pose, intrinsics, lighting, rng, 0.01, 80)
        telemetry = Telemetry(t_s, True, True, roll_rad, 0.0, pose.yaw_rad, 0.0, 0.0, -0.3, height_m, 0.9, 0.0)
        yield Frame(image, t_s, seq, intrinsics), telemetry


def flight_times_ms(pipeline: Pipeline, frames: list[tuple[Frame, Telemetry]], with_telemetry: bool) -> tuple[float, float]:
    """Median CPU ms per frame of recognition + distance of every rope found, and of diameter + defects of each."""
    recognition, defects = [], []
    with one_opencv_thread():
        for frame, telemetry in frames:
            frame = Frame(frame.image, frame.time_s, frame.seq, frame.intrinsics)  # no analysis left from another run
            given = telemetry if with_telemetry else None
            start = time.thread_time()
            found = pipeline.find_ropes(frame, given)
            ranges = [pipeline.distance_cm(frame, detection, given) for detection in found]
            ranged = time.thread_time()
            for detection, distance_cm in zip(found, ranges):
                pipeline.diameter_mm(frame, detection, distance_cm)
                pipeline.defects(frame, detection, distance_cm)
            done = time.thread_time()
            recognition.append(1000 * (ranged - start))
            defects.append(1000 * (done - ranged))
    return statistics.median(recognition), statistics.median(defects)


def print_flight_times(mission: Mission, count: int, seed: int) -> None:
    """Per-frame CPU time in flight of both sets, on the same frames."""
    pm = load_plugins()
    frames = list(flight_frames(mission, count, seed))
    default = pipeline_for_set(pm, "default", mission)
    paper = pipeline_for_set(pm, "paper", mission)
    rows = [("default, in flight (tracked)", flight_times_ms(default, frames, True)),
            ("default, frames alone", flight_times_ms(default, frames, False)),
            ("paper", flight_times_ms(paper, frames, True))]
    camera = mission.drone.camera
    print(f"  {camera.width_px}x{camera.height_px}, {count} frames of a climb (median CPU ms per frame, one core)")
    for name, (recognition, defects) in rows:
        print(f"    {name:<30} recognition + distance {recognition:7.2f}   diameter + defects {defects:7.2f}   all {recognition + defects:7.2f}")
    base = rows[2][1][0]
    print(f"    tracked / paper, recognition + distance: {rows[0][1][0] / base:.2f}")


# -------------------------------------------------------------------------------- photographs


def print_real_photographs(folder: Path) -> None:
    """Both sets on the real photographs at frame level (``eval``'s figures: a rope in view, and broken wires
    where the labels say), and rope finding on crops of their backdrop, which show none."""
    labels = [json.loads(line) for line in (folder / "labels.jsonl").read_text().splitlines() if line.strip()]
    images = [cv2.imread(str(folder / label["image"])) for label in labels]
    crops = [cv2.resize(image[y : y + h, x : x + w], (320, 240), interpolation=cv2.INTER_CUBIC)
             for image in images for x, y, w, h in BACKDROP_CROPS]
    pm = load_plugins()
    mission = benchmark_mission(320, 240)
    camera = camera_intrinsics(mission.drone.camera)
    print(f"  {len(images)} photographs, {len(crops)} crops of their backdrop without a rope")
    for name in ("paper", "default"):
        pipeline = pipeline_for_set(pm, name, mission)
        with one_opencv_thread():
            evaluation = evaluate_with_counts(folder, pipeline)
            false = sum(bool(pipeline.find_ropes(Frame(crop, 0.0, i, camera), None)) for i, crop in enumerate(crops))
        level, counts = evaluation.figures["frame_level"], evaluation.counts["frame_level"]
        rope, wires = counts["rope_in_view"], counts["defects"]["broken_wire"]
        print(f"    {name:<8} rope in view P {show(level['rope_in_view']['precision'])} R {show(level['rope_in_view']['recall'])} "
              f"({rope['tp']} found, {rope['fn']} missed of {rope['tp'] + rope['fn']}); a rope in {false}/{len(crops)} backdrop crops; "
              f"broken wires P {show(level['defects']['broken_wire']['precision'])} R {show(level['defects']['broken_wire']['recall'])} "
              f"({wires['labelled']} frames labelled, {wires['flagged']} flagged); "
              f"median wall ms per frame (eval's timer; the machine's load is in it) {show(evaluation.figures['ms_per_frame_recognition_median'], 1)} "
              f"recognition + distance, {show(evaluation.figures['ms_per_frame_defects_median'], 1)} diameter + defects")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1000, help="frames of each sweep at 320x240")
    parser.add_argument("--frames-hd", type=int, default=300, help="randomised frames at 1280x720 (0: skip)")
    parser.add_argument("--flight-frames", type=int, default=360, help="frames of the timed climb (0: skip)")
    parser.add_argument("--seed", type=int, default=7301, help="sweep seed (7301 was used while tuning: give one of your own)")
    parser.add_argument("--photos", type=Path, default=REAL_PHOTOS, help="labelled-frames folder of real photographs (skipped if absent)")
    args = parser.parse_args()
    runs = [("standard sweep", (320, 240), args.frames, Sweep()), ("randomised sweep", (320, 240), args.frames, RANDOMISED),
            ("randomised sweep", (1280, 720), args.frames_hd, RANDOMISED)]
    for title, (width, height), frames, sweep in runs:
        if frames <= 0:
            continue
        results, seconds = scored(benchmark_mission(width, height), frames, args.seed, sweep,
                                  condition_groups if sweep.looks is not None else (lambda conditions: ["all"]))
        print_table(f"{title}, {width}x{height}, {frames} frames, seed {args.seed} ({seconds:.0f} s)", results)
        if sweep.looks is not None:
            print_conditions(results)
        print()
    if args.flight_frames > 0:
        print("time per frame in flight")
        demo = _demo_mission()
        for width, height in ((320, 240), (1280, 720)):
            camera = demo.drone.camera.model_copy(update={"width_px": width, "height_px": height})
            print_flight_times(demo.model_copy(update={"drone": demo.drone.model_copy(update={"camera": camera})}), args.flight_frames, args.seed)
        print()
    if args.photos.is_dir():
        print(f"real photographs ({args.photos})")
        print_real_photographs(args.photos)
    else:
        print(f"real photographs: {args.photos} is not a folder, skipped")


def _demo_mission() -> Mission:
    """The demo's ropes (four 10 mm ropes 45 mm apart, lay 65 mm) and camera."""
    from mission.load.loader import load_mission_text

    path = Path(__file__).resolve().parents[1] / "missions" / "demo.yaml"
    return load_mission_text(path.read_text(), path).mission


if __name__ == "__main__":
    main()
