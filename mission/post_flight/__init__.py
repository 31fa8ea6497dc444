"""Post-flight: the inspection of a recorded flight and its report."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from mission.load.mission_file import Mission
from mission.post_flight.inspection import InspectionPlugins, inspect_flight
from mission.post_flight.report import RecordFacts, started_at_of, write_report
from mission.record.recording import FlightRecording


def inspect_and_report(
    flight_dir: Path, out_dir: Path, mission: Mission, plugins: InspectionPlugins, facts: RecordFacts | None = None,
    progress: Callable[[int, int], None] | None = None, history_dir: Path | None = None,
) -> dict[str, Any]:
    """Post-flight inspection of a recorded flight, written as report.json and report.html in ``out_dir``; compared
    with the earlier inspections of the same lift in ``history_dir`` (None: with none); ``progress(frames done,
    frames in all)`` is called as the recording is read."""
    recording = FlightRecording.open(flight_dir)
    inspection = inspect_flight(recording, mission, plugins, progress)
    facts = facts or RecordFacts(started_at_of(flight_dir))
    return write_report(out_dir, mission, recording.summary, inspection, recording.events(), recording, facts, history_dir)
