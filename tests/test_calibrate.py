"""Calibrating the paper's distance model: exact recovery on synthetic bars, agreement with the benchmark's fit
on simulated frames, a snippet the mission file takes, and one-line errors."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from plugins.paper.calibrate import calibrate, options_snippet
from mission.tools.cli import main
from mission.sim.dataset import Sweep, write_dataset
from mission.tools.evaluation import pipeline_for_set
from mission.load.loader import load_mission_text
from mission.load.mission_file import Mission
from mission.host.pipeline import Pipeline
from mission.host.manager import load_plugins
from mission.host.catalogue import plugin_catalogue

TRUE_A, TRUE_B = -4.0, 50.0
BENCHMARK_A, BENCHMARK_B = -5.751, 61.443
"""benchmarks/fit_paper_distance.py on the simulator's default torch, one centred 10 mm rope."""
BAR_PX = (150, 162)


def bar_folder(folder: Path, white_rows: list[int]) -> Path:
    """Frames of one 12 px bar, white (255) over its top ``rows`` and grey (150) below, labelled with the
    distance the model a ln(x) + b gives for its 12 * rows white pixels."""
    folder.mkdir()
    lines = []
    for i, rows in enumerate(white_rows):
        image = np.zeros((240, 320, 3), np.uint8)
        image[:, BAR_PX[0]:BAR_PX[1]] = 150
        image[:rows, BAR_PX[0]:BAR_PX[1]] = 255
        cv2.imwrite(str(folder / f"{i}.png"), image)
        rope = {"index": 0, "center_x_px": 155.5, "left_px": 149.5, "right_px": 161.5, "diameter_mm": None,
                "nominal_diameter_mm": None, "defects": [], "distance_cm": TRUE_A * math.log(12 * rows) + TRUE_B}
        lines.append(json.dumps({"image": f"{i}.png", "ropes": [rope], "position_class": 3}))
    (folder / "labels.jsonl").write_text("\n".join(lines) + "\n")
    return folder


def test_recovers_a_and_b_exactly_from_synthetic_bars(tmp_path: Path) -> None:
    fit = calibrate(bar_folder(tmp_path / "bars", [20, 35, 60, 90, 140, 200, 240]), pipeline_for_set(load_plugins(), "paper"))
    assert fit.samples == 7 and fit.r2 == pytest.approx(1.0)
    assert fit.a == pytest.approx(TRUE_A, abs=1e-6) and fit.b == pytest.approx(TRUE_B, abs=1e-5)


def test_agrees_with_the_benchmark_fit_on_simulated_frames_at_the_default_torch(tmp_path: Path) -> None:
    mission = Mission.model_validate({"mission": "calibrate", "building": {"rope_length_m": 12}, "stages": [{"name": "takeoff"}]})
    fixed_torch = replace(Sweep(), rope_count=(1, 1), diameter_mm=(10.0, 10.0), yaw_deg=0.0, roll_deg=0.0, view_margin_frac=0.45,
                          blur_share=0.0, noise_levels=(0.02,), jpeg_quality=(80, 80), torch_factor=(1.0, 1.0),
                          absent_share=0.0, distractor_share=0.0, defect_share=0.0)
    write_dataset(mission, tmp_path / "sim", 60, seed=0, sweep=fixed_torch)
    fit = calibrate(tmp_path / "sim", pipeline_for_set(load_plugins(), "paper"))
    assert fit.samples == 60 and fit.r2 > 0.95
    assert fit.a == pytest.approx(BENCHMARK_A, abs=0.5) and fit.b == pytest.approx(BENCHMARK_B, abs=3.0)


def test_cli_prints_the_fit_and_a_snippet_the_mission_file_takes(tmp_path: Path, capsys) -> None:
    folder = bar_folder(tmp_path / "bars", [30, 80, 160, 240])
    assert main(["calibrate", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "a = -4.0000  b = 50.0000  R^2 = 1.0000" in out and "4 ropes" in out
    snippet = out[out.index("pipeline:"):]
    pm = load_plugins()
    mission_text = "mission: m\nbuilding: {rope_length_m: 10}\nstages: [takeoff]\n" + snippet
    mission = load_mission_text(mission_text, Path("m.yaml"), plugin_catalogue(pm)).mission
    options = Pipeline.from_mission(pm, mission).distance_options
    assert (options.distance_a, options.distance_b) == (-4.0, 50.0)
    assert yaml.safe_load(snippet) == yaml.safe_load(options_snippet(calibrate(folder, pipeline_for_set(pm, "paper"))))


@pytest.mark.parametrize("rope, message", [
    (None, "no labelled rope"),
    ({"center_x_px": 155.5, "left_px": 149.5, "right_px": 161.5, "distance_cm": None}, "no rope has both a center_x_px and a distance_cm"),
])
def test_folders_without_ropes_or_distances_are_one_line_errors(tmp_path: Path, capsys, rope: dict | None, message: str) -> None:
    folder = bar_folder(tmp_path / "bars", [60, 120])
    ropes = [] if rope is None else [rope]
    (folder / "labels.jsonl").write_text("".join(json.dumps({"image": f"{i}.png", "ropes": ropes}) + "\n" for i in range(2)))
    assert main(["calibrate", str(folder)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
