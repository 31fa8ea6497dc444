"""Composites the compiler builds the tree from: Nav2's recovery node, and a selector whose holds pause the mission."""

from __future__ import annotations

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

