"""The live status a technician watches: the active branch of the tree, any failsafe firing, one telemetry line.

On a terminal the view is redrawn in place (the cursor goes back up over the last drawing, which is
cleared: nothing piles up in the scrollback) at most ``max_hz`` times a second of wall time, and every
row is cut to the terminal's width so that nothing wraps. When the output is a pipe or a file it is
printed again only when a status in the tree changes. The compact form fits in ``COMPACT_MAX_ROWS`` rows;
``full_tree`` shows the whole tree instead.

Marks: ``▶`` running, ``✓`` succeeded, ``✕`` failed, ``·`` not run yet, and ``–`` for a guard (a condition
of a failsafe) that was checked and is not firing: a quiet failsafe is not a failure.
"""

from __future__ import annotations

import re
import shutil
import sys
import textwrap
import time
from dataclasses import dataclass
from typing import Callable, Iterable, TextIO

import py_trees
from py_trees.common import Status

from mission.types import PerceptionResult, Telemetry

COMPACT_MAX_ROWS = 12
PIPE_WIDTH = 160
"""Rows are cut to this width when the output is not a terminal (a log has no width, but a reader does)."""
CURSOR_UP_AND_CLEAR = "\x1b[{rows}F\x1b[J"
"""Move to the start of the line ``rows`` above and clear from there to the end of the screen."""
ELLIPSIS = "…"

RUNNING, SUCCEEDED, FAILED, NOT_RUN, QUIET = "▶", "✓", "✕", "·", "–"


def tree_statuses(nodes: Iterable[py_trees.behaviour.Behaviour]) -> dict[str, str]:
    """Every node's name and status (``nodes``: a tree's, as ``root.iterate()`` gives them), the change detector of
    the view and of ``tree.jsonl``."""
    return {node.name: node.status.value for node in nodes}


# -- the telemetry line -------------------------------------------------------------------------------


@dataclass(frozen=True)
class TelemetryLine:
    """The telemetry line as fields, each in a long and a short form, so that it fits any width without wrapping."""

    fields: tuple[tuple[str, str], ...]

    def __str__(self) -> str:
        return " | ".join(long for long, _short in self.fields)

    def fitted(self, width: int) -> str:
        """The long form if it fits, else the short one, else the short one with fields dropped from the right."""
        long = str(self)
        if len(long) <= width:
            return long
        shorts = [short for _long, short in self.fields]
        while shorts:
            line = " | ".join(shorts)
            if len(line) <= width:
                return line
            shorts.pop()
        return ""


def telemetry_line(telemetry: Telemetry, perception: PerceptionResult | None, budget_left_s: float, sim_time_s: float) -> TelemetryLine:
    """Time, height, battery, budget left and where the rope is."""
    rope_long, rope_short = "rope: not in sight", "no rope"
    if perception is not None and perception.rope_in_sight:
        tracked = perception.tracked
        position = "?" if tracked is None or tracked.position_class is None else str(tracked.position_class)
        lateral_cm = 100 * (perception.group_lateral_m or 0.0)
        rope_long = f"rope: {perception.distance_cm:.1f} cm, {lateral_cm:+.1f} cm, position {position}"
        rope_short = f"rope {perception.distance_cm:.0f}cm {lateral_cm:+.0f}cm pos {position}"
    battery_pct = 100 * telemetry.battery_fraction
    return TelemetryLine((
        (f"t {sim_time_s:6.1f} s", f"t {sim_time_s:.1f}s"),
        (f"height {telemetry.height_m:5.2f} m", f"h {telemetry.height_m:.2f}m"),
        (f"battery {battery_pct:5.1f}%", f"bat {battery_pct:.0f}%"),
        (f"budget left {budget_left_s / 60:5.1f} min", f"left {budget_left_s / 60:.1f}min"),
        (rope_long, rope_short),
    ))


# -- reading the tree -----------------------------------------------------------------------------------


def is_quiet_guard(node: py_trees.behaviour.Behaviour) -> bool:
    """A failsafe that was checked and is not firing: a condition-then-action sequence under a selector whose
    condition failed, or that condition itself."""
    def quiet_sequence(sequence: py_trees.behaviour.Behaviour | None) -> bool:
        return (
            isinstance(sequence, py_trees.composites.Sequence)
            and isinstance(sequence.parent, py_trees.composites.Selector)
            and len(sequence.children) >= 2
            and sequence.status == Status.FAILURE
            and sequence.children[0].status == Status.FAILURE
            and all(child.status == Status.INVALID for child in sequence.children[1:])
        )

    if quiet_sequence(node):
        return True
    parent = node.parent
    return parent is not None and parent.children and parent.children[0] is node and quiet_sequence(parent)


def mark(node: py_trees.behaviour.Behaviour) -> str:
    """The one-character mark of a node's status (see the module's docstring)."""
    if node.status == Status.RUNNING:
        return RUNNING
    if node.status == Status.SUCCESS:
        return SUCCEEDED
    if node.status == Status.FAILURE:
        return QUIET if is_quiet_guard(node) else FAILED
    return NOT_RUN


def guards(root: py_trees.behaviour.Behaviour) -> list[py_trees.composites.Sequence]:
    """Every failsafe in the tree: a condition-then-action sequence that is a child of a selector."""
    return [
        node for node in root.iterate()
        if isinstance(node, py_trees.composites.Sequence) and isinstance(node.parent, py_trees.composites.Selector)
        and len(node.children) >= 2 and not node.children[0].children
    ]


def firing(guard: py_trees.composites.Sequence) -> bool:
    """Whether a failsafe's condition holds now (its action runs or has run)."""
    return guard.status in (Status.RUNNING, Status.SUCCESS) and guard.children[0].status == Status.SUCCESS


def active_path(root: py_trees.behaviour.Behaviour) -> list[py_trees.behaviour.Behaviour]:
    """The nodes from the root down to the deepest running one."""
    path = [root]
    while True:
        running = [child for child in path[-1].children if child.status == Status.RUNNING]
        if not running:
            return path
        path.append(running[0])


def stage_row_of(path: list[py_trees.behaviour.Behaviour]) -> py_trees.behaviour.Behaviour | None:
    """The deepest sequence on the active path with three or more children: the stages being worked through."""
    rows = [node for node in path if isinstance(node, py_trees.composites.Sequence) and len(node.children) >= 3]
    return rows[-1] if rows else None


def node_text(node: py_trees.behaviour.Behaviour) -> str:
    """``name -- feedback`` when the node says what it is doing."""
    return f"{node.name} -- {node.feedback_message}" if node.feedback_message else node.name


# -- the two forms ----------------------------------------------------------------------------------------


def fit(text: str, width: int) -> str:
    """``text`` cut to ``width`` characters, with an ellipsis where it was cut."""
    return text if len(text) <= width else text[: max(width - 1, 0)] + ELLIPSIS


def fit_left(prefix: str, text: str, width: int) -> str:
    """``prefix + text`` within ``width``, cutting ``text`` from the left: the end of a path says most."""
    room = width - len(prefix)
    if len(text) <= room:
        return prefix + text
    return fit(prefix + ELLIPSIS + text[len(text) - room + 1:], width) if room > 1 else fit(prefix, width)


def short_name(node: py_trees.behaviour.Behaviour) -> str:
    """What the stage row calls a node: a decorator (a stage's isolation) by what it decorates, without a
    trailing remark in brackets: "Track up (search on loss)" is "Track up"."""
    while isinstance(node, py_trees.decorators.Decorator):
        node = node.decorated
    return re.sub(r"\s*\([^()]*\)$", "", node.name) or node.name


def fitted_line(line: TelemetryLine | str, width: int) -> str:
    """The telemetry line within ``width``."""
    return line.fitted(width) if isinstance(line, TelemetryLine) else fit(line, width)


def compact_rows(root: py_trees.behaviour.Behaviour, line: TelemetryLine | str, width: int) -> list[str]:
    """The compact form: what runs now, the stages, the failsafes and the telemetry, each row within ``width``."""
    path = active_path(root)
    leaf = path[-1]
    rows = [fit(f"{mark(leaf)} {node_text(leaf)}", width)]
    branch = " › ".join(node.name for node in path[1:-1])
    if branch:
        rows.append(fit_left("  in ", branch, width))
    stage_row = stage_row_of(path)
    if stage_row is not None:
        rows.append(fit("  " + "  ".join(f"{mark(child)} {short_name(child)}" for child in stage_row.children), width))
    all_guards = guards(root)
    fired = [guard for guard in all_guards if firing(guard)]
    for guard in fired[: COMPACT_MAX_ROWS - 5]:
        action = next((child for child in guard.children[1:] if child.status != Status.INVALID), guard.children[-1])
        rows.append(fit(f"! FAILSAFE {guard.name}: {node_text(action)}", width))
    if all_guards and not fired:
        # "; " between them: a failsafe's own name may hold a comma ("Taken over, down")
        rows.append(fit(f"  {QUIET} failsafes quiet: {'; '.join(guard.name for guard in all_guards)}", width))
    rows.append(fitted_line(line, width))
    return rows[:COMPACT_MAX_ROWS]


def tree_rows(root: py_trees.behaviour.Behaviour, width: int) -> list[str]:
    """The whole tree, one node a row, indented by depth, with the marks of the module's docstring."""
    rows = []

    def walk(node: py_trees.behaviour.Behaviour, depth: int) -> None:
        rows.append(fit(f"{'  ' * depth}{mark(node)} {node_text(node)}", width))
        for child in node.children:
            walk(child, depth + 1)

    walk(root, 0)
    return rows


# -- the view -----------------------------------------------------------------------------------------------


class StatusView:
    """Draws the status: redrawn in place and throttled on a terminal, printed on change otherwise.

    A closed output (the reader of a pipe went away) silences the view; the flight goes on.
    """

    def __init__(
        self, stream: TextIO | None = None, max_hz: float = 10.0, quiet: bool = False, full_tree: bool = False,
        width: Callable[[], int] | None = None,
    ) -> None:
        self.stream = stream or sys.stdout
        self.is_terminal = bool(getattr(self.stream, "isatty", lambda: False)())
        self.min_period_s = 1.0 / max_hz
        self.quiet = quiet
        self.full_tree = full_tree
        self.width = width or (lambda: shutil.get_terminal_size().columns - 1 if self.is_terminal else PIPE_WIDTH)
        self._last_draw_wall_s = -1e9
        self._last_statuses: dict[str, str] = {}
        self._rows_on_screen = 0

    def update(self, root: py_trees.behaviour.Behaviour, line: TelemetryLine | str, force: bool = False) -> None:
        """Show the tree if it is time to (terminal) or if it changed (pipe)."""
        if self.quiet:
            return
        statuses = tree_statuses(root.iterate())
        changed = statuses != self._last_statuses
        self._last_statuses = statuses
        now = time.monotonic()
        if self.is_terminal and not force and now - self._last_draw_wall_s < self.min_period_s:
            return
        if not self.is_terminal and not (changed or force):
            return
        self._last_draw_wall_s = now
        width = max(self.width(), 20)
        if self.full_tree:
            self.draw(tree_rows(root, width) + [fitted_line(line, width)])
        else:
            self.draw(compact_rows(root, line, width))

    def draw(self, rows: list[str]) -> None:
        """Write ``rows`` over the last drawing on a terminal, below it otherwise."""
        text = "\n".join(rows) + "\n"
        if self.is_terminal and self._rows_on_screen:
            text = CURSOR_UP_AND_CLEAR.format(rows=self._rows_on_screen) + text
        elif not self.is_terminal:
            text += "\n"
        self._rows_on_screen = len(rows)
        self.write(text)

    def progress(self, label: str, total: int, unit: str = "") -> "ProgressBar":
        """A progress bar on the view's stream (silent when the view is quiet)."""
        return ProgressBar(label, total, unit, stream=self.stream, silent=self.quiet)

    def forget(self) -> None:
        """Leave the last drawing on the screen: the next one is drawn below it."""
        self._rows_on_screen = 0

    def write(self, text: str) -> None:
        """Write and flush; a closed output makes the view quiet instead of ending the flight."""
        try:
            self.stream.write(text)
            self.stream.flush()
        except BrokenPipeError:
            self.quiet = True


class ProgressBar:
    """``label [#####.....] done/total unit  pct  ETA m:ss``, redrawn in place on a terminal at most ``max_hz``
    times a second; silent when the output is not a terminal (as curl and pip are), so that a log or a
    captured stderr holds only what went wrong.

    The ETA is the mean time per item so far times the items left.
    """

    def __init__(
        self, label: str, total: int, unit: str = "", stream: TextIO | None = None, max_hz: float = 10.0,
        clock: Callable[[], float] = time.monotonic, bar_cells: int = 20, silent: bool = False,
    ) -> None:
        self.label = label
        self.total = max(int(total), 0)
        self.unit = unit
        self.stream = stream or sys.stderr
        self.is_terminal = bool(getattr(self.stream, "isatty", lambda: False)())
        self.min_period_s = 1.0 / max_hz
        self.clock = clock
        self.bar_cells = bar_cells
        self.started_s = clock()
        self.done = 0
        self.note = ""
        self._last_draw_s = -1e9
        self._closed = silent
        self.silent = silent

    def eta_s(self) -> float | None:
        """Seconds left at the pace so far, or None before the first item is done."""
        if self.done <= 0 or self.total <= 0:
            return None
        elapsed_s = self.clock() - self.started_s
        return elapsed_s / self.done * max(self.total - self.done, 0)

    def text(self, width: int = 80) -> str:
        """The bar as one line within ``width``."""
        fraction = min(self.done / self.total, 1.0) if self.total else 1.0
        filled = round(fraction * self.bar_cells)
        bar = "#" * filled + "." * (self.bar_cells - filled)
        eta = self.eta_s()
        eta_text = "ETA --:--" if eta is None else f"ETA {int(eta // 60)}:{int(eta % 60):02d}"
        unit = f" {self.unit}" if self.unit else ""
        note = f"  {self.note}" if self.note else ""
        return fit(f"{self.label} [{bar}] {self.done}/{self.total}{unit} {fraction:4.0%}  {eta_text}{note}", width)

    def update(self, done: int, total: int | None = None, note: str = "") -> None:
        """Record progress: ``done`` items of ``total`` (if given, else the total so far); ``note`` is shown after the
        ETA (e.g. "2 unsafe")."""
        self.done, self.note = done, note
        if total is not None:
            self.total = max(int(total), 0)
        if self.silent:
            return
        now = self.clock()
        if self.is_terminal and (now - self._last_draw_s >= self.min_period_s or done >= self.total):
            self._last_draw_s = now
            self._write("\r\x1b[K" + self.text(shutil.get_terminal_size().columns - 1))

    def close(self) -> None:
        """End the bar's line on a terminal (once)."""
        if self.is_terminal and not self._closed:
            self._write("\n")
        self._closed = True

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text)
            self.stream.flush()
        except BrokenPipeError:
            self.is_terminal = False  # a closed output: say nothing more


# -- the annotated tree (`ropescout tree`) -----------------------------------------------------------------


PY_TREES_NOTES = {
    py_trees.composites.Selector: "the first child that runs or succeeds wins; it preempts those below it",
    py_trees.composites.Sequence: "its children in order",
    py_trees.composites.Parallel: "its children together",
}


def first_sentence(text: str | None) -> str:
    """The first sentence of a docstring, on one line, without reStructuredText's double backticks."""
    flat = " ".join((text or "").replace("``", "").split())
    end = flat.find(". ")
    return flat if end < 0 else flat[: end + 1]


def node_note(node: py_trees.behaviour.Behaviour, stage_notes: dict[int, str]) -> str:
    """What a node is for: its stage and parameters, its failsafe's rule, or its class's own words."""
    if id(node) in stage_notes:
        return stage_notes[id(node)]
    if node in guards_of(node.parent):
        return f"{first_sentence(type(node.children[0]).__doc__).rstrip('.')} -> {node.children[-1].name}"
    if node.parent is not None and node.parent in guards_of(node.parent.parent) and node is node.parent.children[0]:
        return ""  # the condition: its guard's line says it
    cls = type(node)
    if cls.__module__.startswith("py_trees"):
        return next((note for base, note in PY_TREES_NOTES.items() if isinstance(node, base)), "")
    return first_sentence(cls.__doc__)


def guards_of(node: py_trees.behaviour.Behaviour | None) -> list[py_trees.behaviour.Behaviour]:
    """The failsafes directly under ``node``."""
    return [] if node is None else [child for child in guards(node) if child.parent is node]


def annotated_tree(root: py_trees.behaviour.Behaviour, stage_notes: dict[int, str], width: int = 100) -> str:
    """The tree drawn with box lines, each node followed by what it is for (``ropescout tree``), notes wrapped
    to ``width`` columns under themselves, beside the tree's lines."""
    rows: list[tuple[str, str, str]] = []  # (tree part, note, the tree part of the note's next lines)

    def walk(node: py_trees.behaviour.Behaviour, prefix: str, branch: str) -> None:
        inner = prefix + ("" if not branch else "│   " if branch == "├── " else "    ")
        below = inner + ("│   " if node.children else "    ")
        rows.append((prefix + branch + node.name, node_note(node, stage_notes), below))
        for i, child in enumerate(node.children):
            walk(child, inner, "└── " if i == len(node.children) - 1 else "├── ")

    walk(root, "", "")
    column = max(len(left) for left, _note, _below in rows) + 2
    room = max(width - column, 24)
    lines = []
    for left, note, below in rows:
        wrapped = textwrap.wrap(note, room) or [""]
        lines.append(f"{left:<{column}}{wrapped[0]}".rstrip())
        lines.extend(f"{below:<{column}}{more}" for more in wrapped[1:])
    return "\n".join(lines)
