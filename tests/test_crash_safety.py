"""Crash safety: a flight killed with SIGKILL mid-air leaves a folder that ``ropescout inspect`` turns into a
report of everything recorded (a half-written last line or frame is tolerated), and no run ever writes
into an existing flight folder."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mission.flight.executive import new_flight_dir
from mission.record.records import DETECTIONS_FILE, TELEMETRY_FILE, VIDEO_FILE
from mission.record.recorder import FlightRecorder
from mission.post_flight.report import KILLED_REASON

MISSION = """\
mission: killed
building: {rope_length_m: 8}
ropes: {count: 3}
stages: [takeoff, acquire_rope, track_up, land, inspect]
sim: {seed: 4}
"""
KILL_ABOVE_M = 1.5
WAIT_S = 120.0


def heights_m(telemetry: Path) -> list[float]:
    """The heights of the complete telemetry lines written so far."""
    if not telemetry.exists():
        return []
    heights = []
    for line in telemetry.read_text(encoding="utf-8", errors="replace").splitlines():
        try:
            heights.append(float(json.loads(line)["height_m"]))
        except (ValueError, KeyError, TypeError):
            continue  # the line being written
    return heights


def fly_until_mid_air(tmp_path: Path) -> Path:
    """Start ``python -m mission run`` and SIGKILL it once it is above KILL_ABOVE_M; its flight folder."""
    mission = tmp_path / "killed.yaml"
    mission.write_text(MISSION)
    out = tmp_path / "flights"
    flight = subprocess.Popen(
        [sys.executable, "-m", "mission", "run", str(mission), "--out", str(out), "--quiet"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )
    try:
        deadline = time.monotonic() + WAIT_S
        while time.monotonic() < deadline and flight.poll() is None:
            folders = list(out.glob("*/"))
            if folders and max(heights_m(folders[0] / TELEMETRY_FILE), default=0.0) > KILL_ABOVE_M:
                os.kill(flight.pid, signal.SIGKILL)
                flight.wait(timeout=30)
                return folders[0]
            time.sleep(0.02)
        pytest.fail(f"the flight never got above {KILL_ABOVE_M} m (exit {flight.poll()}): {flight.stderr.read().decode() if flight.stderr else ''}")
    finally:
        if flight.poll() is None:
            flight.kill()
            flight.wait()


@pytest.mark.slow
def test_a_flight_killed_mid_air_is_inspected_into_a_report(tmp_path: Path) -> None:
    folder = fly_until_mid_air(tmp_path)
    assert not (folder / "report.json").exists() and not (folder / "flight.json").exists()
    with (folder / DETECTIONS_FILE).open("a", encoding="utf-8") as detections:
        detections.write('{"seq": 100000, "t_s": 99.0, "video_')  # what a kill mid-write leaves
    with (folder / VIDEO_FILE).open("ab") as video:
        video.write(b"\xff\xd8\xff\xe0\x00\x10JFIF")  # and half a JPEG
    records = [json.loads(line) for line in (folder / DETECTIONS_FILE).read_text().splitlines()[:-1]]
    done = subprocess.run([sys.executable, "-m", "mission", "inspect", str(folder)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    report = json.loads((folder / "report.json").read_text())
    assert (folder / "report.html").is_file()
    assert report["outcome"] == "unsafe" and report["landed"] is False and report["landing_reason"] == KILLED_REASON
    assert report["flight_time_s"] == pytest.approx(records[-1]["t_s"] - records[0]["t_s"])
    if any(record["tracked"] is not None for record in records):
        seen_top_m = max(record["height_m"] for record in records if record["tracked"] is not None)
        assert report["coverage"]["inspected_m"] > 0
        assert max(hi for _lo, hi in report["coverage"]["spans_m"]) >= min(seen_top_m, 8.0) - 0.05


def test_new_flight_dir_never_names_an_existing_folder(tmp_path: Path) -> None:
    taken = []
    for _ in range(3):
        folder = new_flight_dir(tmp_path, "demo", "seed3")
        assert not folder.exists() and folder not in taken
        folder.mkdir()
        taken.append(folder)


def test_a_recorder_refuses_a_folder_that_is_not_empty(tmp_path: Path) -> None:
    old = tmp_path / "old-flight"
    old.mkdir()
    (old / TELEMETRY_FILE).write_text('{"height_m": 3.0}\n')
    with pytest.raises(FileExistsError, match="never overwritten"):
        FlightRecorder(old, "mission: x\n")
    assert (old / TELEMETRY_FILE).read_text() == '{"height_m": 3.0}\n'
    a_file = tmp_path / "a-file"
    a_file.write_text("keep me")
    with pytest.raises(FileExistsError):
        FlightRecorder(a_file, "mission: x\n")
    assert a_file.read_text() == "keep me"

