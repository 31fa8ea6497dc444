"""Composites the compiler builds the tree from: Nav2's recovery node, a selector whose holds pause the mission,
and the decorator that keeps a stage plugin's failure inside its stage."""

from __future__ import annotations

from typing import Callable

import py_trees
from py_trees.common import Status

from mission.clock import Clock


class Recovery(py_trees.composites.Selector):
    """Nav2's RecoveryNode, its retries counted per loss: tick the first child; when it fails, tick the
    second (the recovery).

    When the recovery succeeds the first child starts again; when the recovery fails, or the first child
    fails with no retry left, the node fails. Each recovery takes one of ``retries``; every ``regain_after_s``
    of the first child running without a failure gives one back, so a long climb with a loss now and then is
    not cut short, while losses in quick succession still end it. Succeeds when the first child succeeds.
    A selector (a fallback) in spirit, and drawn as one in the tree display.
    """

    def __init__(self, name: str, main: py_trees.behaviour.Behaviour, recovery: py_trees.behaviour.Behaviour,
                 retries: int, regain_after_s: float, clock: Clock) -> None:
        super().__init__(name, memory=True, children=[main, recovery])
        self.retries = retries
        self.regain_after_s = regain_after_s
        self.clock = clock
        self.recoveries = 0
        """Retries in use now: recoveries not yet given back."""
        self._good_since_s: float | None = None

    def initialise(self) -> None:
        self.recoveries = 0
        self._good_since_s = None
        self.current_child = self.children[0]

    def _regain(self) -> None:
        """Give back a retry for each ``regain_after_s`` the first child has run since it last failed."""
        now_s = self.clock.now()
        if self._good_since_s is None:
            self._good_since_s = now_s
        while self.recoveries > 0 and now_s - self._good_since_s >= self.regain_after_s:
            self.recoveries -= 1
            self._good_since_s += self.regain_after_s

    def tick(self):  # type: ignore[override]
        if self.status != Status.RUNNING:
            self.initialise()
        main, recovery = self.children
        for node in self.current_child.tick():
            yield node
        status = self.current_child.status
        if self.current_child is main:
            if status == Status.RUNNING:
                self._regain()
            elif status == Status.FAILURE and self.recoveries < self.retries:
                self.recoveries += 1
                self._good_since_s = None
                self.current_child = recovery
                self.feedback_message = f"recovery {self.recoveries} of {self.retries} in use"
                status = Status.RUNNING
        elif status == Status.SUCCESS:
            recovery.stop(Status.INVALID)
            main.stop(Status.INVALID)
            self.current_child = main
            status = Status.RUNNING
        if status == Status.FAILURE:
            self.feedback_message = f"gave up: {self.recoveries} of {self.retries} recoveries in use"
        if status != Status.RUNNING:
            self.stop(status)
        else:
            self.status = Status.RUNNING
        yield self


class PausingSelector(py_trees.composites.Selector):
    """A priority selector whose first children pause the last one (the mission) instead of cancelling it.

    While a first child runs, the mission is not ticked and keeps its state; when they all fail again the
    mission resumes where it was (a plain selector would stop it, and its sequences would start over).
    """

    def __init__(self, name: str, children: list[py_trees.behaviour.Behaviour]) -> None:
        super().__init__(name, memory=False, children=children)

    def tick(self):  # type: ignore[override]
        if self.status != Status.RUNNING:
            self.initialise()
        *holds, mission = self.children
        for index, hold in enumerate(holds):
            for node in hold.tick():
                yield node
            if hold.status in (Status.RUNNING, Status.SUCCESS):
                for lower in holds[index + 1:]:
                    if lower.status != Status.INVALID:
                        lower.stop(Status.INVALID)
                self.current_child = hold
                self.feedback_message = f"mission paused by {hold.name}"
                self.status = Status.RUNNING
                yield self
                return
        self.current_child = mission
        self.feedback_message = ""
        for node in mission.tick():
            yield node
        if mission.status == Status.RUNNING:
            self.status = Status.RUNNING
        else:
            self.stop(mission.status)
        yield self


class IsolatedStage(py_trees.decorators.Decorator):
    """A stage as the plugin that offers it built it, kept from taking the flight down with it (like
    perception, ``mission.flight.perception``). It carries its stage's name, so the status view reads as before.

    An exception anywhere in the stage's subtree, or a status that is not a py_trees ``Status`` (py_trees
    sets INVALID for it), ends the stage as a failure: the stages fail, the abort branch lands the drone and
    the report says why. ``on_event`` is told once, naming the stage and its plugin. A stage whose ``build``
    raised or returned no behaviour compiles to one of these around nothing: it fails when its turn comes.
    """

    def __init__(self, stage: str, plugin: str, built: py_trees.behaviour.Behaviour | str, on_event: Callable[[str], None]) -> None:
        broken = isinstance(built, str)
        name = f"{stage} (could not be built)" if broken else built.name
        super().__init__(name, py_trees.behaviours.Dummy("Not built") if broken else built)
        self.stage = stage
        self.plugin = plugin
        self.on_event = on_event
        self.trouble: str | None = built if broken else None
        """Why the stage failed, once it has; it then fails at once every time it is ticked."""

    def tick(self):  # type: ignore[override]
        if self.trouble is None:
            try:
                for node in super().tick():
                    if node is self:
                        break
                    yield node
            except Exception as exc:  # a plugin's bug must not crash the flight
                self._fail(f"raised {type(exc).__name__}: {exc}")
            else:
                if self.decorated.status == Status.INVALID:
                    self._fail("returned something that is not a py_trees Status")
                else:
                    yield self
                    return
        self._fail(self.trouble or "failed")
        yield self

    def update(self) -> Status:
        return self.decorated.status

    def _fail(self, why: str) -> None:
        """End the stage as a failure, telling ``on_event`` why the first time."""
        if self.trouble is None:
            self.trouble = why
        if not self.feedback_message:
            self.feedback_message = f"plugin {self.plugin!r}: {self.trouble}"
            self.on_event(f"stage {self.stage!r} (plugin {self.plugin!r}) {self.trouble}; the stage failed")
        try:
            self.decorated.stop(Status.INVALID)
        except Exception:  # its terminate() may be as broken as its update()
            pass
        self.status = Status.FAILURE
