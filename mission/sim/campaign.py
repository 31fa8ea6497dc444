"""``ropescout campaign``: many seeded flights of one mission in parallel processes, scored against the
simulator's truth and summed up in one table (or one JSON object).

Seed S of a campaign is the mission loaded with ``--set sim.seed=S --set sim.randomise=true`` (see
``mission.sim.randomise``): nothing else varies, so ``ropescout run MISSION --seed S --set sim.randomise=true``
replays it exactly. Each flight gets its own flight folder under one campaign folder. This module is
evaluation code: it reads the simulator's truth (collisions, placed defects), which plugins never see.
"""

from __future__ import annotations

import argparse
import functools
import json
import re
import shlex
import statistics
import sys
import time
from collections import Counter
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any, Callable, Iterable

import pluggy

from mission.api import (
    EXIT_COMPLETE,
    EXIT_INCOMPLETE,
    EXIT_UNSAFE,
    CliCommand,
    Flight,
    LoadedMission,
    Mission,
    StatusView,
    TrackUpParams,
    UsageError,
    descent_time_s,
    drone_backends,
    load_mission,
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
    seen = [d for d in placed if d.rope in ropes and inspected(d, ropes[d.rope]["coverage"]["spans_m"])]
    found = sum(any(matches(f, d) for f in ropes[d.rope]["defects"]) for d in seen)
    false = sum(
        not any(matches(f, d) for d in placed if d.rope == rope["index"]) for rope in report["ropes"] for f in rope["defects"]
    )
    return len(seen), found, false


@functools.cache
def _plugins() -> pluggy.PluginManager:
    """The plugin manager of this worker process, loaded once."""
    return load_plugins()


def fly_seed(mission_text: str, mission_path: str, campaign_dir: str, seed: int) -> FlightScore:
    """Fly and score one seed; an exception anywhere is an unsafe "executive error" flight, never a crash."""
    try:
        return _fly(mission_text, Path(mission_path), Path(campaign_dir), seed)
    except Exception as exc:
        return error_score(seed, f"{type(exc).__name__}: {exc}")


def error_score(seed: int, detail: str) -> FlightScore:
    """The score of a flight whose worker raised or died."""
    return FlightScore(seed, "unsafe", False, EXECUTIVE_ERROR, detail, False, None, False, 0, 0, 0, 0.0, "")


def is_collision(hit: str | None) -> bool:
    """Whether what the simulated drone hit is a wall or a rope (not the floor, not an empty battery)."""
    return hit is not None and (hit.endswith("wall") or hit.startswith("rope"))


def load_seed(mission_text: str, mission_path: Path, seed: int, pm: pluggy.PluginManager) -> LoadedMission:
    """The mission of one campaign seed: the file with the seed set and the randomisation on."""
    return load_mission_text(mission_text, mission_path, plugin_catalogue(pm), [f"sim.seed={seed}", RANDOMISE])


def _fly(mission_text: str, mission_path: Path, campaign_dir: Path, seed: int) -> FlightScore:
    pm = _plugins()
    loaded = load_seed(mission_text, mission_path, seed, pm)
    mission = loaded.mission
    flight_dir = new_flight_dir(campaign_dir, mission.mission, f"seed{seed}")
    flight = Flight(mission, loaded.flown_text, pm, flight_dir, status=StatusView(quiet=True))
    result = flight.run()
    hit = flight.drone.truth().hit  # type: ignore[attr-defined]  # the campaign flies the simulator only
    summary = result.summary
    crashed = f"crashed: {hit}" if hit else None
    detail = crashed if summary.outcome == "unsafe" and crashed else summary.landing_reason
    placed, found, false = defect_counts(result.report, SimSettings.of(mission).defects)
    return FlightScore(
        seed=seed, outcome=summary.outcome, landed=summary.landed, reason=reason_category(detail), detail=detail,
        collided=is_collision(hit), battery_at_landing_pct=summary.battery_at_landing_pct if summary.landed else None,
        completion_allowed=completion_allowed(loaded), placed=placed, found=found, false_findings=false,
        sim_s=round(flight.clock.now(), 2), flight_dir=str(flight_dir),
    )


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


def fly_campaign(
    mission_text: str, mission_path: Path, campaign_dir: Path, seeds: Iterable[int], jobs: int,
    progress: Callable[[FlightScore, int, int], None] = lambda score, done, total: None,
) -> list[FlightScore]:
    """Fly every seed in ``jobs`` worker processes; the scores in seed order."""
    seeds = list(seeds)
    scores: list[FlightScore] = []
    executor = ProcessPoolExecutor(max_workers=jobs)
    try:
        futures = {executor.submit(fly_seed, mission_text, str(mission_path), str(campaign_dir), s): s for s in seeds}
        for future in as_completed(futures):
            scores.append(_score_of(future, futures[future]))
            progress(scores[-1], len(scores), len(seeds))
    finally:
        executor.shutdown(wait=True, cancel_futures=True)
    return sorted(scores, key=lambda score: score.seed)


def _score_of(future: Future[FlightScore], seed: int) -> FlightScore:
    """The future's score, or an executive error if its worker process died."""
    try:
        return future.result()
    except Exception as exc:
        return error_score(seed, f"worker died: {type(exc).__name__}: {exc}")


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
            "false": sum(s.false_findings for s in scores),
            "flights_without_false": sum(s.false_findings == 0 for s in scores if not s.failed),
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


def progress_line(score: FlightScore, done: int, total: int) -> None:
    """One line on stderr per finished flight."""
    print(f"[{done:>{len(str(total))}}/{total}] seed {score.seed}: {score.outcome} ({score.detail})", file=sys.stderr, flush=True)


@dataclass(frozen=True)
class Campaign:
    """A finished campaign: its folder, its summary (the ``--json`` object) and each flight's score."""

    campaign_dir: Path
    summary: dict[str, Any]
    scores: list[FlightScore]


def run_campaign(mission_path: Path, loaded: LoadedMission, pm: pluggy.PluginManager, seeds: int, jobs: int, out_dir: Path) -> Campaign:
    """Fly seeds 0..``seeds``-1 of a loaded mission in ``jobs`` processes, each flight in a folder under a new campaign folder."""
    load_seed(loaded.text, mission_path, 0, pm)  # a mission that cannot be randomised fails here, once
    campaign_dir = new_campaign_dir(out_dir, loaded.mission.mission)
    start_s = time.monotonic()
    scores = fly_campaign(loaded.text, mission_path, campaign_dir, range(seeds), jobs, progress_line)
    return Campaign(campaign_dir, summary_dict(scores, time.monotonic() - start_s), scores)


def campaign_exit_code(scores: list[FlightScore]) -> int:
    """Like ``run``: 4 when a flight was unsafe or collided, 3 when one failed to complete, else 0."""
    failed = [s for s in scores if s.failed]
    if any(s.outcome == "unsafe" or s.collided for s in failed):
        return EXIT_UNSAFE
    return EXIT_INCOMPLETE if failed else EXIT_COMPLETE


def _campaign_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mission", type=Path, metavar="MISSION.yaml")
    parser.add_argument("--seeds", type=int, required=True, metavar="N", help="fly seeds 0..N-1")
    parser.add_argument("--jobs", type=int, default=1, metavar="K", help="flights in parallel processes (default 1)")
    parser.add_argument("--out", type=Path, help="folder for the campaign folder (default: the mission's output.dir)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")


def _run_campaign(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    if args.seeds < 1 or args.jobs < 1:
        raise UsageError("--seeds and --jobs must be at least 1")
    loaded = load_mission(args.mission, plugin_catalogue(pm))
    if not drone_backends(pm)[loaded.mission.drone.backend].simulated:
        raise UsageError(f"drone.backend {loaded.mission.drone.backend!r} is not simulated; a campaign flies only the simulator")
    out_dir = args.out if args.out is not None else Path(loaded.mission.output.dir)
    campaign = run_campaign(args.mission, loaded, pm, args.seeds, args.jobs, out_dir)
    if args.json:
        print(json.dumps(campaign.summary))
    else:
        print(f"{table_text(campaign.summary, campaign.scores, args.mission)}\nflights: {campaign.campaign_dir}")
    return campaign_exit_code(campaign.scores)


CAMPAIGN_COMMAND = CliCommand(
    "campaign", "fly many randomised seeds of a mission in the simulator and sum them up", _campaign_arguments, _run_campaign
)
