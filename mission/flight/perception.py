"""One perception step per new frame: find the ropes, number them left to right, range the tracked one.

The plugins answer "where are ropes in this image"; this module keeps their numbering stable from
frame to frame (ropes hang in a known order at a known spacing) and says where the rope group's
centre lies relative to the camera, which is what the tracking and the rope map steer by.

In flight the plugins run behind ``GuardedPerception``: on a worker thread with a time limit, so that a
plugin that raises costs its frame and one that hangs costs the frames until it returns, never the tick.
On a real drone (and in the simulator with ``--realtime``) the limit is wall time. A simulated flight that is
not paced to the wall clock judges a call by simulated time instead, in which computing takes none: a
busy machine cannot change the flight, and the simulator's injected hang (``SimulatedHang``) is a call
that takes simulated time. Python cannot kill a thread: a call past its wall limit is abandoned (it runs on
until the plugin returns or the process exits), and no new call starts until it has returned, so a plugin
is never run twice at once.
"""

from __future__ import annotations

import math
import queue
import statistics
import threading
from dataclasses import dataclass, replace
from typing import Any, Callable, Protocol, TypeVar, cast

from mission.clock import Clock, WallClock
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


class SimulatedHang(Exception):
    """What a plugin call raises in a simulated flight to say that it took ``hang_s`` of simulated time to give
    ``answer`` (the simulator's ``plugin_hang`` fault is a hook wrapper that does). The guard judges the call as
    one that ran that long, without waiting for it on the wall clock: the fault costs the same frames on any
    machine, however busy."""

    def __init__(self, hang_s: float, answer: object) -> None:
        super().__init__(f"took {hang_s:g} s of simulated time")
        self.hang_s = hang_s
        self.answer = answer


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
        self.simulated_s = 0.0
        """Simulated time the latest ``analyse`` took: the sum of the hangs its plugin calls declared."""
        self.hung_job = self.recognition_job
        """The latest job that declared a simulated hang: who to blame when ``simulated_s`` is past the limit."""

    def _ask(self, job: str, call: Callable[..., T], *args: object) -> T:
        """Call one plugin job, naming it in any exception it raises; count the simulated time it says it took."""
        self.current_job = job
        try:
            return call(*args)
        except SimulatedHang as hang:
            self.simulated_s += hang.hang_s
            self.hung_job = job
            return cast(T, hang.answer)
        except Exception as exc:
            raise PluginCallError(job, exc) from exc

    def analyse(self, frame: Frame, telemetry: Telemetry | None) -> PerceptionResult:
        """Detections, the tracked rope (nearest the image centre), the group's range and offset.

        The ropes hang in one plane, so the group's range is the median of every numbered rope's:
        one rope that reads wrong (a rusty rope is not white to the paper's model) cannot steer the drone.
        """
        self.simulated_s = 0.0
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
    stuck: int = 0
    """Calls given up at the wall-time backstop of a simulated flight (the mission's limit is simulated time there)."""
    skipped_busy: int = 0
    """Frames given up because the job's last call had not returned yet."""

    def summary(self, job: str, timeout_s: float, wall_backstop_s: float | None = None) -> str:
        parts = [f"raised on {self.raised} frames"] if self.raised else []
        parts += [f"took longer than {timeout_s:g} s on {self.timed_out} frames"] if self.timed_out else []
        parts += [f"took longer than {wall_backstop_s:g} s of wall time on {self.stuck} frames"] if self.stuck else []
        parts += [f"{self.skipped_busy} frames skipped while it was still busy"] if self.skipped_busy else []
        return f"perception: {job} " + ", ".join(parts)


WALL_BACKSTOP_S = 60.0
"""Wall time a simulated flight that is not paced to the wall clock waits for one frame's perception: past it the
plugin is stuck, not slow (there the mission's ``perception_timeout_s`` is judged on simulated time)."""


class GuardedPerception:
    """Perception isolated from its plugins: a plugin that raises or hangs costs frames, not the flight.

    Each frame's plugin calls run on one long-lived worker thread. A call is given up when it runs past
    ``timeout_s`` (the mission's compute limit on one frame, like the tick's period, not a flight budget), and the
    frames after it are skipped until it is over:

    - on the wall clock, when ``wall_backstop_s`` is None: a real drone, or the simulator with ``--realtime``;
    - otherwise (a simulated flight not paced to the wall clock, where computing takes no simulated time) on the
      simulated time its plugins say they took (``SimulatedHang``), over until ``clock`` reaches its end; the wall
      clock then only gives up a call stuck for ``wall_backstop_s``.

    The first failure of each kind of each job is an event; the later ones are counted and summed up in one
    event per job by ``summary_lines()``.
    """

    def __init__(
        self, step: PerceptionStep, timeout_s: float, on_event: Callable[[str], None],
        clock: Clock | None = None, wall_backstop_s: float | None = None,
    ) -> None:
        self.step = step
        self.timeout_s = timeout_s
        self.wall_backstop_s = wall_backstop_s
        self.clock: Clock = clock or WallClock()
        self.on_event = on_event
        self.trouble: dict[str, PluginTrouble] = {}
        self._worker = _Worker("perception")
        self._abandoned: _Call | None = None
        """The call given up on the wall clock, until it returns."""
        self._busy_until_s = -math.inf
        """When the simulated hang given up ends, on ``clock``."""
        self._busy_job = step.recognition_job

    def __call__(self, frame: Frame, telemetry: Telemetry | None) -> PerceptionResult:
        """The perception of ``frame``, or an empty result (no rope in sight) if its plugins failed it."""
        empty = PerceptionResult(frame.seq, frame.time_s)
        if self.busy:
            self._trouble(self._busy_job).skipped_busy += 1
            return empty
        started_s = self.clock.now()
        call = self._worker.submit(self.step.analyse, frame, telemetry)
        if not call.wait(self.timeout_s if self.wall_backstop_s is None else self.wall_backstop_s):
            self._abandoned, self._busy_job = call, self.step.current_job
            if self.wall_backstop_s is None:
                self._note(self._busy_job, "timed_out", self._gave_up(self.timeout_s, frame))
            else:
                self._note(self._busy_job, "stuck", self._gave_up(self.wall_backstop_s, frame, " of wall time"))
            return empty
        try:
            result = call.outcome()
        except PluginCallError as exc:
            self._note(exc.job, "raised", f"raised {type(exc.__cause__).__name__}: {exc.__cause__} on frame {frame.seq}")
            return empty
        except Exception as exc:  # the host's own step failed: the frame is lost all the same
            self._note("perception step", "raised", f"raised {type(exc).__name__}: {exc} on frame {frame.seq}")
            return empty
        if self.step.simulated_s > self.timeout_s:
            self._busy_until_s, self._busy_job = started_s + self.step.simulated_s, self.step.hung_job
            self._note(self._busy_job, "timed_out", self._gave_up(self.timeout_s, frame))
            return empty
        self.step.accept(result)
        return result

    @property
    def busy(self) -> bool:
        """True while the last call given up is not over: still running, or its simulated hang not yet ended."""
        return self.abandoned_call_running or self.clock.now() < self._busy_until_s

    @property
    def abandoned_call_running(self) -> bool:
        """True while a call given up on the wall clock is still running on the worker thread."""
        return self._abandoned is not None and not self._abandoned.done()

    def close(self) -> None:
        """End the worker thread once its current call (if one was abandoned) returns."""
        self._worker.close()

    @staticmethod
    def _gave_up(limit_s: float, frame: Frame, unit: str = "") -> str:
        return f"did not answer within {limit_s:g} s{unit} on frame {frame.seq}; frames are skipped until it returns"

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
        return [trouble.summary(job, self.timeout_s, self.wall_backstop_s) for job, trouble in self.trouble.items()]


class _Call:
    """One call handed to the worker: its outcome, and a lock held until the outcome is there (a ``Future`` does
    the same job at half again the cost per frame: a condition and a waiter lock per wait)."""

    def __init__(self, call: Callable[..., Any], args: tuple[Any, ...]) -> None:
        self.call, self.args = call, args
        self.value: Any = None
        self.error: BaseException | None = None
        self._pending = threading.Lock()
        self._pending.acquire()

    def run(self) -> None:
        try:
            self.value = self.call(*self.args)
        except BaseException as exc:  # delivered to the waiting tick, never raised on the worker thread
            self.error = exc
        finally:
            self._pending.release()

    def wait(self, timeout_s: float) -> bool:
        """True once the call has returned, False if it is still running after ``timeout_s`` of wall time."""
        if not self._pending.acquire(timeout=timeout_s):
            return False
        self._pending.release()
        return True

    def done(self) -> bool:
        return not self._pending.locked()

    def outcome(self) -> Any:
        """What the call returned; raises what it raised."""
        if self.error is not None:
            raise self.error
        return self.value


class _Worker:
    """One daemon thread that runs calls in order, started at the first call (not one thread per frame).

    Not a ``ThreadPoolExecutor``: the interpreter joins its threads at exit, so a plugin stuck for good would
    keep the process alive; a daemon thread ends with it.
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self._calls: queue.SimpleQueue[_Call | None] = queue.SimpleQueue()
        self._thread: threading.Thread | None = None

    def submit(self, call: Callable[..., Any], *args: Any) -> _Call:
        """Queue ``call(*args)`` and return it, to wait for."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._serve, name=self.name, daemon=True)
            self._thread.start()
        queued = _Call(call, args)
        self._calls.put(queued)
        return queued

    def close(self) -> None:
        """End the thread once the calls queued so far have returned."""
        if self._thread is not None:
            self._calls.put(None)
            self._thread = None

    def _serve(self) -> None:
        while (queued := self._calls.get()) is not None:
            queued.run()
