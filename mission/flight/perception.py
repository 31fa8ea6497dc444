"""One perception step per new frame: find the ropes, number them left to right, range the tracked one.

The plugins answer "where are ropes in this image"; this module numbers them from the shaft (ropes hang in
a known order at a known spacing, where the pose estimate puts them) and says where the rope group's
centre lies relative to the camera, which is what the pose estimate, the tracking and the rope map steer by.
A plugin's answer of the wrong type is a failure of its frame, like an exception.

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
from mission.types import Frame, PerceptionResult, Reading, RopeDetection, Telemetry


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
SLIP_COST = 4.0
"""Most a numbering can cost for disagreeing with the pose: the pose is corrected by the numbered ropes, so its
sigma says nothing of a slip by whole spacings (gusts carried the drone past half a spacing, and the numbering
and the pose then confirm each other). Past a slip, the group's edge in view decides: more than one rope put
unseen inside the view (``MISSING_ROPE_COST`` each) outweighs the pose."""
VIEW_MARGIN = 0.08
"""A rope this close to the image's side (as a fraction of the width) may be cut off; its absence says little."""
GAP_TRUST = 1.5
"""The ropes' own gaps give the distance they are numbered at when it is within this factor of the pose's."""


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
        distance_m = self._distance_from_gaps_m(ordered, frame, distance_m)
        lateral_m = [(d.center_x_px - frame.intrinsics.cx_px) / frame.intrinsics.fx_px * distance_m for d in ordered]
        steps = [round((lat - lateral_m[0]) / self.spacing_m) for lat in lateral_m]
        if any(b <= a for a, b in zip(steps, steps[1:])) or steps[-1] >= self.rope_count:
            return self._assign_nearest(ordered, lateral_m, prior)
        first = min(range(self.rope_count - steps[-1]),
                    key=lambda k: (self._cost(k, steps, lateral_m, frame, distance_m, prior), self._miss_m(k, lateral_m, prior)))
        if prior is None and self._cost(first, steps, lateral_m, frame, distance_m, None) > 0:
            return [replace(d, index=None) for d in ordered]
        return [replace(d, index=first + step) for d, step in zip(ordered, steps)]

    def _distance_from_gaps_m(self, ordered: list[RopeDetection], frame: Frame, distance_m: float) -> float:
        """The distance at which the detections' typical gap is one rope spacing, with three ropes or more in
        view and within ``GAP_TRUST`` of ``distance_m`` (else ``distance_m``). The ropes hang in one plane at
        the mission's spacing, so their gaps measure it best: numbered at a range 20 % off, seven ropes in view
        of eight were called 0, 1, 2, 4, 5, 6, 7. The lower median, because a missed rope widens a gap."""
        if len(ordered) < 3:
            return distance_m
        gap_px = statistics.median_low(b.center_x_px - a.center_x_px for a, b in zip(ordered, ordered[1:]))
        from_gaps_m = frame.intrinsics.fx_px * self.spacing_m / max(gap_px, 1e-6)
        return from_gaps_m if 1 / GAP_TRUST <= from_gaps_m / distance_m <= GAP_TRUST else distance_m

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
            cost += min(SLIP_COST, (lateral_m[0] - predicted_m) ** 2 / (2 * sigma_m**2))
        seen = {first + step for step in steps}
        intr = frame.intrinsics
        low_px, high_px = VIEW_MARGIN * intr.width_px, (1 - VIEW_MARGIN) * intr.width_px
        for index in set(range(self.rope_count)) - seen:
            rope_lateral_m = lateral_m[0] + (index - first) * self.spacing_m
            if low_px <= intr.cx_px + intr.fx_px * rope_lateral_m / distance_m <= high_px:
                cost += MISSING_ROPE_COST
        return cost

    def _miss_m(self, first: int, lateral_m: list[float], prior: GroupPrior | None) -> float:
        """How far the leftmost detection is from where the prior puts rope ``first``: of numberings that cost
        alike (each past ``SLIP_COST``, no edge in view), the one nearest the pose. Ties went to the lowest
        number, which shifted a row of seven ropes in view of eight by one, its rust reported on a neighbour."""
        return 0.0 if prior is None else abs(lateral_m[0] - prior.lateral_m - self.rope_offset_m(first))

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

    def distance_reading(self, frame: Frame, detection: RopeDetection, telemetry: Telemetry | None) -> Reading | None:
        """The distance plugin's range to one detected rope in cm, with its uncertainty if the plugin gives one."""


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


def _wrong_type(job: str, what: str) -> PluginCallError:
    """The error of a plugin that answered with the wrong type: a ``TypeError`` of ``job``, like one it raised."""
    cause = TypeError(what)
    error = PluginCallError(job, cause)
    error.__cause__ = cause
    return error


T = TypeVar("T")


class PerceptionStep:
    """Runs the mission's plugins on a frame and numbers the ropes they find, from the pose's prior.

    ``analyse`` keeps no state between frames but the simulated time its calls took (it runs on a worker thread).
    """

    def __init__(self, mission: Mission, plugins: RopePlugins) -> None:
        self.plugins = plugins
        ropes = mission.ropes
        self.indexer = RopeIndexer(ropes.count, ropes.spacing_mm / 1000, ropes.nominal_diameter_mm / 1000)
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

    def analyse(self, frame: Frame, telemetry: Telemetry | None, prior: GroupPrior | None = None) -> PerceptionResult:
        """Detections, the tracked rope (nearest the image centre), the group's range and offset.

        The ropes hang in one plane, so the group's range is the median of every numbered rope's:
        one rope that reads wrong (a rusty rope is not white to the paper's model) cannot steer the drone.
        """
        self.simulated_s = 0.0
        found = list(self._ask(self.recognition_job, self.plugins.find_ropes, frame, telemetry) or [])
        wrong = [item for item in found if not isinstance(item, RopeDetection)]
        if wrong:
            raise _wrong_type(self.recognition_job, f"returned {type(wrong[0]).__name__}, not a mission.api.RopeDetection")
        detections = self.indexer.assign(found, frame, prior)
        indexed = [d for d in detections if d.index is not None]
        if not indexed:
            return PerceptionResult(frame.seq, frame.time_s, tuple(detections))
        tracked = min(indexed, key=lambda d: abs(d.center_x_px - frame.intrinsics.cx_px))
        ranged = [(d, self._range(frame, d, telemetry)) for d in indexed]
        ranged = [(d, r) for d, r in ranged if r is not None and r.value > 0]
        if not ranged:
            return PerceptionResult(frame.seq, frame.time_s, tuple(detections), tracked=tracked)
        distance_cm = statistics.median(r.value for _d, r in ranged)
        sigmas = [r.sigma for _d, r in ranged if r.sigma is not None]
        sigma_cm = statistics.median(sigmas) if len(sigmas) == len(ranged) else None
        lateral_m = statistics.median(self._group_lateral_m(d, frame, distance_cm / 100) for d, _r in ranged)
        return PerceptionResult(frame.seq, frame.time_s, tuple(detections), distance_cm, tracked, lateral_m, sigma_cm)

    def _range(self, frame: Frame, detection: RopeDetection, telemetry: Telemetry | None) -> Reading | None:
        """The distance plugin's range to one rope in cm (with its uncertainty, if it gives one), or None."""
        return self._ask(self.distance_job, self.plugins.distance_reading, frame, detection, telemetry)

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

    def __call__(self, frame: Frame, telemetry: Telemetry | None, prior: GroupPrior | None = None) -> PerceptionResult:
        """The perception of ``frame``, or an empty result (no rope in sight) if its plugins failed it."""
        empty = PerceptionResult(frame.seq, frame.time_s)
        if self.busy:
            self._trouble(self._busy_job).skipped_busy += 1
            return empty
        started_s = self.clock.now()
        call = self._worker.submit(self.step.analyse, frame, telemetry, prior)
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
