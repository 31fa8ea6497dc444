"""The simulated battery: drains with the power the motors draw, which grows as thrust^1.5."""

from __future__ import annotations

from mission.api import BatterySettings

POWER_EXPONENT = 1.5
"""Rotor power ~ thrust^1.5 (momentum theory): climbing and accelerating cost a little more than hover."""


class Battery:
    """Charge as a fraction of full; a full battery lasts ``hover_minutes`` in hover, nothing on the ground."""

    def __init__(self, spec: BatterySettings) -> None:
        self.fraction = spec.start_pct / 100
        self._hover_drain_per_s = 1 / (spec.hover_minutes * 60)

    @property
    def empty(self) -> bool:
        return self.fraction <= 0

    def drain(self, dt_s: float, thrust_ratio: float) -> None:
        """Use ``dt_s`` seconds of charge at ``thrust_ratio`` times hover thrust (0 with the motors off)."""
        used = self._hover_drain_per_s * max(thrust_ratio, 0.0) ** POWER_EXPONENT * dt_s
        self.fraction = max(0.0, self.fraction - used)

    def sag(self, fraction: float) -> None:
        """Lose ``fraction`` of a full charge at once (an injected battery sag)."""
        self.fraction = max(0.0, self.fraction - fraction)
