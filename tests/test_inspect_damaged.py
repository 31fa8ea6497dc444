"""Damaged flight folders given to ``ropescout inspect``: one clear line on stderr, exit 2, never a traceback;
a folder cut off by a kill (half a JPEG, half a line at the end) still makes a report."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from mission.tools.cli import main
from mission.record.records import DETECTIONS_FILE, EVENTS_FILE, MISSION_FILE, SUMMARY_FILE, VIDEO_FILE, FlightSummary
from mission.record.recorder import FlightRecorder
from mission.types import CameraIntrinsics, Frame, PerceptionResult, RopeDetection, Telemetry

CAMERA = CameraIntrinsics.ardrone_front()
MISSION_TEXT = "mission: damaged\nbuilding: {rope_length_m: 3}\nstages: [takeoff, land, inspect]\n"
FRAMES = 6


def record_flight(folder: Path) -> None:
    """A small finished flight: a bright vertical rope seen while climbing."""
    rope = RopeDetection(160.0, 155.0, 165.0, 0.9, (155, 0, 10, 240), index=0, position_class=3)
    with FlightRecorder(folder, MISSION_TEXT) as recorder:
        for seq in range(FRAMES):
            image = np.full((CAMERA.height_px, CAMERA.width_px, 3), 30, np.uint8)
            image[:, 155:165] = 220
            telemetry = Telemetry(seq / 18, True, True, 0.0, 0.0, 0.0, 0.0, 0.0, -0.2, 1.0 + 0.1 * seq, 0.9, 0.01)
            recorder.record_frame(Frame(image, seq / 18, seq, CAMERA), telemetry, PerceptionResult(seq, seq / 18, (rope,), 25.0, tracked=rope))
            recorder.record_tick(telemetry, {})
        recorder.record_event(0.1, "rope acquired")
        recorder.finish(FlightSummary("damaged", "complete", True, 20.0, 90.0, "mission complete", 1.5))


def inspect(folder: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """``ropescout inspect FOLDER`` in-process: exit code and stderr (an escaping exception fails the test)."""
    code = main(["inspect", str(folder)])
    return code, capsys.readouterr().err


def cut_video(folder: Path) -> None:
    data = (folder / VIDEO_FILE).read_bytes()
    (folder / VIDEO_FILE).write_bytes(data[: len(data) // 2])


def write(name: str, text: str | bytes) -> Callable[[Path], None]:
    def damage(folder: Path) -> None:
        path = folder / name
        path.write_bytes(text) if isinstance(text, bytes) else path.write_text(text)
    return damage


def record_lines(folder: Path, change: Callable[[dict], None]) -> None:
    """Rewrite every detections.jsonl record through ``change``."""
    path = folder / DETECTIONS_FILE
    records = [json.loads(line) for line in path.read_text().splitlines()]
    for record in records:
        change(record)
    path.write_text("".join(json.dumps(record) + "\n" for record in records))


DAMAGE = {
    "missing mission.yaml": (lambda f: (f / MISSION_FILE).unlink(), "no mission.yaml"),
    "garbage detections": (write(DETECTIONS_FILE, "garbage\n{not json\n" * 3), "damaged line"),
    "binary detections": (write(DETECTIONS_FILE, b"\x00\xff\xfe garbage \x89PNG\r\n\x1a\n" * 20), "damaged line"),
    "detections not objects": (write(DETECTIONS_FILE, "[1, 2]\n3\n"), "not an object"),
    "detections of the wrong type": (lambda f: record_lines(f, lambda r: r.update(height_m="high")), "height_m"),
    "detections list damaged": (lambda f: record_lines(f, lambda r: r.update(detections=[{"score": 1}])), "detections"),
    "damaged mission.yaml": (write(MISSION_FILE, "mission: [unclosed\n"), "mission.yaml:"),
    "mission.yaml not UTF-8": (write(MISSION_FILE, b"mission: \xff\xfe\n"), "mission.yaml"),
    "garbage camera.json": (write("camera.json", "{"), "camera.json"),
    "garbage flight.json": (write(SUMMARY_FILE, '["not", "a", "summary"]'), SUMMARY_FILE),
    "garbage events": (write(EVENTS_FILE, "{\n[]\n"), EVENTS_FILE),
    "events without text": (write(EVENTS_FILE, '{"t_s": 1.0}\n{"t_s": 2.0}\n'), EVENTS_FILE),
    "video is a folder": (lambda f: ((f / VIDEO_FILE).unlink(), (f / VIDEO_FILE).mkdir()), VIDEO_FILE),
}


@pytest.mark.parametrize("case", DAMAGE)
def test_a_damaged_flight_folder_is_one_clear_line(case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    damage, expected = DAMAGE[case]
    folder = tmp_path / "flight"
    record_flight(folder)
    damage(folder)
    code, err = inspect(folder, capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0] and "Traceback" not in err, err


@pytest.mark.parametrize("kind", ["missing", "a file", "empty folder"])
def test_what_is_not_a_flight_folder_is_one_clear_line(kind: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path / "flight"
    if kind == "a file":
        folder.write_text("not a folder")
    elif kind == "empty folder":
        folder.mkdir()
    code, err = inspect(folder, capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and str(folder) in err and "Traceback" not in err


def test_a_truncated_video_still_makes_a_report_of_what_is_left(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path / "flight"
    record_flight(folder)
    cut_video(folder)
    with (folder / DETECTIONS_FILE).open("a") as detections:
        detections.write('{"seq": 99, "t_s": 5.5, "vid')  # the half-written line a kill leaves
    code, err = inspect(folder, capsys)
    report = json.loads((folder / "report.json").read_text())
    assert code == 0 and err == ""
    assert 0 < report["coverage"]["inspected_m"] < 3


def test_the_real_command_line_says_one_line_and_exit_2(tmp_path: Path) -> None:
    folder = tmp_path / "flight"
    record_flight(folder)
    write(DETECTIONS_FILE, "garbage\n" * 3)(folder)
    done = subprocess.run([sys.executable, "-m", "mission", "inspect", str(folder)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines() == [f"ropescout: {folder / DETECTIONS_FILE}:1: damaged line: Expecting value"]
