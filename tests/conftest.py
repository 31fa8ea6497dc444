"""This project's own test session (users' fixtures are ``mission.testing``, the pytest plugin ropescout installs)."""

from __future__ import annotations

import os
import tempfile

import pytest

# The suite starts many Python processes (the command line, campaign workers, fresh venvs). On a machine
# that sets PYTHONDONTWRITEBYTECODE each of them compiled this editable checkout's modules from source again, about
# 0.4 s a start; they share one bytecode cache outside the checkout instead. Nothing they test depends on it.
if os.environ.pop("PYTHONDONTWRITEBYTECODE", None) is not None:
    os.environ.setdefault("PYTHONPYCACHEPREFIX", os.path.join(tempfile.gettempdir(), f"ropescout-tests-pycache-{os.getuid()}"))


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Modules of tests on the wall clock (``wall_clock``: a real autopilot) first, then modules with whole flights
    (``slow``), then the rest, each module kept whole: the long tests start while there are short ones left to
    fill the other workers, instead of ending the run alone. The wall-clock tests are one group (``--dist
    loadgroup``), run in turn by one worker: they mostly wait, and two of them at once would leave a core idle."""
    rank: dict[object, int] = {}
    for item in items:
        own = 0 if item.get_closest_marker("wall_clock") else 1 if item.get_closest_marker("slow") else 2
        rank[item.module] = min(rank.get(item.module, 2), own)
        if own == 0:
            item.add_marker(pytest.mark.xdist_group("wall_clock"))
    items.sort(key=lambda item: rank[item.module])


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int:
    """``pytest -n auto``: one worker more than the cores. The flights against ArduPilot's SITL run on the wall
    clock and the campaign and signal tests wait on child processes, so a worker per core leaves a core idle
    while they wait; every test holds on a busy machine (none measures a rate)."""
    return (os.cpu_count() or 1) + 1
