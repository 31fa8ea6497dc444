"""Fit the paper's distance model y_cm = a ln(x) + b to the simulator's torch.

Renders a single 10 mm rope straight ahead at 10..40 cm with the mission's default lighting, noise and
JPEG quality, counts the white pixels of the detected rope's column band (the paper's x) and fits a and b
by least squares of y on ln x. Prints a, b and R^2 beside the paper's (-3.0857, 38.591, R^2 0.9758).

    python benchmarks/fit_paper_distance.py [--step-cm 1] [--heights 3]
"""

from __future__ import annotations

import argparse

import numpy as np

from mission.load.mission_file import Mission
from mission.sim.render import Pose, render_view, rope_truth_in_view
from mission.sim.scene import Scene
from mission.sim.settings import SimSettings
from mission.types import CameraIntrinsics, Frame
from plugins.paper.distance import rope_white_count_px
from plugins.paper.options import PaperOptions
from plugins.paper.recognition import recognise_ropes

PAPER_R2 = 0.9758


def single_rope_mission() -> Mission:
    """One 10 mm rope, default lighting, noise and JPEG quality."""
    return Mission.model_validate(
        {"mission": "fit-distance", "building": {"rope_length_m": 12}, "stages": [{"name": "takeoff"}], "ropes": {"count": 1, "nominal_diameter_mm": 10}}
    )


def samples(step_cm: float, heights: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(white-pixel count, true distance in cm) of the centred rope for each rendered frame."""
    mission = single_rope_mission()
    scene = Scene.from_mission(mission)
    intrinsics = CameraIntrinsics.ardrone_front()
    options = PaperOptions()
    rng = np.random.default_rng(seed)
    rope_y_m = mission.building.shaft.depth_m / 2
    counts, truths = [], []
    for distance_cm in np.arange(10.0, 40.0 + 1e-9, step_cm):
        for z_m in np.linspace(1.0, 3.0, heights):
            pose = Pose(0.0, rope_y_m - distance_cm / 100, float(z_m), 0.0)
            image = render_view(scene, pose, intrinsics, SimSettings.of(mission).lighting, rng=rng, noise=SimSettings.of(mission).camera_noise, jpeg_quality=SimSettings.of(mission).jpeg_quality)
            truth = rope_truth_in_view(scene, pose, intrinsics)
            frame = Frame(image, 0.0, 0, intrinsics)
            found = recognise_ropes(frame, options)
            if not found or not truth:
                continue
            detection = min(found, key=lambda d: abs(d.center_x_px - truth[0]["center_x_px"]))
            white_px = rope_white_count_px(frame, detection, options.white_threshold)
            if white_px > 0:
                counts.append(white_px)
                truths.append(truth[0]["distance_cm"])
    return np.array(counts, float), np.array(truths, float)


def fit_log_model(white_px: np.ndarray, distance_cm: np.ndarray) -> tuple[float, float, float]:
    """Least-squares a, b of distance = a ln(white) + b, and the fit's R^2."""
    ln_x = np.log(white_px)
    a, b = np.polyfit(ln_x, distance_cm, 1)
    residual = distance_cm - (a * ln_x + b)
    r2 = 1 - float(residual @ residual) / float(((distance_cm - distance_cm.mean()) ** 2).sum())
    return float(a), float(b), r2


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--step-cm", type=float, default=1.0)
    parser.add_argument("--heights", type=int, default=3, help="camera heights per distance")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    white_px, distance_cm = samples(args.step_cm, args.heights, args.seed)
    a, b, r2 = fit_log_model(white_px, distance_cm)
    print(f"frames used: {white_px.size}")
    print(f"fitted: a = {a:.4f}  b = {b:.3f}  R^2 = {r2:.4f}")
    print(f"paper:  a = -3.0857  b = 38.591  R^2 = {PAPER_R2}")


if __name__ == "__main__":
    main()
