"""This project's own test session (users' fixtures are ``mission.testing``, the pytest plugin ropescout installs)."""

from __future__ import annotations

import os

import pytest


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int:
    """``pytest -n auto``: one worker more than the cores. The flights against ArduPilot's SITL run on the wall
    clock and the campaign and signal tests wait on child processes, so a worker per core leaves a core idle
    while they wait; every test holds on a busy machine (none measures a rate)."""
    return (os.cpu_count() or 1) + 1
