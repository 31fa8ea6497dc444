"""Composites the compiler builds the tree from: Nav2's recovery node, and a selector whose holds pause the mission."""

from __future__ import annotations


import py_trees
from py_trees.common import Status



class Recovery(py_trees.composites.Selector):
    """Nav2's RecoveryNode: tick the first child; when it fails, tick the second (the recovery).

    When the recovery succeeds the first child starts again; after ``retries`` recoveries, or
    when the recovery fails, the node fails. Succeeds when the first child succeeds. A selector
    (a fallback) in spirit, and drawn as one in the tree display.
    """

    def __init__(self, name: str, main: py_trees.behaviour.Behaviour, recovery: py_trees.behaviour.Behaviour, retries: int) -> None:
        super().__init__(name, memory=True, children=[main, recovery])
        self.retries = retries
        self.recoveries = 0

    def initialise(self) -> None:
        self.recoveries = 0
        self.current_child = self.children[0]

    def tick(self):  # type: ignore[override]
        if self.status != Status.RUNNING:
            self.initialise()
        main, recovery = self.children
        for node in self.current_child.tick():
            yield node
        status = self.current_child.status
        if self.current_child is main:
            if status == Status.FAILURE and self.recoveries < self.retries:
                self.recoveries += 1
                self.current_child = recovery
                self.feedback_message = f"recovery {self.recoveries} of {self.retries}"
                status = Status.RUNNING
        elif status == Status.SUCCESS:
            recovery.stop(Status.INVALID)
            main.stop(Status.INVALID)
            self.current_child = main
            status = Status.RUNNING
        if status == Status.FAILURE:
            self.feedback_message = f"gave up after {self.recoveries} of {self.retries} recoveries"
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
