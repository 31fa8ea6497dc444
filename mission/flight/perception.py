"""One perception step per new frame: find the ropes, number them left to right, range the tracked one.

The plugins answer "where are ropes in this image"; this module keeps their numbering stable from
frame to frame (ropes hang in a known order at a known spacing) and says where the rope group's
centre lies relative to the camera, which is what the tracking and the rope map steer by.

In flight the plugins run behind ``GuardedPerception``: on a worker thread with a wall-time limit, so
that a plugin that raises costs its frame and one that hangs costs the frames until it returns, never
the tick. Python cannot kill a thread: a call past its limit is abandoned (a daemon thread that ends when
the plugin returns or the process exits), and no new call starts until it has returned, so a plugin is
never run twice at once.
"""

from __future__ import annotations

import statistics
import threading
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass, replace
from typing import Callable, Protocol, TypeVar

from mission.load.mission_file import Mission
from mission.types import Frame, PerceptionResult, RopeDetection, Telemetry


@dataclass
class GroupEstimate:
    """Where the rope group was last seen: its centre's lateral offset (m, right positive) and range (m)."""

    lateral_m: float
    distance_m: float


class RopeIndexer:
    """Gives detections stable rope indices: by order when all ropes are in view, else by prediction."""

    def __init__(self, rope_count: int, spacing_m: float) -> None:
        self.rope_count = rope_count
        self.spacing_m = spacing_m

    def rope_offset_m(self, index: int) -> float:
        """Lateral offset of rope ``index`` from the group's centre."""
        return (index - (self.rope_count - 1) / 2) * self.spacing_m

    def assign(self, detections: list[RopeDetection], frame: Frame, last: GroupEstimate | None) -> list[RopeDetection]:
        """Detections left to right with ``index`` set where it can be told, None where it cannot."""
        ordered = sorted(detections, key=lambda d: d.center_x_px)
        if len(ordered) == self.rope_count:
            return [replace(d, index=i) for i, d in enumerate(ordered)]
        if last is None:
            return [replace(d, index=None) for d in ordered]
        return self._assign_by_prediction(ordered, frame, last)

    def _assign_by_prediction(self, ordered: list[RopeDetection], frame: Frame, last: GroupEstimate) -> list[RopeDetection]:
        intr = frame.intrinsics
        px_per_m = intr.fx_px / max(last.distance_m, 0.05)
        predicted_px = [intr.cx_px + px_per_m * (last.lateral_m + self.rope_offset_m(i)) for i in range(self.rope_count)]
        gate_px = 0.5 * self.spacing_m * px_per_m
        taken: set[int] = set()
        assigned = []
        for det in ordered:
            errors = [(abs(det.center_x_px - p), i) for i, p in enumerate(predicted_px) if i not in taken]
            error_px, index = min(errors, default=(float("inf"), None))
            if index is not None and error_px <= gate_px:
                taken.add(index)
                assigned.append(replace(det, index=index))
            else:
                assigned.append(replace(det, index=None))
        return assigned


class RopePlugins(Protocol):
    """The plugin jobs perception calls in flight (``mission.host.pipeline.Pipeline`` is one)."""

    def find_ropes(self, frame: Frame, telemetry: Telemetry | None) -> list[RopeDetection]:
        """The ropes the recognition plugin finds in ``frame``."""

    def distance_cm(self, frame: Frame, detection: RopeDetection, telemetry: Telemetry | None) -> float | None:
        """The distance plugin's range to one detected rope."""


class PluginCallError(Exception):
    """A plugin raised: ``job`` names it ("recognition plugin 'paper'"), ``__cause__`` is what it raised."""

    def __init__(self, job: str, exc: Exception) -> None:
        super().__init__(f"{job} raised {type(exc).__name__}: {exc}")
        self.job = job


T = TypeVar("T")


class PerceptionStep:
    """Runs the mission's plugins on a frame and keeps the rope group's estimate between frames.

    ``analyse`` only reads that estimate (it may run on a worker thread); ``accept`` updates it from a result.
    """

    def __init__(self, mission: Mission, plugins: RopePlugins) -> None:
        self.plugins = plugins
        self.indexer = RopeIndexer(mission.ropes.count, mission.ropes.spacing_mm / 1000)
        self.last_group: GroupEstimate | None = None
        self.recognition_job = f"recognition plugin {mission.pipeline.recognition!r}"
        self.distance_job = f"distance plugin {mission.pipeline.distance!r}"
        self.current_job = self.recognition_job
        """The job the latest call is in: who to blame when it does not return."""

    def _ask(self, job: str, call: Callable[..., T], *args: object) -> T:
        """Call one plugin job, naming it in any exception it raises."""
        self.current_job = job
        try:
            return call(*args)
        except Exception as exc:
            raise PluginCallError(job, exc) from exc

    def analyse(self, frame: Frame, telemetry: Telemetry | None) -> PerceptionResult:
        """Detections, the tracked rope (nearest the image centre), the group's range and offset.

        The ropes hang in one plane, so the group's range is the median of every numbered rope's:
        one rope that reads wrong (a rusty rope is not white to the paper's model) cannot steer the drone.
        """
        found = self._ask(self.recognition_job, self.plugins.find_ropes, frame, telemetry)
        detections = self.indexer.assign(list(found or []), frame, self.last_group)
        indexed = [d for d in detections if d.index is not None]
        if not indexed:
            return PerceptionResult(frame.seq, frame.time_s, tuple(detections))
        tracked = min(indexed, key=lambda d: abs(d.center_x_px - frame.intrinsics.cx_px))
        ranged = [(d, self._ask(self.distance_job, self.plugins.distance_cm, frame, d, telemetry)) for d in indexed]
        ranged = [(d, cm) for d, cm in ranged if cm is not None and cm > 0]
        if not ranged:
            return PerceptionResult(frame.seq, frame.time_s, tuple(detections), tracked=tracked)
        distance_cm = statistics.median(cm for _d, cm in ranged)
        lateral_m = statistics.median(self._group_lateral_m(d, frame, distance_cm / 100) for d, _cm in ranged)
        return PerceptionResult(frame.seq, frame.time_s, tuple(detections), distance_cm, tracked, lateral_m)

    def accept(self, result: PerceptionResult) -> None:
        """Remember where a result saw the rope group, for numbering the next frame's ropes."""
        if result.rope_in_sight:
            assert result.distance_cm is not None and result.group_lateral_m is not None
            self.last_group = GroupEstimate(result.group_lateral_m, result.distance_cm / 100)

    def _group_lateral_m(self, rope: RopeDetection, frame: Frame, distance_m: float) -> float:
        """The group centre's lateral offset, right of the camera axis, from one numbered rope's pixel offset."""
        assert rope.index is not None
        rope_lateral_m = (rope.center_x_px - frame.intrinsics.cx_px) / frame.intrinsics.fx_px * distance_m
        return rope_lateral_m - self.indexer.rope_offset_m(rope.index)


@dataclass
class PluginTrouble:
    """What one plugin job has cost the flight so far."""

    raised: int = 0
    timed_out: int = 0
    skipped_busy: int = 0
    """Frames given up because the job's last call had not returned yet."""

    def summary(self, job: str, timeout_s: float) -> str:
        parts = [f"raised on {self.raised} frames"] if self.raised else []
        parts += [f"took longer than {timeout_s:g} s on {self.timed_out} frames"] if self.timed_out else []
        parts += [f"{self.skipped_busy} frames skipped while it was still busy"] if self.skipped_busy else []
        return f"perception: {job} " + ", ".join(parts)


class GuardedPerception:
    """Perception isolated from its plugins: a plugin that raises or hangs costs frames, not the flight.

    Each frame runs on its own daemon thread and is waited for at most ``timeout_s`` of wall time (a compute
    limit, like the tick's period, not a flight budget). The first failure of each kind of each job is an
    event; the later ones are counted and summed up in one event per job by ``summary_lines()``.
    """

    def __init__(self, step: PerceptionStep, timeout_s: float, on_event: Callable[[str], None]) -> None:
        self.step = step
        self.timeout_s = timeout_s
        self.on_event = on_event
        self.trouble: dict[str, PluginTrouble] = {}
        self._running: Future | None = None
        self._running_job = step.recognition_job

    def __call__(self, frame: Frame, telemetry: Telemetry | None) -> PerceptionResult:
        """The perception of ``frame``, or an empty result (no rope in sight) if its plugins failed it."""
        empty = PerceptionResult(frame.seq, frame.time_s)
        if self._running is not None and not self._running.done():
            self._trouble(self._running_job).skipped_busy += 1
            return empty
        self._running = self._start(frame, telemetry)
        try:
            result = self._running.result(timeout=self.timeout_s)
        except FutureTimeout:
            self._running_job = self.step.current_job
            self._note(self._running_job, "timed_out",
                       f"did not answer within {self.timeout_s:g} s on frame {frame.seq}; frames are skipped until it returns")
            return empty
        except PluginCallError as exc:
            self._note(exc.job, "raised", f"raised {type(exc.__cause__).__name__}: {exc.__cause__} on frame {frame.seq}")
            return empty
        except Exception as exc:  # the host's own step failed: the frame is lost all the same
            self._note("perception step", "raised", f"raised {type(exc).__name__}: {exc} on frame {frame.seq}")
            return empty
        self.step.accept(result)
        return result

    @property
    def busy(self) -> bool:
        """True while an abandoned (hung) plugin call has not returned."""
        return self._running is not None and not self._running.done()

    def _start(self, frame: Frame, telemetry: Telemetry | None) -> Future:
        """Run ``step.analyse`` on a new daemon thread; its future holds the result or the exception."""
        future: Future = Future()

        def work() -> None:
            try:
                future.set_result(self.step.analyse(frame, telemetry))
            except BaseException as exc:  # delivered to the waiting tick, never raised on this thread
                future.set_exception(exc)

        threading.Thread(target=work, name=f"perception-{frame.seq}", daemon=True).start()
        return future

    def _trouble(self, job: str) -> PluginTrouble:
        return self.trouble.setdefault(job, PluginTrouble())

    def _note(self, job: str, kind: str, what: str) -> None:
        """Count a failure of ``job``; the first of each kind is an event."""
        trouble = self._trouble(job)
        count = getattr(trouble, kind) + 1
        setattr(trouble, kind, count)
        if count == 1:
            self.on_event(f"perception: {job} {what} (later ones are counted)")

    def summary_lines(self) -> list[str]:
        """One event line per plugin job that failed: how many frames it cost (a ``Tally``)."""
        return [trouble.summary(job, self.timeout_s) for job, trouble in self.trouble.items()]
