"""Where a campaign's flights run: worker processes on this machine (``local``) or a Dask cluster (``dask``).

An engine takes flight tasks and calls ``on_score`` with each score as its flight finishes, in whatever
order they finish. Both engines retry a flight whose worker died (up to ``retries`` times, then score it
as an executive error) and both stop cleanly: ``stop()`` lands the flights in the air (the tree's operator
stop in the simulator, without the inspection), ends every worker within seconds, and drops the
interrupted flights' scores, so that ``--resume`` flies them again.

Local workers are spawned processes in their own process group (a Ctrl-C at the terminal reaches only the
campaign, which stops its workers itself) that get SIGTERM when the campaign process dies (Linux), and
check that it lives besides.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

from mission.sim.campaign import FlightInterrupted, FlightScore, FlightTask, error_score, fly_seed

FlyFunction = Callable[[FlightTask], FlightScore]
POLL_S = 0.2
"""Wall time between looks at the stop flag while waiting for flights."""
STOP_WAIT_S = 20.0
"""How long a stopped campaign waits for its workers to land and exit before it kills them."""
ENGINES = ("local", "dask")


class Engine(Protocol):
    """Runs flight tasks somewhere and reports their scores as they finish."""

    def run(self, tasks: list[FlightTask], on_score: Callable[[FlightScore], None]) -> None:
        """Fly every task (until stopped), calling ``on_score`` once per finished flight."""

    def stop(self) -> None:
        """Ask the flights to land and the workers to end; ``run`` then returns soon. Safe from a signal handler."""


# --------------------------------------------------------------------------------------- local workers


def _worker_main(connection: multiprocessing.connection.Connection, parent_pid: int, fly: FlyFunction) -> None:
    """A local worker: fly the tasks it is sent, one at a time, until the campaign closes the pipe."""
    os.setpgrp()  # out of the terminal's process group: Ctrl-C goes to the campaign, which stops us
    _die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        try:
            task = connection.recv()
        except (EOFError, OSError):
            return
        try:
            outcome: Any = fly(task)
        except FlightInterrupted as exc:
            outcome = exc
        try:
            connection.send(outcome)
        except (BrokenPipeError, OSError):
            return
        if isinstance(outcome, FlightInterrupted):
            return


def _die_with_parent(parent_pid: int) -> None:
    """Get SIGTERM when the campaign process dies (Linux prctl), and watch for it from a thread everywhere."""
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(1.0)
        os.kill(os.getpid(), signal.SIGTERM)

    if os.getppid() != parent_pid:  # it died before prctl took effect
        os.kill(os.getpid(), signal.SIGTERM)
    threading.Thread(target=watch, name="campaign-parent-watch", daemon=True).start()


@dataclass
class _Worker:
    process: multiprocessing.process.BaseProcess
    connection: multiprocessing.connection.Connection
    task: FlightTask | None = None


@dataclass
class LocalEngine:
    """``jobs`` spawned worker processes on this machine, one flight at a time each."""

    jobs: int
    retries: int = 2
    fly: FlyFunction = fly_seed
    _stopping: threading.Event = field(default_factory=threading.Event)
    _workers: list[_Worker] = field(default_factory=list)

    def run(self, tasks: list[FlightTask], on_score: Callable[[FlightScore], None]) -> None:
        context = multiprocessing.get_context("spawn")
        queue = deque(tasks)
        deaths: dict[int, int] = {}
        try:
            while (queue or any(w.task for w in self._workers)) and not self._stopping.is_set():
                self._start_workers(context, min(self.jobs, len(queue) + sum(1 for w in self._workers if w.task)))
                for worker in self._workers:
                    if worker.task is None and queue:
                        worker.task = queue.popleft()
                        worker.connection.send(worker.task)
                self._collect(on_score, queue, deaths)
        finally:
            self._shut_down()

    def stop(self) -> None:
        self._stopping.set()

    def _start_workers(self, context: Any, wanted: int) -> None:
        while len(self._workers) < wanted:
            ours, theirs = context.Pipe()
            process = context.Process(target=_worker_main, args=(theirs, os.getpid(), self.fly), name="ropescout-campaign-worker")
            process.start()
            theirs.close()
            self._workers.append(_Worker(process, ours))

    def _collect(self, on_score: Callable[[FlightScore], None], queue: deque[FlightTask], deaths: dict[int, int]) -> None:
        """Wait a little for finished flights or dead workers; score the one, retry or give up on the other."""
        ready = multiprocessing.connection.wait([w.connection for w in self._workers] + [w.process.sentinel for w in self._workers], POLL_S)
        for worker in list(self._workers):
            if worker.connection in ready:
                try:
                    outcome = worker.connection.recv()
                except (EOFError, OSError):
                    outcome = None
                if isinstance(outcome, FlightScore):
                    worker.task = None
                    on_score(outcome)
                    continue
            if worker.process.sentinel in ready or not worker.process.is_alive():
                self._workers.remove(worker)
                worker.connection.close()
                task = worker.task
                if task is None or self._stopping.is_set():
                    continue
                deaths[task.seed] = deaths.get(task.seed, 0) + 1
                if deaths[task.seed] > self.retries:
                    on_score(error_score(task.seed, f"worker died {deaths[task.seed]} times (exit code {worker.process.exitcode})"))
                else:
                    queue.appendleft(task)

    def _shut_down(self) -> None:
        """End every worker: idle ones by closing their pipe, flying ones by SIGTERM (they land), stragglers by SIGKILL."""
        for worker in self._workers:
            if worker.task is not None and worker.process.is_alive():
                os.kill(worker.process.pid, signal.SIGTERM)
            worker.connection.close()
        deadline = time.monotonic() + STOP_WAIT_S
        for worker in self._workers:
            worker.process.join(max(0.0, deadline - time.monotonic()))
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join()
        self._workers.clear()


# ------------------------------------------------------------------------------------------------ Dask


def _stop_event_name(campaign_id: str) -> str:
    return f"ropescout-campaign-stop-{campaign_id}"


def fly_seed_on_dask(task: FlightTask, campaign_id: str) -> FlightScore:
    """A Dask task: fly one seed, landing it if the campaign's stop event is set meanwhile."""
    from distributed import Event, get_client

    import mission.sim.campaign as campaign

    event = Event(_stop_event_name(campaign_id), client=get_client())
    done = threading.Event()
    watcher = threading.Thread(target=_watch_stop_event, args=(event, done), name="campaign-stop-watch", daemon=True)
    campaign.STOP.clear()
    watcher.start()
    try:
        return campaign.fly_seed(task)
    finally:
        done.set()
        watcher.join()


def _watch_stop_event(event: Any, done: threading.Event) -> None:
    """Set the worker's STOP flag when the campaign's Dask event is set, or the scheduler cannot be reached."""
    import mission.sim.campaign as campaign

    while not done.is_set():
        try:
            if event.wait(timeout=0.5):
                campaign.STOP.set()
                return
        except Exception:  # the scheduler went away: nobody will collect this flight
            campaign.STOP.set()
            return


@dataclass
class DaskEngine:
    """Flights as Dask tasks: on a ``LocalCluster`` of ``jobs`` single-threaded worker processes, or on the
    cluster whose scheduler is at ``address``. A task whose worker died is run again up to ``retries`` times."""

    jobs: int
    address: str | None = None
    retries: int = 2
    _stopping: threading.Event = field(default_factory=threading.Event)

    def run(self, tasks: list[FlightTask], on_score: Callable[[FlightScore], None]) -> None:
        import dask
        from distributed import Client, Event, LocalCluster

        campaign_id = f"{os.getpid()}-{time.time_ns()}"
        with dask.config.set({"distributed.scheduler.allowed-failures": self.retries}):
            cluster = None if self.address else LocalCluster(
                n_workers=self.jobs, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(self.address or cluster)
            try:
                stop_event = Event(_stop_event_name(campaign_id), client=client)
                futures = {client.submit(fly_seed_on_dask, task, campaign_id, key=f"ropescout-flight-{campaign_id}-{task.seed}",
                                         pure=False, retries=0): task for task in tasks}
                pending = set(futures)
                while pending and not self._stopping.wait(POLL_S):
                    done = {future for future in pending if future.done()}
                    pending -= done
                    for future in done:
                        on_score(_dask_score(future, futures[future]))
                if pending:  # stopped: the flights in the air land, the rest never start
                    stop_event.set()
                    client.cancel([future for future in pending if future.status == "pending"])
                    deadline_s = time.monotonic() + STOP_WAIT_S
                    while any(not future.done() for future in pending) and time.monotonic() < deadline_s:
                        time.sleep(POLL_S)
            finally:
                client.close()
                if cluster is not None:
                    cluster.close()

    def stop(self) -> None:
        self._stopping.set()


def _dask_score(future: Any, task: FlightTask) -> FlightScore:
    """The score of a finished Dask future: its result, or an executive error if its workers kept dying."""
    try:
        return future.result()
    except Exception as exc:  # KilledWorker after allowed-failures deaths, or a task that could not run
        return error_score(task.seed, f"worker died: {type(exc).__name__}: {exc}")


def make_engine(name: str, jobs: int, address: str | None, retries: int) -> Engine:
    """The engine a campaign's ``--engine`` names."""
    if name == "dask":
        return DaskEngine(jobs, address, retries)
    return LocalEngine(jobs, retries)
