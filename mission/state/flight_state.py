"""Facts about the flight so far, each with one owner: the failsafes, the stages and the report read them."""

from __future__ import annotations

from dataclasses import dataclass



@dataclass
class FlightState:
    """Facts about the flight so far that the failsafes, the stages and the report all need."""

    takeoff_time_s: float | None = None
    rope_last_seen_s: float | None = None
    landing_reason: str | None = None
    mission_complete: bool = False
    max_height_m: float = 0.0
    stop_requested: str | None = None
    """Set by the executive when the operator asks the flight to end (Ctrl-C, SIGTERM): what they sent."""
