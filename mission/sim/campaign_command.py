"""The ``ropescout campaign`` command: its options, the progress line, and the run from a mission to its table.

    ropescout campaign MISSION.yaml --seeds N [--jobs K] [--engine local|dask [--address tcp://HOST:8786]]
                       [--out RESULTS.jsonl [--resume]] [--flights DIR] [--retries R] [--sim-budget-s S] [--json]

SIGINT or SIGTERM stops the campaign: the flights in the air land, every worker ends, the finished flights
stay in the results file and the table shows them; ``--resume`` with the same ``--out`` flies the rest.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import pluggy

from mission.api import (
    EXIT_INCOMPLETE, CliCommand, LoadedMission, UsageError, drone_backends, load_mission, plugin_catalogue,
)
from mission.sim.campaign import (
    FlightScore, FlightTask, campaign_exit_code, default_sim_budget_s, load_seed, new_campaign_dir, summary_dict, table_text,
)
from mission.sim.campaign_engines import ENGINES, Engine, make_engine
from mission.sim.campaign_results import ResultsError, ResultsWriter, mission_digest, read_scores

RESULTS_FILE = "results.jsonl"


class CampaignUsageError(ValueError):
    """A campaign option that cannot work (one line for the user)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The campaign command's options."""
    parser.add_argument("mission", type=Path, metavar="MISSION.yaml")
    parser.add_argument("--seeds", type=int, required=True, metavar="N", help="fly seeds 0..N-1")
    parser.add_argument("--jobs", type=int, default=1, metavar="K", help="flights at a time (default 1): worker processes, "
                        "or with --engine dask and no --address the workers of a LocalCluster")
    parser.add_argument("--engine", choices=ENGINES, default="local", help="local worker processes (default) or Dask")
    parser.add_argument("--address", metavar="tcp://HOST:PORT", help="the Dask scheduler of a running cluster (--engine dask)")
    parser.add_argument("--out", type=Path, metavar="RESULTS.jsonl",
                        help=f"the results file, one line per finished flight (default: {RESULTS_FILE} in the campaign folder)")
    parser.add_argument("--resume", action="store_true", help="fly only the seeds --out does not hold yet")
    parser.add_argument("--flights", type=Path, metavar="DIR", help="folder for the campaign folder (default: the mission's output.dir)")
    parser.add_argument("--retries", type=int, default=2, metavar="R", help="times a flight whose worker died is flown again (default 2)")
    parser.add_argument("--sim-budget-s", type=float, metavar="S",
                        help="simulated seconds after which a flight is stopped and scored unsafe (default: the flight budget + 6 min)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")


def check_arguments(args: argparse.Namespace) -> None:
    """Raise CampaignUsageError for options that do not go together."""
    if args.seeds < 1 or args.jobs < 1:
        raise CampaignUsageError("--seeds and --jobs must be at least 1")
    if args.retries < 0:
        raise CampaignUsageError("--retries must be 0 or more")
    if args.address and args.engine != "dask":
        raise CampaignUsageError("--address names a Dask scheduler: give --engine dask with it")
    if args.resume and args.out is None:
        raise CampaignUsageError("--resume needs the results file of the campaign to resume: give --out RESULTS.jsonl")
    if args.engine == "dask":
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise CampaignUsageError("--engine dask needs Dask: pip install 'ropescout[dask]'") from None


@dataclass(frozen=True)
class Campaign:
    """A campaign run: its folder, its results file, its summary (the ``--json`` object), the scores of every
    seed the file holds, and whether it was stopped before all of them flew."""

    campaign_dir: Path
    results_path: Path
    summary: dict
    scores: list[FlightScore]
    stopped_by: str | None = None


class Progress:
    """One line on stderr per finished flight: flights done, unsafe so far, and the time left at this pace."""

    def __init__(self, total: int, already: list[FlightScore]) -> None:
        self.total = total
        self.done = len(already)
        self.unsafe = sum(s.outcome == "unsafe" for s in already)
        self._first_done = self.done
        self._start_s = time.monotonic()

    def add(self, score: FlightScore) -> str:
        """Count a finished flight and return its line."""
        self.done += 1
        self.unsafe += score.outcome == "unsafe"
        flown = self.done - self._first_done
        left_s = (time.monotonic() - self._start_s) / flown * (self.total - self.done)
        width = len(str(self.total))
        return (f"[{self.done:>{width}}/{self.total}] seed {score.seed}: {score.outcome} ({score.detail}) | "
                f"unsafe so far {self.unsafe} | ETA {_duration(left_s)}")


def _duration(seconds: float) -> str:
    seconds = round(seconds)
    return f"{seconds // 60}m{seconds % 60:02d}s" if seconds >= 60 else f"{seconds}s"


@contextmanager
def _stop_on_signals(engine: Engine, stopped_by: list[str]) -> Iterator[None]:
    """SIGINT and SIGTERM stop the engine (main thread only); a second one leaves at once."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    wanted = (signal.SIGINT, signal.SIGTERM)
    previous = {number: signal.getsignal(number) for number in wanted}

    def on_signal(number: int, _frame: object) -> None:
        if stopped_by:
            raise KeyboardInterrupt  # a second signal: the engine's shut-down still ends the workers
        stopped_by.append(signal.Signals(number).name)
        engine.stop()

    for number in wanted:
        signal.signal(number, on_signal)
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


def run_campaign(args: argparse.Namespace, mission_path: Path, loaded: LoadedMission, pm: pluggy.PluginManager,
                 flights_dir: Path, engine: Engine | None = None, progress_stream=sys.stderr) -> Campaign:
    """Fly the seeds the results file lacks on the chosen engine, streaming each score to the file, and sum
    up every seed of 0..N-1 that the file holds."""
    load_seed(loaded.text, mission_path, 0, pm)  # a mission that cannot be randomised fails here, once
    digest = mission_digest(loaded.text)
    if args.out is not None and args.out.exists() and not args.resume:
        raise CampaignUsageError(f"{args.out}: already exists; give --resume to fly the seeds it lacks, or another --out")
    try:
        known = read_scores(args.out, digest) if args.out is not None else {}
    except ResultsError as exc:
        raise CampaignUsageError(str(exc)) from exc
    campaign_dir = new_campaign_dir(flights_dir, loaded.mission.mission)
    results_path = args.out if args.out is not None else campaign_dir / RESULTS_FILE
    budget_s = args.sim_budget_s if args.sim_budget_s is not None else default_sim_budget_s(loaded.mission)
    seeds = range(args.seeds)
    tasks = [FlightTask(loaded.text, str(mission_path), str(campaign_dir), seed, budget_s) for seed in seeds if seed not in known]
    engine = engine or make_engine(args.engine, args.jobs, args.address, args.retries)
    progress = Progress(len(seeds), [known[s] for s in seeds if s in known])
    stopped_by: list[str] = []
    start_s = time.monotonic()
    with ResultsWriter(results_path, digest) as results:
        def on_score(score: FlightScore) -> None:
            results.add(score)
            print(progress.add(score), file=progress_stream, flush=True)

        with _stop_on_signals(engine, stopped_by):
            engine.run(tasks, on_score)
    scores = read_scores(results_path, digest)
    flown = [scores[s] for s in seeds if s in scores]
    return Campaign(campaign_dir, results_path, summary_dict(flown, time.monotonic() - start_s), flown,
                    stopped_by[0] if stopped_by else None)


def run_command(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    """``ropescout campaign``: fly the seeds, print the table (or the JSON object), and exit as ``run`` would."""
    try:
        check_arguments(args)
        loaded = load_mission(args.mission, plugin_catalogue(pm))
        if not drone_backends(pm)[loaded.mission.drone.backend].simulated:
            raise UsageError(f"drone.backend {loaded.mission.drone.backend!r} is not simulated; a campaign flies only the simulator")
        flights_dir = args.flights if args.flights is not None else Path(loaded.mission.output.dir)
        campaign = run_campaign(args, args.mission, loaded, pm, flights_dir)
    except CampaignUsageError as exc:
        raise UsageError(str(exc)) from exc
    if args.json:
        print(json.dumps(campaign.summary))
    else:
        print(f"{table_text(campaign.summary, campaign.scores, args.mission)}\nflights: {campaign.campaign_dir}\n"
              f"results: {campaign.results_path}")
    if campaign.stopped_by is not None:
        print(f"ropescout: campaign stopped by {campaign.stopped_by} after {len(campaign.scores)} of {args.seeds} flights; "
              f"fly the rest with --resume --out {campaign.results_path}", file=sys.stderr)
        return EXIT_INCOMPLETE
    return campaign_exit_code(campaign.scores)


CAMPAIGN_COMMAND = CliCommand(
    "campaign", "fly many randomised seeds of a mission in the simulator and sum them up", add_arguments, run_command
)
