"""The live status a technician watches: the tree with its statuses and one telemetry line.

On a terminal the view is redrawn in place at most ``max_hz`` times a second of wall time; when the
output is a pipe or a file it is printed again only when a status in the tree changes.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

import py_trees

from mission.types import PerceptionResult, Telemetry

CLEAR_SCREEN = "\x1b[H\x1b[2J"


def tree_statuses(root: py_trees.behaviour.Behaviour) -> dict[str, str]:
    """Every node's name and status, the change detector of the view and of ``tree.jsonl``."""
    return {node.name: node.status.value for node in root.iterate()}


def telemetry_line(telemetry: Telemetry, perception: PerceptionResult | None, budget_left_s: float, sim_time_s: float) -> str:
    """One line: time, height, battery, budget left, and where the rope is."""
    rope = "rope: not in sight"
    if perception is not None and perception.rope_in_sight:
        tracked = perception.tracked
        position = "?" if tracked is None or tracked.position_class is None else str(tracked.position_class)
        rope = f"rope: {perception.distance_cm:.1f} cm, {100 * perception.group_lateral_m:+.1f} cm, position {position}"
    return (
        f"t {sim_time_s:6.1f} s | height {telemetry.height_m:5.2f} m | battery {100 * telemetry.battery_fraction:5.1f}% | "
        f"budget left {budget_left_s / 60:5.1f} min | {rope}"
    )


class StatusView:
    """Prints the tree and a telemetry line, throttled on a terminal, on change otherwise."""

    def __init__(self, stream: TextIO | None = None, max_hz: float = 10.0, quiet: bool = False) -> None:
        self.stream = stream or sys.stdout
        self.is_terminal = bool(getattr(self.stream, "isatty", lambda: False)())
        self.min_period_s = 1.0 / max_hz
        self.quiet = quiet
        self._last_draw_wall_s = -1e9
        self._last_statuses: dict[str, str] = {}

    def update(self, root: py_trees.behaviour.Behaviour, line: str, force: bool = False) -> None:
        """Show the tree if it is time to (terminal) or if it changed (pipe)."""
        if self.quiet:
            return
        statuses = tree_statuses(root)
        changed = statuses != self._last_statuses
        self._last_statuses = statuses
        now = time.monotonic()
        if self.is_terminal:
            if not force and now - self._last_draw_wall_s < self.min_period_s:
                return
            self.stream.write(CLEAR_SCREEN)
        elif not (changed or force):
            return
        self._last_draw_wall_s = now
        self.stream.write(py_trees.display.unicode_tree(root, show_status=True) + "\n" + line + "\n")
        self.stream.flush()
