"""One perception step per new frame: find the ropes, number them left to right, range the tracked one.

The plugins answer "where are ropes in this image"; this module numbers them from the shaft (ropes hang in
a known order at a known spacing, where the pose estimate puts them) and says where the rope group's
centre lies relative to the camera, which is what the pose estimate, the tracking and the rope map steer by.
A plugin's answer of the wrong type is a failure of its frame, like an exception.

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


@dataclass(frozen=True)
class GroupPrior:
    """Where the pose estimate puts the rope group at a frame's time, as the camera sees it."""

    lateral_m: float
    """The group centre's offset right of the camera axis."""
    distance_m: float
    """Forward distance from the camera to the rope plane."""
    sigma_m: float
    """The pose estimate's uncertainty (one standard deviation)."""


MISSING_ROPE_COST = 3.0
"""Cost of a numbering that puts a rope well inside the view where none was found, in squared sigmas of the
pose's lateral uncertainty: a recogniser misses a rope now and then, so this is strong evidence, not proof."""
VIEW_MARGIN = 0.08
"""A rope this close to the image's side (as a fraction of the width) may be cut off; its absence says little."""


class RopeIndexer:
    """Numbers detections from the shaft: the mission's rope count and spacing, and the pose estimate.

    The detections' spacing fixes their numbers relative to one another; which rope the leftmost one is
    comes from the pose's prior (where it puts the group) weighed against the view's edges (a numbering
    that leaves a rope unseen in the middle of the image is unlikely). With all ropes in view that is the
    order; after a long blackout, with the pose uncertain, it is the group's edge in view.
    """

    def __init__(self, rope_count: int, spacing_m: float, nominal_diameter_m: float) -> None:
        self.rope_count = rope_count
        self.spacing_m = spacing_m
        self.nominal_diameter_m = nominal_diameter_m

    def rope_offset_m(self, index: int) -> float:
        """Lateral offset of rope ``index`` from the group's centre."""
        return (index - (self.rope_count - 1) / 2) * self.spacing_m

    def assign(self, detections: list[RopeDetection], frame: Frame, prior: GroupPrior | None) -> list[RopeDetection]:
        """Detections left to right with ``index`` set where it can be told, None where it cannot."""
        ordered = sorted(detections, key=lambda d: d.center_x_px)
        if not ordered:
            return []
        distance_m = prior.distance_m if prior is not None else self._distance_from_widths_m(ordered, frame)
        lateral_m = [(d.center_x_px - frame.intrinsics.cx_px) / frame.intrinsics.fx_px * distance_m for d in ordered]
        steps = [round((lat - lateral_m[0]) / self.spacing_m) for lat in lateral_m]
        if any(b <= a for a, b in zip(steps, steps[1:])) or steps[-1] >= self.rope_count:
            return self._assign_nearest(ordered, lateral_m, prior)
        first = min(range(self.rope_count - steps[-1]), key=lambda k: self._cost(k, steps, lateral_m, frame, distance_m, prior))
        if prior is None and self._cost(first, steps, lateral_m, frame, distance_m, None) > 0:
            return [replace(d, index=None) for d in ordered]
        return [replace(d, index=first + step) for d, step in zip(ordered, steps)]

    def _distance_from_widths_m(self, ordered: list[RopeDetection], frame: Frame) -> float:
        """Without a prior: the distance at which a nominal rope is as wide as the detections."""
        widths_px = sorted(max(d.right_px - d.left_px, 1.0) for d in ordered)
        return frame.intrinsics.fx_px * self.nominal_diameter_m / widths_px[len(widths_px) // 2]

    def _cost(self, first: int, steps: list[int], lateral_m: list[float], frame: Frame, distance_m: float,
              prior: GroupPrior | None) -> float:
        """How unlikely it is that the leftmost detection is rope ``first``: against the prior, and for each
        rope the numbering puts well inside the view unseen."""
        cost = 0.0
        if prior is not None:
            predicted_m = prior.lateral_m + self.rope_offset_m(first)
            sigma_m = max(prior.sigma_m, 0.1 * self.spacing_m)
            cost += (lateral_m[0] - predicted_m) ** 2 / (2 * sigma_m**2)
        seen = {first + step for step in steps}
        intr = frame.intrinsics
        low_px, high_px = VIEW_MARGIN * intr.width_px, (1 - VIEW_MARGIN) * intr.width_px
        for index in set(range(self.rope_count)) - seen:
            rope_lateral_m = lateral_m[0] + (index - first) * self.spacing_m
            if low_px <= intr.cx_px + intr.fx_px * rope_lateral_m / distance_m <= high_px:
                cost += MISSING_ROPE_COST
        return cost

    def _assign_nearest(self, ordered: list[RopeDetection], lateral_m: list[float], prior: GroupPrior | None) -> list[RopeDetection]:
        """Detections that do not fit one rope group (a rail, a cable): each to the predicted rope within half a spacing."""
        if prior is None:
            return [replace(d, index=None) for d in ordered]
        taken: set[int] = set()
        assigned = []
        for det, lat in zip(ordered, lateral_m):
            errors = [(abs(lat - prior.lateral_m - self.rope_offset_m(i)), i) for i in range(self.rope_count) if i not in taken]
            error_m, index = min(errors, default=(float("inf"), None))
            if index is not None and error_m <= 0.5 * self.spacing_m:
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


def _wrong_type(job: str, what: str) -> PluginCallError:
    """The error of a plugin that answered with the wrong type: a ``TypeError`` of ``job``, like one it raised."""
    cause = TypeError(what)
    error = PluginCallError(job, cause)
    error.__cause__ = cause
    return error


T = TypeVar("T")


class PerceptionStep:
    """Runs the mission's plugins on a frame and numbers the ropes they find, from the pose's prior.

    ``analyse`` keeps no state between frames (it may run on a worker thread).
    """

    def __init__(self, mission: Mission, plugins: RopePlugins) -> None:
        self.plugins = plugins
        ropes = mission.ropes
        self.indexer = RopeIndexer(ropes.count, ropes.spacing_mm / 1000, ropes.nominal_diameter_mm / 1000)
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

    def analyse(self, frame: Frame, telemetry: Telemetry | None, prior: GroupPrior | None = None) -> PerceptionResult:
        """Detections, the tracked rope (nearest the image centre), the group's range and offset.

        The ropes hang in one plane, so the group's range is the median of every numbered rope's:
        one rope that reads wrong (a rusty rope is not white to the paper's model) cannot steer the drone.
        """
        found = list(self._ask(self.recognition_job, self.plugins.find_ropes, frame, telemetry) or [])
        wrong = [item for item in found if not isinstance(item, RopeDetection)]
        if wrong:
            raise _wrong_type(self.recognition_job, f"returned {type(wrong[0]).__name__}, not a mission.api.RopeDetection")
        detections = self.indexer.assign(found, frame, prior)
        indexed = [d for d in detections if d.index is not None]
        if not indexed:
            return PerceptionResult(frame.seq, frame.time_s, tuple(detections))
        tracked = min(indexed, key=lambda d: abs(d.center_x_px - frame.intrinsics.cx_px))
        ranged = [(d, self._range_cm(frame, d, telemetry)) for d in indexed]
        ranged = [(d, cm) for d, cm in ranged if cm is not None and cm > 0]
        if not ranged:
            return PerceptionResult(frame.seq, frame.time_s, tuple(detections), tracked=tracked)
        distance_cm = statistics.median(cm for _d, cm in ranged)
        lateral_m = statistics.median(self._group_lateral_m(d, frame, distance_cm / 100) for d, _cm in ranged)
        return PerceptionResult(frame.seq, frame.time_s, tuple(detections), distance_cm, tracked, lateral_m)

    def _range_cm(self, frame: Frame, detection: RopeDetection, telemetry: Telemetry | None) -> float | None:
        """The distance plugin's range to one rope: a number of cm, or None."""
        cm = self._ask(self.distance_job, self.plugins.distance_cm, frame, detection, telemetry)
        if cm is not None and (isinstance(cm, bool) or not isinstance(cm, (int, float))):
            raise _wrong_type(self.distance_job, f"returned {type(cm).__name__}, not a number of cm or None")
        return cm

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

    def __call__(self, frame: Frame, telemetry: Telemetry | None, prior: GroupPrior | None = None) -> PerceptionResult:
        """The perception of ``frame``, or an empty result (no rope in sight) if its plugins failed it."""
        empty = PerceptionResult(frame.seq, frame.time_s)
        if self._running is not None and not self._running.done():
            self._trouble(self._running_job).skipped_busy += 1
            return empty
        self._running = self._start(frame, telemetry, prior)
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
        return result

    @property
    def busy(self) -> bool:
        """True while an abandoned (hung) plugin call has not returned."""
        return self._running is not None and not self._running.done()

    def _start(self, frame: Frame, telemetry: Telemetry | None, prior: GroupPrior | None) -> Future:
        """Run ``step.analyse`` on a new daemon thread; its future holds the result or the exception."""
        future: Future = Future()

        def work() -> None:
            try:
                future.set_result(self.step.analyse(frame, telemetry, prior))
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
