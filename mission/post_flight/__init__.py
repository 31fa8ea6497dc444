"""Post-flight: the inspection of a recorded flight and its report."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mission.load.mission_file import Mission
from mission.post_flight.inspection import InspectionPlugins, inspect_flight
from mission.post_flight.report import write_report
from mission.record.recording import FlightRecording


def inspect_and_report(flight_dir: Path, out_dir: Path, mission: Mission, plugins: InspectionPlugins) -> dict[str, Any]:
    """Post-flight inspection of a recorded flight, written as report.json and report.html in ``out_dir``."""
    recording = FlightRecording.open(flight_dir)
    inspection = inspect_flight(recording, mission, plugins)
    return write_report(out_dir, mission, recording.summary, inspection, recording.events())
