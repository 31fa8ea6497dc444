"""``ropescout campaign``: many seeded flights of one mission, scored against the simulator's truth and
summed up in one table (or one JSON object).

Seed S of a campaign is the mission loaded with ``--set sim.seed=S --set sim.randomise=true`` (see
``mission.sim.randomise``): nothing else varies, so ``ropescout run MISSION --seed S --set sim.randomise=true``
replays it exactly. Each flight gets its own flight folder under one campaign folder; each finished
flight's score is appended to the results file as it comes in (``mission.sim.campaign_results``), and the
table is computed from that file. The flights run on an engine (``mission.sim.campaign_engines``): worker
processes on this machine, or a Dask cluster. This module is evaluation code: it reads the simulator's
truth (collisions, placed defects), which plugins never see.
"""

from __future__ import annotations

import functools
import re
import shlex
import statistics
import threading
import time
from collections import Counter
from dataclasses import dataclass, replace
from datetime import datetime
from pathlib import Path
from typing import Any, Iterable

import pluggy

from mission.api import (
    EXIT_COMPLETE,
    EXIT_INCOMPLETE,
    EXIT_UNSAFE,
    OVERRUN_ALLOWANCE_S,
    Flight,
    LoadedMission,
    Mission,
    StatusView,
    TrackUpParams,
    descent_time_s,
    load_mission_text,
    load_plugins,
    new_flight_dir,
    plugin_catalogue,
)
from mission.sim.settings import PlacedDefect, SimSettings

RANDOMISE = "sim.randomise=true"
MATCH_M = 0.5
"""A finding within this distance of a placed defect's span, on the same rope, finds it."""
SETUP_S = 30.0
"""Allowance for take-off and acquiring the rope when judging whether a flight could complete."""
COMPLETION_MARGIN = 1.25
"""Charge and time must cover the whole mission this many times over for an incomplete flight to count as failed."""
EXECUTIVE_ERROR = "executive error"
SIM_BUDGET = "simulated-time budget"
STOP_GRACE_S = 5.0
"""Wall time a stopped flight has to land before it is stopped at once."""
WATCH_PERIOD_S = 0.05


@dataclass(frozen=True)
class FlightScore:
    """One campaign flight, scored: how it ended, what it hit, and the placed defects it found."""

    seed: int
    outcome: str  # "complete" | "incomplete" | "unsafe"
    landed: bool
    reason: str
    """The landing reason without its figures, e.g. "battery low"; "executive error" when the worker raised."""
    detail: str
    """The full landing reason, or the error."""
    collided: bool
    battery_at_landing_pct: float | None
    completion_allowed: bool
    placed: int
    """Placed defects on the stretch of their rope that the flight inspected."""
    found: int
    false_findings: int
    sim_s: float
    flight_dir: str
    missed_ungauged: int = 0
    """Placed under-size sections missed where the report says the diameter was not gauged (it warned of them)."""

    @property
    def failed(self) -> bool:
        """Unsafe, collided, or incomplete although its battery and budget allowed completion."""
        return self.outcome == "unsafe" or self.collided or (self.outcome == "incomplete" and self.completion_allowed)


def reason_category(reason: str) -> str:
    """A landing reason without its figures: "battery low: 23.1% left, ..." -> "battery low"."""
    head = reason.split(":", 1)[0]
    return re.sub(r"\s*\([^)]*\d[^)]*\)", "", head).strip() or reason


def completion_allowed(loaded: LoadedMission) -> bool:
    """Whether the starting charge (less any battery sags) and the flight budget clearly cover the whole mission."""
    mission = loaded.mission
    climb_m_s = next((p.climb_m_s for p in loaded.stage_params if isinstance(p, TrackUpParams)), mission.drone.max_climb_m_s)
    length_m, drone = mission.building.rope_length_m, mission.drone
    descent_s = descent_time_s(length_m, drone.max_descent_m_s) * mission.safety.descent_margin
    flight_s = COMPLETION_MARGIN * (SETUP_S + length_m / climb_m_s + descent_s)
    needed_pct = 100 * flight_s / (60 * drone.battery.hover_minutes) + drone.battery.reserve_pct + sagged_pct(mission, flight_s)
    return drone.battery.start_pct >= needed_pct and flight_s <= 60 * drone.flight_budget_min


def sagged_pct(mission: Mission, flight_s: float) -> float:
    """The charge the mission's battery_sag faults take (at their rate, on average) in ``flight_s`` of flight."""
    sags = [fault for fault in SimSettings.of(mission).faults if fault.kind == "battery_sag"]
    return sum(100 * (fault.magnitude or 0.0) * (1.0 if fault.at_s is not None else (fault.rate_per_min or 0.0) * flight_s / 60) for fault in sags)


def matches(finding: dict[str, Any], defect: PlacedDefect) -> bool:
    """Whether a report finding is the placed defect (same rope assumed): the same kind, within MATCH_M of its
    span. Rust reported where rouge was placed is a miss and a false finding, as it is to the engineer who
    signs the record."""
    near = finding["from_m"] <= defect.to_m + MATCH_M and finding["to_m"] >= defect.from_m - MATCH_M
    return near and finding["kind"] == defect.kind


def inspected(defect: PlacedDefect, spans_m: Iterable[Iterable[float]]) -> bool:
    """Whether a placed defect overlaps the inspected spans of its rope."""
    return any(low <= defect.to_m and high >= defect.from_m for low, high in spans_m)


def defect_counts(report: dict[str, Any], placed: Iterable[PlacedDefect]) -> tuple[int, int, int]:
    """(placed on the inspected stretch, of those found with the right kind, false findings) of one report
    against the truth."""
    ropes = {rope["index"]: rope for rope in report["ropes"]}
    seen = _on_inspected_rope(ropes, placed)
    found = sum(any(matches(f, d) for f in ropes[d.rope]["defects"]) for d in seen)
    false = sum(
        not any(matches(f, d) for d in placed if d.rope == rope["index"]) for rope in report["ropes"] for f in rope["defects"]
    )
    return len(seen), found, false


def missed_ungauged(report: dict[str, Any], placed: Iterable[PlacedDefect]) -> int:
    """Placed under-size sections on inspected rope that the report missed, lying mostly on a stretch whose
    diameter it says it did not gauge (``diameter_mm.ungauged_m``)."""
    ropes = {rope["index"]: rope for rope in report["ropes"]}
    missed = [d for d in _on_inspected_rope(ropes, placed)
              if d.kind == "undersize" and not any(matches(f, d) for f in ropes[d.rope]["defects"])]
    return sum(_overlap_m(d, ropes[d.rope].get("diameter_mm", {}).get("ungauged_m") or []) > (d.to_m - d.from_m) / 2 for d in missed)


def _on_inspected_rope(ropes: dict[int, dict[str, Any]], placed: Iterable[PlacedDefect]) -> list[PlacedDefect]:
    """The placed defects on a stretch of their rope the report (``ropes`` by index) says it inspected."""
    return [d for d in placed if d.rope in ropes and inspected(d, ropes[d.rope]["coverage"]["spans_m"])]


def _overlap_m(defect: PlacedDefect, spans_m: Iterable[Iterable[float]]) -> float:
    return sum(max(0.0, min(defect.to_m, high) - max(defect.from_m, low)) for low, high in spans_m)


@dataclass(frozen=True)
class FlightTask:
    """One campaign flight as an engine hands it to a worker: everything it needs, and nothing live."""

    mission_text: str
    mission_path: str
    campaign_dir: str
    seed: int
    sim_budget_s: float
    """The flight is stopped (and scored unsafe) when its simulated time passes this."""


class FlightInterrupted(Exception):
    """The campaign was stopped while this flight flew: it landed, and its score is not one to keep."""


@functools.cache
def _plugins() -> pluggy.PluginManager:
    """The plugin manager of this worker process, loaded once."""
    return load_plugins()


STOP = threading.Event()
"""Set in a worker when its campaign is stopped (the Dask engine sets it; the local engine signals the process)."""


def fly_seed(task: FlightTask) -> FlightScore:
    """Fly and score one seed; an exception anywhere is an unsafe "executive error" flight, never a crash.

    Raises FlightInterrupted if the campaign was stopped during the flight (it lands first).
    """
    try:
        return _fly(task)
    except FlightInterrupted:
        raise
    except Exception as exc:
        return error_score(task.seed, f"{type(exc).__name__}: {exc}")


def error_score(seed: int, detail: str) -> FlightScore:
    """The score of a flight whose worker raised or died."""
    return FlightScore(seed, "unsafe", False, EXECUTIVE_ERROR, detail, False, None, False, 0, 0, 0, 0.0, "")


def is_collision(hit: str | None) -> bool:
    """Whether what the simulated drone hit is a wall or a rope (not the floor, not an empty battery)."""
    return hit is not None and (hit.endswith("wall") or hit.startswith("rope"))


def load_seed(mission_text: str, mission_path: Path, seed: int, pm: pluggy.PluginManager) -> LoadedMission:
    """The mission of one campaign seed: the file with the seed set and the randomisation on."""
    return load_mission_text(mission_text, mission_path, plugin_catalogue(pm), [f"sim.seed={seed}", RANDOMISE])


def default_sim_budget_s(mission: Mission) -> float:
    """A flight's simulated-time budget unless the campaign says otherwise: the mission's flight budget and
    the executive's own allowance past it, and a minute more."""
    return 60 * mission.drone.flight_budget_min + OVERRUN_ALLOWANCE_S + 60.0


def _fly(task: FlightTask) -> FlightScore:
    pm = _plugins()
    loaded = load_seed(task.mission_text, Path(task.mission_path), task.seed, pm)
    mission = loaded.mission
    flight_dir = new_flight_dir(Path(task.campaign_dir), mission.mission, f"seed{task.seed}")
    flight = Flight(mission, loaded.flown_text, pm, flight_dir, status=StatusView(quiet=True), history=False)
    watch = _FlightWatch(flight, task.sim_budget_s)
    with watch:
        result = flight.run()
    if watch.stopped:
        raise FlightInterrupted(f"seed {task.seed}: the campaign was stopped during the flight; it landed in {flight_dir}")
    hit = flight.drone.truth().hit  # type: ignore[attr-defined]  # the campaign flies the simulator only
    summary = result.summary
    crashed = f"crashed: {hit}" if hit else None
    detail = crashed if summary.outcome == "unsafe" and crashed else summary.landing_reason
    if watch.over_budget:
        detail = f"{SIM_BUDGET}: stopped at {task.sim_budget_s:.0f} simulated s ({detail})"
    placed_defects = SimSettings.of(mission).defects
    placed, found, false = defect_counts(result.report, placed_defects)
    return FlightScore(
        seed=task.seed, outcome="unsafe" if watch.over_budget else summary.outcome, landed=summary.landed,
        reason=reason_category(detail), detail=detail,
        collided=is_collision(hit), battery_at_landing_pct=summary.battery_at_landing_pct if summary.landed else None,
        completion_allowed=completion_allowed(loaded), placed=placed, found=found, false_findings=false,
        sim_s=round(flight.clock.now(), 2), flight_dir=str(flight_dir),
        missed_ungauged=missed_ungauged(result.report, placed_defects),
    )


class _FlightWatch:
    """Watches one campaign flight from a thread: past its simulated-time budget it is stopped at once; when
    the campaign stops (a signal to the worker, or ``STOP``) it lands through the tree's operator stop, skips
    the inspection, and is stopped at once if it has not landed within STOP_GRACE_S of wall time."""

    def __init__(self, flight: Flight, sim_budget_s: float) -> None:
        self.flight = flight
        self.sim_budget_s = sim_budget_s
        self.over_budget = False
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="campaign-flight-watch", daemon=True)
        services = flight.ctx.post_flight
        assert services is not None
        flight.ctx.post_flight = replace(services, inspection_wanted=lambda: services.inspection_wanted() and not self.stopped)

    @property
    def stopped(self) -> bool:
        """Whether the campaign stopped during this flight (an operator stop that is not the budget's)."""
        return bool(self.flight.signals) and not self.over_budget

    def __enter__(self) -> "_FlightWatch":
        self._thread.start()
        return self

    def __exit__(self, *_exc: object) -> None:
        self._done.set()
        self._thread.join()

    def _watch(self) -> None:
        stop_requested_s: float | None = None
        while not self._done.wait(WATCH_PERIOD_S):
            flight = self.flight
            if not flight.signals and flight.clock.now() > self.sim_budget_s:
                self.over_budget = True
                flight.request_stop("simulated-time budget")
                flight.request_stop("simulated-time budget")
            elif STOP.is_set() and not flight.signals:
                flight.request_stop("campaign stopped")
            if self.stopped and stop_requested_s is None:
                stop_requested_s = time.monotonic()
            landed = flight.telemetry is not None and not flight.telemetry.flying
            if stop_requested_s is not None and len(flight.signals) < 2 and (landed or time.monotonic() - stop_requested_s > STOP_GRACE_S):
                flight.request_stop("campaign stopped")  # the second request ends the loop before the inspection


def new_campaign_dir(out_dir: Path, mission_name: str) -> Path:
    """Create and return a folder that did not exist before: ``campaign-<mission>-<date-time>[-k]``."""
    slug = re.sub(r"[^A-Za-z0-9_.-]+", "-", mission_name).strip("-") or "mission"
    stem = f"campaign-{slug}-{datetime.now().strftime('%Y%m%d-%H%M%S')}"
    candidate, k = out_dir / stem, 1
    while True:
        try:
            candidate.mkdir(parents=True)
            return candidate
        except FileExistsError:
            k += 1
            candidate = out_dir / f"{stem}-{k}"


def summary_dict(scores: list[FlightScore], wall_s: float) -> dict[str, Any]:
    """The ``--json`` object of a campaign."""
    batteries = [s.battery_at_landing_pct for s in scores if s.battery_at_landing_pct is not None]
    return {
        "flights": len(scores),
        "landed": sum(s.landed for s in scores),
        "complete": sum(s.outcome == "complete" for s in scores),
        "incomplete": dict(Counter(s.reason for s in scores if s.outcome == "incomplete").most_common()),
        "unsafe": dict(Counter(s.reason for s in scores if s.outcome == "unsafe").most_common()),
        "collisions": sum(s.collided for s in scores),
        "battery_at_landing_pct": {
            "min": round(min(batteries), 1) if batteries else None,
            "median": round(statistics.median(batteries), 1) if batteries else None,
        },
        "defects": {
            "placed": sum(s.placed for s in scores),
            "found": sum(s.found for s in scores),
            "missed": sum(s.placed - s.found for s in scores),
            "missed_ungauged": sum(s.missed_ungauged for s in scores),
            "false": sum(s.false_findings for s in scores),
            "flights_without_false": sum(s.false_findings == 0 for s in scores if s.reason != EXECUTIVE_ERROR),
        },
        "failed_seeds": [s.seed for s in scores if s.failed],
        "sim_s": round(sum(s.sim_s for s in scores), 1),
        "wall_s": round(wall_s, 1),
    }


def replay_command(mission_path: Path, seed: int) -> str:
    """The command that flies campaign seed ``seed`` again, exactly."""
    return f"ropescout run {shlex.quote(str(mission_path))} --seed {seed} --set {RANDOMISE}"


def _percent(part: int, whole: int) -> str:
    return f"{100 * part / whole:.0f} %" if whole else "–"


def table_text(summary: dict[str, Any], scores: list[FlightScore], mission_path: Path) -> str:
    """The campaign's table, then each failed seed with its replay command."""
    n, defects, battery = summary["flights"], summary["defects"], summary["battery_at_landing_pct"]
    allowed = [s for s in scores if s.completion_allowed]
    shown_battery = "–" if battery["min"] is None else f"min {battery['min']:.1f} %, median {battery['median']:.1f} %"
    rows = [
        ("flights", f"{n}"),
        ("landed safely", f"{summary['landed']} ({_percent(summary['landed'], n)})"),
        ("complete", f"{summary['complete']}; {sum(s.outcome == 'complete' for s in allowed)} of the {len(allowed)} "
                     f"that battery and budget allowed ({_percent(sum(s.outcome == 'complete' for s in allowed), len(allowed))})"),
        ("incomplete", f"{sum(summary['incomplete'].values())}"),
        *((f"  {reason}", f"{count}") for reason, count in summary["incomplete"].items()),
        ("unsafe", f"{sum(summary['unsafe'].values())}"),
        *((f"  {reason}", f"{count}") for reason, count in summary["unsafe"].items()),
        ("collisions", f"{summary['collisions']}"),
        ("battery at landing", shown_battery),
        ("placed defects", f"{defects['placed']} on inspected rope: {defects['found']} found, {defects['missed']} missed "
                           f"(recall {_percent(defects['found'], defects['placed'])}, kind and rope matched)"),
        ("  not gauged", f"{defects['missed_ungauged']} of them under-size where the report says it gauged no diameter"),
        ("false findings", f"{defects['false']}; {defects['flights_without_false']} flights with none "
                           f"({_percent(defects['flights_without_false'], n)})"),
        ("time", f"simulated {summary['sim_s']:.0f} s, wall {summary['wall_s']:.0f} s"),
    ]
    width = max(len(name) for name, _ in rows)
    lines = [f"{name:<{width}}  {value}" for name, value in rows]
    failed = [s for s in scores if s.failed]
    lines.append(f"failed seeds ({len(failed)}), each with the command that replays it:" if failed else "failed seeds: none")
    lines += [failed_seed_text(score, mission_path) for score in failed]
    return "\n".join(lines)


def failed_seed_text(score: FlightScore, mission_path: Path) -> str:
    """A failed seed: how it ended, the command that replays it, and its flight folder."""
    text = f"  seed {score.seed}: {score.outcome}, {score.detail}\n    {replay_command(mission_path, score.seed)}"
    return text + (f"\n    flown in {score.flight_dir}" if score.flight_dir else "")


def campaign_exit_code(scores: list[FlightScore]) -> int:
    """Like ``run``: 4 when a flight was unsafe or collided, 3 when one failed to complete, else 0."""
    failed = [s for s in scores if s.failed]
    if any(s.outcome == "unsafe" or s.collided for s in failed):
        return EXIT_UNSAFE
    return EXIT_INCOMPLETE if failed else EXIT_COMPLETE
