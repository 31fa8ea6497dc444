"""Scoring perception against labelled frames: matching, every figure on a hand-made folder, the paper set on
simulated frames, folders of real photographs with nothing labelled, and the command line."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from mission.tools.cli import main
from mission.tools.labelled_frames import RopeTruth
from mission.sim.dataset import Sweep, write_dataset
from mission.tools.evaluation import evaluate, evaluate_with_counts, evaluation_mission, match_ropes, pipeline_for_set
from mission.load.mission_file import Mission
from mission.host.pipeline import rope_geometry, Pipeline
from mission.host.manager import load_plugins
from mission.types import Defect, RopeDetection, position_class

DESIGN_KEYS = {"frames", "pipeline", "ms_per_frame_median", "detection", "position_accuracy", "distance_mae_cm",
               "distance_r2", "diameter_error_pct_median", "defects"}
TIMING_KEYS = {"ms_per_frame_recognition_median", "ms_per_frame_defects_median"}
FRAME_LEVEL_KEYS = {"frame_level"}
KINDS = {"rust", "rouge", "undersize", "broken_wire"}


def truth(center_px: float, half_px: float = 5.0, **fields: object) -> RopeTruth:
    values: dict = {"distance_cm": None, "diameter_mm": None, "nominal_diameter_mm": None, "defect_kinds": frozenset()}
    return RopeTruth(center_px, center_px - half_px, center_px + half_px, **(values | fields))


def detection(center_px: float, half_px: float = 5.0) -> RopeDetection:
    return RopeDetection(center_px, center_px - half_px, center_px + half_px, 1.0, (int(center_px - half_px), 0, 11, 240))


def write_folder(folder: Path, labels: list[dict], size: tuple[int, int] = (240, 320)) -> Path:
    """Random images with the given labels, no camera.json."""
    folder.mkdir()
    rng = np.random.default_rng(0)
    for label in labels:
        cv2.imwrite(str(folder / label["image"]), rng.integers(0, 255, size + (3,), dtype=np.uint8))
    (folder / "labels.jsonl").write_text("".join(json.dumps(label) + "\n" for label in labels))
    return folder


def test_detections_match_labelled_ropes_by_position_one_to_one_within_half_the_width() -> None:
    truths = (truth(50.0), truth(100.0, half_px=1.0), truth(200.0))
    found = [detection(203.0), detection(49.0), detection(51.5), detection(104.0), detection(250.0)]
    assert sorted(match_ropes(truths, found)) == [(0, 1), (2, 0)]  # 104 is 4 px off a 2 px-wide rope; 51.5 loses to 49
    assert match_ropes((), found) == [] and match_ropes(truths, []) == []


class FakeSet:
    """A plugin set whose answers are fixed per frame, to check each figure by hand."""

    detections = {0: [detection(201.0), detection(102.0), detection(50.0)], 1: [detection(150.0)], 2: []}
    diameters_mm = {201.0: 10.1, 102.0: 9.2, 50.0: 5.0, 150.0: None}
    kinds = {201.0: ["rouge"], 102.0: ["rust"], 50.0: ["rust"], 150.0: []}

    def __init__(self) -> None:
        self.nominals_seen: set[float] = set()

    def pipeline(self) -> Pipeline:
        base = Mission.model_validate({"mission": "fake", "building": {"rope_length_m": 10}, "stages": [{"name": "takeoff"}],
                                       "ropes": {"nominal_diameter_mm": 16, "spacing_mm": 60}})
        return Pipeline("fake", self.recognise, self.distance, self.diameter, [("fake", self.defects, None)], None, None, None,
                        ropes=rope_geometry(base.ropes))

    def recognise(self, frame, telemetry, ropes, options):
        return self.detections[frame.seq]

    def distance(self, frame, detection, telemetry, ropes, options):
        return 22.0

    def diameter(self, frame, detection, distance_cm, ropes, options, detections):
        return self.diameters_mm[detection.center_x_px]

    def defects(self, frame, detection, distance_cm, ropes, options, detections):
        self.nominals_seen.add(ropes.nominal_diameter_mm)
        return [[Defect(kind, 0.5) for kind in self.kinds[detection.center_x_px]]]


def test_every_figure_on_a_hand_made_folder(tmp_path: Path) -> None:
    rope = {"index": 0, "distance_cm": None, "diameter_mm": 10.0, "nominal_diameter_mm": 10.0, "defects": []}
    labels = [
        {"image": "a.png", "position_class": position_class(195, 205, 320), "ropes": [
            rope | {"center_x_px": 100.0, "left_px": 95.0, "right_px": 105.0, "distance_cm": 20.0, "diameter_mm": 9.0,
                    "defects": [{"kind": "rust", "box_px": [95, 10, 10, 50]}]},
            rope | {"index": 1, "center_x_px": 200.0, "left_px": 195.0, "right_px": 205.0, "distance_cm": 30.0}]},
        {"image": "b.png", "ropes": [], "position_class": None},
        {"image": "c.png", "position_class": position_class(155, 165, 320), "ropes": [
            rope | {"center_x_px": 160.0, "left_px": 155.0, "right_px": 165.0, "defects": [{"kind": "broken_wire", "box_px": None}]}]},
    ]
    fake = FakeSet()
    figures = evaluate(write_folder(tmp_path / "hand", labels), fake.pipeline())
    assert figures["frames"] == 3 and figures["pipeline"] == "fake"
    assert figures["detection"] == {"precision": 0.5, "recall": 0.6667}  # 2 found, 2 false (one on the empty frame), 1 missed
    assert figures["position_accuracy"] == 0.5  # frame a right, frame c has no detection
    assert figures["distance_mae_cm"] == 5.0 and figures["distance_r2"] == pytest.approx(1 - 68 / 50)
    assert figures["diameter_error_pct_median"] == pytest.approx((100 * 0.2 / 9 + 1.0) / 2, abs=1e-3)
    assert figures["defects"] == {
        "rust": {"precision": 0.5, "recall": 1.0},  # the false detection at 50 px reports rust
        "rouge": {"precision": 0.0, "recall": None},
        "undersize": {"precision": 0.5, "recall": 1.0},  # 9.2 mm < 9.4 mm on the thin rope; 5 mm on the false one
        "broken_wire": {"precision": None, "recall": 0.0},
    }
    assert fake.nominals_seen == {10.0}  # the detectors see the labelled ropes' nominal, not the mission's 16 mm


class WidthSet(FakeSet):
    """Reads a narrow thin rope thin, a wide thin rope nominal, and gives no diameter for a third."""

    detections = {0: [detection(100.0, half_px=3.0), detection(200.0, half_px=10.0)], 1: [detection(150.0)]}
    diameters_mm = {100.0: 9.0, 200.0: 9.9, 150.0: None}
    kinds = {100.0: [], 200.0: [], 150.0: []}


def test_under_size_is_split_by_the_labelled_width_and_ropes_without_a_diameter_are_counted(tmp_path: Path) -> None:
    rope = {"index": 0, "distance_cm": None, "nominal_diameter_mm": 10.0, "defects": []}
    labels = [
        {"image": "a.png", "position_class": None, "ropes": [
            rope | {"center_x_px": 100.0, "left_px": 97.0, "right_px": 103.0, "diameter_mm": 9.0},
            rope | {"index": 1, "center_x_px": 200.0, "left_px": 190.0, "right_px": 210.0, "diameter_mm": 9.0}]},
        {"image": "b.png", "position_class": None, "ropes": [
            rope | {"center_x_px": 150.0, "left_px": 145.0, "right_px": 155.0, "diameter_mm": 10.0}]},
    ]
    counts = evaluate_with_counts(write_folder(tmp_path / "widths", labels), WidthSet().pipeline()).counts
    assert counts["diameter_unanswered"] == 1 and counts["diameter_ropes"] == 2
    unseen = {"precision": None, "recall": None, "labelled": 0, "flagged": 0}
    assert counts["undersize_by_width_px"] == {
        "<8": {"precision": 1.0, "recall": 1.0, "labelled": 1, "flagged": 1},
        "8-12": unseen,  # the rope without a diameter is not thin, and not flagged
        "12-16": unseen,
        ">=16": {"precision": None, "recall": 0.0, "labelled": 1, "flagged": 0},
    }


class PhotoSet(FakeSet):
    """Answers for photographs without rope positions: a rope in frames 0 and 1 (wires on 0), one on the
    empty frame 2, none in frame 3; and what it was told of each frame's ropes."""

    detections = {0: [detection(120.0)], 1: [detection(160.0)], 2: [detection(60.0)], 3: []}
    diameters_mm = {120.0: None, 160.0: None, 60.0: None}
    kinds = {120.0: ["broken_wire"], 160.0: [], 60.0: ["broken_wire"]}

    def __init__(self) -> None:
        super().__init__()
        self.told: dict[int, object] = {}

    def recognise(self, frame, telemetry, ropes, options):
        self.told[frame.seq] = ropes
        return super().recognise(frame, telemetry, ropes, options)


def test_photographs_without_positions_are_scored_at_frame_level_and_told_their_construction(tmp_path: Path) -> None:
    unknown = {"index": 0, "center_x_px": None, "left_px": None, "right_px": None, "distance_cm": None,
               "diameter_mm": None, "nominal_diameter_mm": None}
    labels = [
        {"image": "a.png", "ropes": [unknown | {"defects": [{"kind": "broken_wire"}], "strands": 6, "lay_length_mm": 72.0}]},
        {"image": "b.png", "ropes": [unknown | {"defects": [{"kind": "broken_wire"}]}]},
        {"image": "c.png", "ropes": []},
        {"image": "d.png", "ropes": [unknown | {"defects": None}]},
    ]
    photos = PhotoSet()
    evaluation = evaluate_with_counts(write_folder(tmp_path / "photos", labels), photos.pipeline())
    figures, counts = evaluation.figures, evaluation.counts
    assert figures["detection"] == {"precision": 0.0, "recall": None}  # only the empty frame c has every rope's position
    level = figures["frame_level"]
    assert level["frames"] == 4
    assert level["rope_in_view"] == {"precision": 0.6667, "recall": 0.6667}  # a, b found; c false; d missed
    assert level["defects"]["broken_wire"] == {"precision": 0.5, "recall": 0.5}  # a right, b missed, c false; d unknown
    assert counts["frame_level"]["defects"]["broken_wire"] == {"labelled": 2, "flagged": 2}
    assert level["defects"]["rust"] == {"precision": None, "recall": None}  # d's defects are unknown; c shows no rust
    assert (photos.told[0].strands, photos.told[0].lay_length_mm) == (6, 72.0)
    # the fake mission states neither lay nor strands: its file defaults are not told
    assert (photos.told[1].strands, photos.told[1].lay_length_mm) == (None, None)


def test_a_mission_that_states_the_construction_tells_it_where_labels_do_not() -> None:
    stated = Mission.model_validate({"mission": "m", "building": {"rope_length_m": 10}, "stages": [{"name": "takeoff"}],
                                     "ropes": {"lay_length_mm": 80, "strands": 6}})
    silent = Mission.model_validate({"mission": "m", "building": {"rope_length_m": 10}, "stages": [{"name": "takeoff"}]})
    told = pipeline_for_set(load_plugins(), "paper", stated).ropes
    assert (told.lay_length_mm, told.strands, told.count, told.spacing_mm) == (80.0, 6, None, None)
    assert (pipeline_for_set(load_plugins(), "paper", silent).ropes.lay_length_mm, pipeline_for_set(load_plugins(), "paper", silent).ropes.strands) == (None, None)


@pytest.fixture(scope="module")
def simulated(tmp_path_factory) -> Path:
    mission = Mission.model_validate({"mission": "eval test", "building": {"rope_length_m": 12}, "stages": [{"name": "takeoff"}]})
    folder = tmp_path_factory.mktemp("sim") / "frames"
    write_dataset(mission, folder, 40, seed=0, sweep=replace(Sweep(), distance_cm=(15.0, 35.0), torch_factor=(0.9, 1.3)))
    return folder


def test_paper_set_on_simulated_frames_gives_sensible_figures(simulated: Path) -> None:
    figures = evaluate(simulated, pipeline_for_set(load_plugins(), "paper"))
    assert figures["frames"] == 40
    assert figures["detection"]["recall"] > 0.8 and figures["detection"]["precision"] > 0.9
    assert figures["position_accuracy"] > 0.7
    assert 0 < figures["distance_mae_cm"] < 10 and figures["diameter_error_pct_median"] is not None
    assert figures["defects"]["rust"]["precision"] > 0.8 and figures["defects"]["rouge"]["recall"] > 0.3
    assert figures["defects"]["broken_wire"] == {"precision": None, "recall": 0.0}  # the paper has no broken-wire detector
    assert 0 < figures["ms_per_frame_recognition_median"] < figures["ms_per_frame_median"]


def test_eval_json_prints_exactly_the_design_keys_and_the_table_by_default(simulated: Path, capsys) -> None:
    assert main(["eval", str(simulated), "--pipeline", "paper", "--json", "--undersize-pct", "10"]) == 0
    figures = json.loads(capsys.readouterr().out)
    assert set(figures) == DESIGN_KEYS | TIMING_KEYS | FRAME_LEVEL_KEYS and set(figures["defects"]) == KINDS
    assert set(figures["frame_level"]) == {"frames", "rope_in_view", "defects"} and set(figures["frame_level"]["defects"]) == KINDS
    assert all(set(scores) == {"precision", "recall"} for scores in figures["defects"].values())
    assert main(["eval", str(simulated), "--pipeline", "paper"]) == 0
    table = capsys.readouterr().out
    assert "40 frames" in table and "recall" in table and "broken_wire" in table


def test_eval_on_real_photos_with_only_nulls_prints_nulls(tmp_path: Path, capsys) -> None:
    unknown = {"index": None, "center_x_px": None, "left_px": None, "right_px": None, "distance_cm": None,
               "diameter_mm": None, "nominal_diameter_mm": None, "defects": None}
    labels = [{"image": "IMG_0001.jpg", "ropes": [unknown, unknown], "position_class": None},
              {"image": "IMG_0002.jpg", "ropes": [unknown]}, {"image": "IMG_0003.jpg"}]
    folder = write_folder(tmp_path / "photos", labels, size=(480, 640))
    assert main(["eval", str(folder), "--pipeline", "paper", "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    assert figures["frames"] == 3 and figures["ms_per_frame_median"] > 0
    assert figures["detection"] == {"precision": None, "recall": None}
    assert [figures[key] for key in ("position_accuracy", "distance_mae_cm", "distance_r2", "diameter_error_pct_median")] == [None] * 4
    assert all(scores == {"precision": None, "recall": None} for scores in figures["defects"].values())
    assert main(["eval", str(folder), "--pipeline", "paper"]) == 0
    assert "n/a" in capsys.readouterr().out


@pytest.mark.parametrize("content, message", [
    (None, "no labels.jsonl"),
    ('{"image": "a.png", "ropes": []}\nnot json\n', "labels.jsonl:2: not JSON"),
    ('{"image": "a.png", "ropes": [{"center_x_px": "left"}]}\n', "ropes[0].center_x_px: must be a number or null"),
    ('{"image": "a.png", "ropes": [{"strands": 6.5}]}\n', "ropes[0].strands: must be a whole number 3..12 or null"),
    ('{"image": "a.png", "ropes": [{"lay_length_mm": -60}]}\n', "ropes[0].lay_length_mm: must be positive or null"),
    ('{"image": "missing.png", "ropes": []}\n', "missing.png: missing or not an image"),
])
def test_eval_errors_are_one_line_and_exit_2(tmp_path: Path, capsys, content: str | None, message: str) -> None:
    folder = write_folder(tmp_path / "bad", [{"image": "a.png"}])
    if content is None:
        (folder / "labels.jsonl").unlink()
    else:
        (folder / "labels.jsonl").write_text(content)
    assert main(["eval", str(folder), "--pipeline", "paper"]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_evaluation_mission_puts_one_set_on_every_job_and_keeps_the_base_options() -> None:
    base = evaluation_mission("paper").model_copy(update={"pipeline": evaluation_mission("paper").pipeline.model_copy(
        update={"options": {"paper": {"distance_a": -5.0}}})})
    spec = evaluation_mission("other", base).pipeline
    assert (spec.recognition, spec.distance, spec.diameter, spec.defects) == ("other", "other", "other", ["other"])
    assert spec.options == {"paper": {"distance_a": -5.0}}
