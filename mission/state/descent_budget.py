"""What a descent from the present height costs in charge and in flight time, budgeted with the measured drain
and the mission's margin: the return failsafe asks it at the fastest descent, a slow filming descent at its own."""

from __future__ import annotations

from mission.load.mission_file import Mission
from mission.state.drain import DrainEstimator

LANDING_TIME_S = 5.0
"""Time from the hand-over height to the ground, added to every descent estimate."""


def descent_time_s(height_m: float, descent_m_s: float) -> float:
    """Time to come down from ``height_m`` and land."""
    return max(height_m, 0.0) / descent_m_s + LANDING_TIME_S


class DescentBudget:
    """Whether the charge left and the flight budget still cover a descent from here, at a given speed."""

    def __init__(self, mission: Mission, drain: DrainEstimator) -> None:
        self.mission = mission
        self.drain = drain

    def descent_s(self, height_m: float, descent_m_s: float) -> float:
        """The descent's time with the mission's margin (``safety.descent_margin``)."""
        return descent_time_s(height_m, descent_m_s) * self.mission.safety.descent_margin

    def charge_needed(self, height_m: float, descent_m_s: float) -> float:
        """Charge (a fraction) the descent takes at the measured drain, plus the reserve it must leave."""
        return self.drain.per_s() * self.descent_s(height_m, descent_m_s) + self.mission.drone.battery.reserve_pct / 100

    def shortfall(self, height_m: float, battery_fraction: float, flown_s: float, descent_m_s: float) -> str | None:
        """Why a descent from ``height_m`` at ``descent_m_s`` is no longer covered, or None while it is."""
        needed = self.charge_needed(height_m, descent_m_s)
        if battery_fraction <= needed:
            return f"battery low: {100 * battery_fraction:.1f}% left, descent needs {100 * needed:.1f}%"
        budget_s, descent_s = 60 * self.mission.drone.flight_budget_min, self.descent_s(height_m, descent_m_s)
        if flown_s + descent_s >= budget_s:
            return f"flight budget: {flown_s:.0f} s flown of {budget_s:.0f} s, descent needs {descent_s:.0f} s"
        return None
