"""The live status view: redrawn in place on a terminal (throttled), printed on change into a pipe."""

import io

import py_trees

from mission.flight.status import CLEAR_SCREEN, StatusView, telemetry_line
from mission.types import PerceptionResult, RopeDetection, Telemetry


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def tree() -> py_trees.composites.Sequence:
    return py_trees.composites.Sequence("Mission", memory=True, children=[py_trees.behaviours.Running("Climb")])


def test_pipe_output_prints_only_when_a_status_changes():
    stream, root = io.StringIO(), tree()
    view = StatusView(stream)
    view.update(root, "line")
    root.tick_once()
    for _ in range(50):
        view.update(root, "line")
        root.tick_once()
    assert stream.getvalue().count("Mission") == 2
    assert "[*]" in stream.getvalue() and CLEAR_SCREEN not in stream.getvalue()


def test_terminal_output_is_redrawn_in_place_at_most_ten_times_a_second():
    stream, root = Terminal(), tree()
    view = StatusView(stream, max_hz=10)
    for _ in range(200):
        root.tick_once()
        view.update(root, "line")
    assert stream.getvalue().count(CLEAR_SCREEN) <= 2


def test_quiet_prints_nothing():
    stream = io.StringIO()
    StatusView(stream, quiet=True).update(tree(), "line", force=True)
    assert stream.getvalue() == ""


def test_telemetry_line_has_height_battery_budget_and_rope():
    telemetry = Telemetry(12.0, True, True, 0, 0, 0, 0, 0, 0, 3.25, 0.871, 0.0)
    rope = RopeDetection(160, 155, 165, 0.9, (155, 0, 10, 240), index=1, position_class=3)
    line = telemetry_line(telemetry, PerceptionResult(1, 12.0, (rope,), 24.6, rope, 0.008), 1380.0, 12.0)
    assert "height  3.25 m" in line and "battery  87.1%" in line and "budget left  23.0 min" in line
    assert "24.6 cm" in line and "+0.8 cm" in line and "position 3" in line
    assert "not in sight" in telemetry_line(telemetry, None, 1380.0, 12.0)
