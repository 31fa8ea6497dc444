"""Campaign engines: results streamed one line per flight, --resume flies only the rest, the Dask engine flies
the same flights as the local one, and a stopped campaign lands its flights and leaves no process behind."""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from mission.host.catalogue import plugin_catalogue
from mission.host.manager import load_plugins
from mission.load.loader import load_mission
from mission.sim.campaign import FlightScore, FlightTask
from mission.sim.campaign_command import CampaignUsageError, Progress, add_arguments, run_campaign
from mission.sim.campaign_engines import LocalEngine
from mission.sim.campaign_results import ResultsWriter, mission_digest, read_scores
from test_campaign import SHORT, SMALL

PM = load_plugins()


def _score(seed: int, outcome: str = "complete") -> FlightScore:
    return FlightScore(seed, outcome, True, "mission complete", "mission complete", False, 50.0 + seed, True, 1, 1, 0, 20.0 + seed, "")


def _quick_fly(task: FlightTask) -> FlightScore:
    """A stand-in flight: its score follows from the seed; each call leaves a file, to count who flew what."""
    (Path(task.campaign_dir) / f"flown-{task.seed}-{uuid.uuid4().hex}").write_text("")
    return _score(task.seed, "unsafe" if task.seed == 3 else "complete")


class _StopAfter(LocalEngine):
    """The local engine, stopped (as by SIGTERM) once it has reported ``count`` flights."""

    def __init__(self, count: int) -> None:
        super().__init__(jobs=2, fly=_quick_fly)
        self.count = count

    def run(self, tasks, on_score) -> None:  # type: ignore[no-untyped-def]
        def counted(score: FlightScore) -> None:
            on_score(score)
            self.count -= 1
            if self.count == 0:
                self.stop()

        super().run(tasks, counted)


def _args(tmp_path: Path, seeds: int, out: Path | None, resume: bool = False) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    argv = [str(tmp_path / "small.yaml"), "--seeds", str(seeds)] + (["--out", str(out)] if out else []) + (["--resume"] if resume else [])
    return parser.parse_args(argv)


def _loaded(tmp_path: Path):  # type: ignore[no-untyped-def]
    path = tmp_path / "small.yaml"
    path.write_text(SMALL)
    return path, load_mission(path, plugin_catalogue(PM))


def test_results_stream_one_line_per_flight_and_resume_flies_only_the_rest(tmp_path: Path) -> None:
    path, loaded = _loaded(tmp_path)
    out = tmp_path / "results.jsonl"
    stopped = run_campaign(_args(tmp_path, 6, out), path, loaded, PM, tmp_path / "flights", engine=_StopAfter(2),
                           progress_stream=open(os.devnull, "w"))
    kept = read_scores(out, mission_digest(loaded.text))
    assert len(kept) >= 2 and len(stopped.scores) == len(kept) and stopped.summary["flights"] == len(kept)
    first_flown = set(kept)
    with open(out, "a") as results:
        results.write('{"mission_digest": "cut off by a kill", "seed": 5, "outc')  # a half-written last line
    resumed = run_campaign(_args(tmp_path, 6, out, resume=True), path, loaded, PM, tmp_path / "flights",
                           engine=LocalEngine(jobs=2, fly=_quick_fly), progress_stream=open(os.devnull, "w"))
    flown_again = {int(p.name.split("-")[1]) for p in (tmp_path / "flights").glob("campaign-small-*/flown-*")
                   if p.parent != stopped.campaign_dir}
    assert flown_again == set(range(6)) - first_flown
    assert [s.seed for s in resumed.scores] == list(range(6))
    assert resumed.summary["unsafe"] == {"mission complete": 1} and resumed.summary["failed_seeds"] == [3]
    assert len(out.read_text().splitlines()) == 6  # the cut-off line is gone, every seed has its line


def test_a_results_file_of_another_mission_is_refused(tmp_path: Path) -> None:
    path, loaded = _loaded(tmp_path)
    out = tmp_path / "results.jsonl"
    with ResultsWriter(out, mission_digest("another mission")) as results:
        results.add(_score(0))
    with pytest.raises(CampaignUsageError, match="another mission file"):
        run_campaign(_args(tmp_path, 2, out, resume=True), path, loaded, PM, tmp_path / "flights", engine=LocalEngine(1, fly=_quick_fly))
    with pytest.raises(CampaignUsageError, match="already exists; give --resume"):
        run_campaign(_args(tmp_path, 2, out), path, loaded, PM, tmp_path / "flights", engine=LocalEngine(1, fly=_quick_fly))


def test_the_progress_line_counts_flights_unsafe_ones_and_the_time_left() -> None:
    progress = Progress(total=4, already=[_score(0), _score(1, "unsafe")])
    line = progress.add(_score(2, "unsafe"))
    assert line.startswith("[3/4] seed 2: unsafe (mission complete)") and "unsafe so far 2" in line and "ETA" in line


@pytest.mark.slow
def test_the_dask_engine_flies_the_same_flights_as_the_local_one(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    mission = tmp_path / "small.yaml"
    mission.write_text(SHORT)
    results = {}
    for engine in ("local", "dask"):
        out = tmp_path / f"{engine}.jsonl"
        command = [sys.executable, "-m", "mission", "campaign", str(mission), "--seeds", "2", "--jobs", "2", "--engine", engine,
                   "--out", str(out), "--flights", str(tmp_path / engine), "--json"]
        done = subprocess.run(command, capture_output=True, text=True, timeout=900)  # a hang bound: four short flights on a busy machine
        assert done.returncode in (0, 3, 4) and "Traceback" not in done.stderr, done.stderr
        assert json.loads(done.stdout)["flights"] == 2
        results[engine] = {seed: {k: v for k, v in score.__dict__.items() if k != "flight_dir"}
                           for seed, score in read_scores(out, mission_digest(SHORT)).items()}
    assert results["dask"] == results["local"] and sorted(results["local"]) == [0, 1]


def _processes_marked(mark: str) -> list[int]:
    """Pids of live processes whose environment carries ``mark`` (the command and everything it started)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if f"ROPESCOUT_TEST_MARK={mark}".encode() in (entry / "environ").read_bytes() and \
                        b"Z" not in (entry / "stat").read_bytes().split(b") ")[1][:1]:
                    found.append(int(entry.name))
            except OSError:
                continue
    return found


def _wait_for(predicate, timeout_s: float) -> bool:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.2)
    return predicate()


@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="finds the campaign's processes through /proc")
@pytest.mark.parametrize("engine", ["local", "dask"])
@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL])
def test_a_stopped_campaign_lands_its_flights_and_leaves_no_process(tmp_path: Path, engine: str, how: signal.Signals) -> None:
    if engine == "dask":
        pytest.importorskip("distributed")
    mission = tmp_path / "small.yaml"
    # long enough to be stopped in the air, in gusts that no finished flight crashes in
    mission.write_text(SMALL.replace("rope_length_m: [4, 6]", "rope_length_m: [30, 40], gust_m_s2: [0, 0.3]"))
    out, mark = tmp_path / "results.jsonl", uuid.uuid4().hex
    command = [sys.executable, "-m", "mission", "campaign", str(mission), "--seeds", "6", "--jobs", "2", "--engine", engine,
               "--out", str(out), "--flights", str(tmp_path / "flights")]
    started = subprocess.Popen(command, env={**os.environ, "ROPESCOUT_TEST_MARK": mark}, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        assert _wait_for(lambda: len(list((tmp_path / "flights").glob("campaign-*/small-*"))) >= 2, 300), "no flight started"
        time.sleep(1.0)
        started.send_signal(how)
        started.communicate(timeout=60)
        assert _wait_for(lambda: not _processes_marked(mark), 30), f"left behind: {_processes_marked(mark)}"
    finally:
        for pid in _processes_marked(mark):
            os.kill(pid, signal.SIGKILL)
        started.kill()
    if how != signal.SIGKILL:
        assert started.returncode == 3
        kept = read_scores(out, mission_digest(mission.read_text()))
        assert all(score.outcome != "unsafe" for score in kept.values())  # no interrupted flight scored as a result
