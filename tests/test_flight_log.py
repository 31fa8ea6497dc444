"""The flight folder: what is written while flying reads back, a killed flight's cut-off tail is tolerated,
and a wrong folder is refused with a clear message."""

from __future__ import annotations

import dataclasses
import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mission.record.records import DETECTIONS_FILE, VIDEO_FILE, FlightEvent, FlightFolderError, FlightSummary
from mission.record.recorder import FlightRecorder
from mission.record.recording import FlightRecording
from mission.types import CameraIntrinsics, Command, Frame, PerceptionResult, RopeConstruction, RopeDetection, Telemetry

CAMERA = CameraIntrinsics.ardrone_front()
MISSION_TEXT = "mission: test\nbuilding: {rope_length_m: 10}\nstages: [{name: takeoff}]\n"


def synthetic_image(seq: int) -> np.ndarray:
    """A smooth picture that differs per frame and survives JPEG well."""
    rows, cols = np.mgrid[0:CAMERA.height_px, 0:CAMERA.width_px]
    image = np.zeros((CAMERA.height_px, CAMERA.width_px, 3), np.uint8)
    image[..., 0] = (cols * 255 // CAMERA.width_px).astype(np.uint8)
    image[..., 1] = (rows * 255 // CAMERA.height_px).astype(np.uint8)
    image[..., 2] = (seq * 37) % 256
    image[100:140, 150 + seq:170 + seq] = 255  # a bright "rope" that moves with seq
    return image


def telemetry(t_s: float, height_m: float) -> Telemetry:
    return Telemetry(t_s, True, True, 0.0, 0.0, 0.1, 0.0, 0.0, -0.2, height_m, 0.9, 0.01)


def perception(seq: int, t_s: float) -> PerceptionResult:
    rope = RopeDetection(160.0 + seq, 155.0 + seq, 165.0 + seq, 0.9, (155 + seq, 0, 10, 240), index=1, position_class=3)
    return PerceptionResult(seq, t_s, (rope,), distance_cm=50.0, tracked=rope)


def record_flight(folder: Path, frames: int = 5, finish: bool = True) -> None:
    with FlightRecorder(folder, MISSION_TEXT) as recorder:
        for seq in range(frames):
            t_s = seq / 18
            frame = Frame(synthetic_image(seq), t_s, seq, CAMERA)
            recorder.record_frame(frame, telemetry(t_s, 0.1 * seq), perception(seq, t_s))
            recorder.record_tick(telemetry(t_s, 0.1 * seq), {"command": Command(down_m_s=-0.2)})
        recorder.record_tree(0.0, {"root": "RUNNING"}, "[-] root")
        recorder.record_event(0.2, "rope acquired")
        if finish:
            recorder.finish(FlightSummary("test", "complete", True, 12.5, 71.0, "mission complete", 0.4))


def test_a_flight_reads_back_as_written(tmp_path: Path) -> None:
    folder = tmp_path / "flight"
    record_flight(folder)
    recording = FlightRecording.open(folder)
    assert recording.mission_text == MISSION_TEXT
    assert recording.camera == CAMERA
    frames = list(recording.frames())
    assert [record["seq"] for record, _ in frames] == [0, 1, 2, 3, 4]
    for record, image in frames:
        assert np.abs(image.astype(int) - synthetic_image(record["seq"]).astype(int)).mean() < 3.0
    first = frames[0][0]
    assert first["height_m"] == 0.0 and first["distance_cm"] == 50.0 and first["tracked"] == 1
    assert first["battery_pct"] == pytest.approx(90.0)
    assert first["detections"][0] == {
        "index": 1, "center_x_px": 160.0, "left_px": 155.0, "right_px": 165.0, "score": 0.9,
        "box_px": [155, 0, 10, 240], "position_class": 3,
    }
    assert recording.events() == [FlightEvent(0.2, "rope acquired")]
    ticks = recording.telemetry()
    assert len(ticks) == 5 and ticks[1]["height_m"] == pytest.approx(0.1) and ticks[1]["command"]["down_m_s"] == -0.2
    assert recording.summary == FlightSummary("test", "complete", True, 12.5, 71.0, "mission complete", 0.4)
    assert json.loads((folder / "camera.json").read_text())["fx"] == pytest.approx(CAMERA.fx_px)


def test_flight_json_keeps_what_the_flight_measured_of_the_ropes_and_an_older_one_reads_without_it(tmp_path: Path) -> None:
    """The measured construction is told back to the flight's inspection from ``flight.json``, so it survives the
    round trip exactly; a folder written before the field was kept reads with none."""
    folder = tmp_path / "flight"
    record_flight(folder, frames=2)
    measured = RopeConstruction(8.1278123456789, 0.0123, None, None, None, 400)
    summary = json.loads((folder / "flight.json").read_text())
    (folder / "flight.json").write_text(json.dumps(summary | {"rope_construction": dataclasses.asdict(measured)}))
    assert FlightRecording.open(folder).summary.rope_construction == measured
    del summary["rope_construction"]
    (folder / "flight.json").write_text(json.dumps(summary))
    assert FlightRecording.open(folder).summary == FlightSummary("test", "complete", True, 12.5, 71.0, "mission complete", 0.4)
    (folder / "flight.json").write_text(json.dumps(summary | {"rope_construction": {"pitch": 8}}))
    with pytest.raises(FlightFolderError, match="flight.json lacks a field or has a malformed one"):
        FlightRecording.open(folder)


def test_a_killed_flight_keeps_its_complete_part(tmp_path: Path) -> None:
    folder = tmp_path / "flight"
    record_flight(folder, frames=5, finish=False)
    video = folder / VIDEO_FILE
    data = video.read_bytes()
    last_jpeg_start = data.rfind(b"\xff\xd8")
    video.write_bytes(data[: last_jpeg_start + (len(data) - last_jpeg_start) // 2])  # cut the last JPEG in half
    detections = folder / DETECTIONS_FILE
    text = detections.read_text()
    detections.write_text(text[: len(text) - 40])  # cut the last record mid-line
    recording = FlightRecording.open(folder)
    assert recording.summary is None
    assert [record["seq"] for record in recording.records] == [0, 1, 2, 3]
    assert [record["seq"] for record, _ in recording.frames()] == [0, 1, 2, 3]


def test_a_cut_off_last_jpeg_is_skipped_even_with_its_record(tmp_path: Path) -> None:
    folder = tmp_path / "flight"
    record_flight(folder, frames=3, finish=False)
    video = folder / VIDEO_FILE
    video.write_bytes(video.read_bytes()[:-10])
    assert [record["seq"] for record, _ in FlightRecording.open(folder).frames()] == [0, 1]


def test_a_flight_folder_is_never_overwritten(tmp_path: Path) -> None:
    folder = tmp_path / "flight"
    folder.mkdir()
    (folder / "old.txt").write_text("previous flight")
    with pytest.raises(FileExistsError, match="never overwritten"):
        FlightRecorder(folder, MISSION_TEXT)
    empty = tmp_path / "empty"
    empty.mkdir()
    FlightRecorder(empty, MISSION_TEXT).close()  # an empty folder is fine


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda f: (f / "mission.yaml").unlink(), "no mission.yaml"),
        (lambda f: (f / DETECTIONS_FILE).unlink(), f"no {DETECTIONS_FILE}"),
        (lambda f: (f / DETECTIONS_FILE).write_text('{"seq": 0}\n{"seq": 1, "t_s"\n{"seq": 2}\n'), f"{DETECTIONS_FILE}:2: damaged line"),
        (lambda f: (f / DETECTIONS_FILE).write_text('{"seq": 0}\n'), "record 1 lacks t_s"),
        (lambda f: (f / "camera.json").write_text("{"), "camera.json is damaged"),
        (lambda f: (f / "flight.json").write_text('{"mission": "x"}'), "flight.json lacks a field or has a malformed one"),
    ],
)
def test_a_damaged_folder_is_refused_in_one_line(tmp_path: Path, damage, message: str) -> None:
    folder = tmp_path / "flight"
    record_flight(folder, frames=2)
    damage(folder)
    with pytest.raises(FlightFolderError) as caught:
        FlightRecording.open(folder)
    text = str(caught.value)
    assert message in text and str(folder) in text and "\n" not in text


def test_a_file_or_missing_path_is_not_a_flight_folder(tmp_path: Path) -> None:
    with pytest.raises(FlightFolderError, match="no such flight folder"):
        FlightRecording.open(tmp_path / "nowhere")
    (tmp_path / "file").write_text("x")
    with pytest.raises(FlightFolderError, match="not a directory"):
        FlightRecording.open(tmp_path / "file")


KILLED_WRITER = """
import sys
from pathlib import Path
sys.path.insert(0, sys.argv[2])
from test_flight_log import CAMERA, MISSION_TEXT, perception, synthetic_image, telemetry
from mission.record.recorder import FlightRecorder
from mission.types import Frame
recorder = FlightRecorder(Path(sys.argv[1]), MISSION_TEXT)
seq = 0
while True:
    recorder.record_frame(Frame(synthetic_image(seq % 50), seq / 18, seq, CAMERA), telemetry(seq / 18, 0.01 * seq), perception(seq % 50, seq / 18))
    recorder.record_tick(telemetry(seq / 18, 0.01 * seq), {})
    seq += 1
    if seq == 20:
        print("ready", flush=True)
"""


def test_a_flight_killed_while_writing_reads_back(tmp_path: Path) -> None:
    folder = tmp_path / "flight"
    writer = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(folder), str(Path(__file__).parent)], stdout=subprocess.PIPE, text=True)
    try:
        assert writer.stdout is not None and writer.stdout.readline().strip() == "ready"
    finally:
        writer.send_signal(signal.SIGKILL)
        writer.wait()
    recording = FlightRecording.open(folder)
    assert recording.summary is None and len(recording.records) >= 20
    seqs = [record["seq"] for record, _image in recording.frames()]
    assert seqs[:20] == list(range(20)) and len(seqs) >= len(recording.records) - 1
