"""The live status view: a compact form that fits any terminal, redrawn in place, printed on change into a pipe."""

import io

import py_trees
import pytest

from mission.flight.status import (
    COMPACT_MAX_ROWS, CURSOR_UP_AND_CLEAR, FAILED, QUIET, ProgressBar, StatusView, compact_rows, telemetry_line, tree_rows,
)
from mission.types import PerceptionResult, RopeDetection, Telemetry
from tree_harness import Harness, flying


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


class ClosedPipe(io.StringIO):
    def write(self, text: str) -> int:
        raise BrokenPipeError(32, "Broken pipe")


def tree() -> py_trees.composites.Sequence:
    return py_trees.composites.Sequence("Mission", memory=True, children=[py_trees.behaviours.Running("Climb")])


def line_with_rope():
    telemetry = Telemetry(1234.5, True, True, 0, 0, 0, 0, 0, 0, 103.25, 0.871, 0.0)
    rope = RopeDetection(160, 155, 165, 0.9, (155, 0, 10, 240), index=1, position_class=3)
    return telemetry_line(telemetry, PerceptionResult(1, 12.0, (rope,), 24.6, rope, 0.008), 1380.0, 1234.5)


@pytest.fixture(scope="module")
def tracking():
    harness = Harness()
    harness.climb_to_tracking()
    harness.ticks(1, flying(3.0))
    return harness


@pytest.fixture(scope="module")
def battery_critical():
    harness = Harness()
    harness.climb_to_tracking()
    harness.ticks(3, flying(3.0, battery=0.05))
    return harness


@pytest.mark.parametrize("width", [30, 40, 60, 79, 119, 200])
def test_the_compact_form_fits_twelve_rows_and_the_width(tracking, battery_critical, width):
    for harness in (tracking, battery_critical):
        rows = compact_rows(harness.root, line_with_rope(), width)
        assert len(rows) <= COMPACT_MAX_ROWS
        assert all(len(row) <= width for row in rows), rows


def test_the_compact_form_shows_the_running_stage_and_says_the_failsafes_are_quiet(tracking):
    rows = compact_rows(tracking.root, line_with_rope(), 100)
    assert rows[0].startswith("▶ Track up")
    assert any("✓ Take off" in row and "▶ Track up" in row and "· Descend and land" in row for row in rows)
    (quiet,) = [row for row in rows if "failsafes quiet" in row]
    assert "Crash; Taken over, down; Down unasked; Operator stop" in quiet  # names apart though one holds a comma
    assert not any("FAILSAFE" in row for row in rows)


def test_a_firing_failsafe_is_named_with_what_it_does(battery_critical):
    rows = compact_rows(battery_critical.root, line_with_rope(), 100)
    assert any(row.startswith("! FAILSAFE Battery critical: Land now") for row in rows)
    assert not any("failsafes quiet" in row for row in rows)


def test_failsafes_that_are_not_firing_get_a_neutral_mark_not_a_cross(tracking):
    rows = {row.strip()[2:]: row.strip()[0] for row in tree_rows(tracking.root, 200)}
    assert rows["Crashed?"] == QUIET and rows["Crash"] == QUIET and rows["Return required?"] == QUIET
    assert FAILED not in rows.values()


def test_a_failed_stage_keeps_its_cross():
    root = py_trees.composites.Selector("Recover", memory=False, children=[
        py_trees.behaviours.Failure("Track up"), py_trees.behaviours.Running("Search"),
    ])
    root.tick_once()
    assert tree_rows(root, 80)[1].strip().startswith(FAILED)


@pytest.mark.parametrize("width", [20, 50, 79, 120])
def test_the_telemetry_line_never_wraps(width):
    text = line_with_rope().fitted(width)
    assert len(text) <= width and text.startswith("t ")


def test_the_telemetry_line_has_height_battery_budget_and_rope():
    text = str(line_with_rope())
    assert "103.25 m" in text and "87.1%" in text and "23.0 min" in text and "24.6 cm" in text and "position 3" in text
    assert "not in sight" in str(telemetry_line(Telemetry(1, True, True, 0, 0, 0, 0, 0, 0, 3, 0.8, 0), None, 1380.0, 12.0))


def test_pipe_output_prints_only_when_a_status_changes():
    stream, root = io.StringIO(), tree()
    view = StatusView(stream)
    view.update(root, "line")
    root.tick_once()
    for _ in range(50):
        view.update(root, "line")
        root.tick_once()
    assert stream.getvalue().count("line") == 2
    assert "\x1b[" not in stream.getvalue()


def test_terminal_output_is_redrawn_over_itself_at_most_ten_times_a_second():
    stream, root = Terminal(), tree()
    view = StatusView(stream, max_hz=10, width=lambda: 79)
    view.update(root, "line", force=True)
    rows = stream.getvalue().count("\n")
    for _ in range(200):
        root.tick_once()
        view.update(root, "line")
    view.update(root, "line", force=True)
    redraws = stream.getvalue().count(CURSOR_UP_AND_CLEAR.format(rows=rows))
    assert 1 <= redraws <= 3  # the forced one, and at most one more within the tenth of a second
    assert "\x1b[2J" not in stream.getvalue()  # never a whole-screen clear, which floods the scrollback


def test_the_full_tree_is_behind_a_flag(tracking):
    compact, full = Terminal(), Terminal()
    StatusView(compact, width=lambda: 100).update(tracking.root, line_with_rope(), force=True)
    StatusView(full, full_tree=True, width=lambda: 100).update(tracking.root, line_with_rope(), force=True)
    assert compact.getvalue().count("\n") <= COMPACT_MAX_ROWS
    assert full.getvalue().count("\n") > 30 and "Emergency stop" in full.getvalue()


def test_quiet_prints_nothing():
    stream = io.StringIO()
    StatusView(stream, quiet=True).update(tree(), "line", force=True)
    assert stream.getvalue() == ""


def test_a_closed_output_silences_the_view_instead_of_raising():
    view = StatusView(ClosedPipe())
    view.update(tree(), "line", force=True)
    assert view.quiet
    view.update(tree(), "line", force=True)


def test_the_progress_bar_gives_the_eta_from_the_pace_so_far():
    now = [100.0]
    bar = ProgressBar("inspecting", 400, "frames", stream=io.StringIO(), clock=lambda: now[0])
    assert bar.eta_s() is None and "ETA --:--" in bar.text()
    now[0] += 30.0
    bar.update(100)
    assert bar.eta_s() == pytest.approx(90.0)
    assert "100/400 frames" in bar.text() and "25%" in bar.text() and "ETA 1:30" in bar.text()
    assert len(bar.text(40)) <= 40


def test_the_progress_bar_redraws_on_a_terminal_and_is_silent_into_a_pipe():
    pipe, terminal = io.StringIO(), Terminal()
    for stream in (pipe, terminal):
        bar = ProgressBar("inspecting", 1000, stream=stream, clock=lambda: 0.0)
        for done in range(1001):
            bar.update(done)
        bar.close()
    assert pipe.getvalue() == ""  # a captured stderr keeps only what went wrong
    assert terminal.getvalue().count("\n") == 1 and terminal.getvalue().count("\r") >= 2
