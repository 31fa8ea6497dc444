"""A fresh virtual environment with ropescout installed from a copy of this work tree, for packaging tests.

Fast and offline: the environment is made without pip, and a ``.pth`` file puts this interpreter's
site-packages after its own, so ropescout's dependencies, pip, setuptools and pytest resolve from there.
ropescout and the plugins under test are installed with ``pip install --no-deps --no-build-isolation``
(building a wheel offline needs setuptools >= 70.1, which the ``test`` extra brings).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
ROPESCOUT_FILES = ("pyproject.toml", "README.md", "mission", "plugins")
"""What a ropescout install is built from."""
COPY_IGNORE = shutil.ignore_patterns("__pycache__", "*.egg-info", "build", ".pytest_cache")
PLUGIN_ENV_PREFIX = "ROPESCOUT_"


@dataclass(frozen=True)
class FreshVenv:
    """A virtual environment at ``root`` that sees this interpreter's packages after its own."""

    root: Path

    @property
    def bin(self) -> Path:
        """The folder of its ``python`` and console scripts."""
        return self.root / "bin"

    def env(self, **extra: str) -> dict[str, str]:
        """The environment of a command run in it: its ``bin`` first on PATH, no ``ROPESCOUT_*`` variable but ``extra``."""
        base = {key: value for key, value in os.environ.items() if not key.startswith(PLUGIN_ENV_PREFIX)}
        base.pop("PYTHONPATH", None)
        return {**base, "PATH": f"{self.bin}{os.pathsep}{base.get('PATH', '')}", "VIRTUAL_ENV": str(self.root), **extra}

    def run(self, command: list[str] | str, cwd: Path, timeout_s: float = 300, **extra_env: str) -> subprocess.CompletedProcess[str]:
        """Run a command (a list, or a bash script) in the environment; its exit code is not checked."""
        argv = ["bash", "-euo", "pipefail", "-c", command] if isinstance(command, str) else command
        return subprocess.run(argv, cwd=cwd, env=self.env(**extra_env), capture_output=True, text=True, timeout=timeout_s)

    def install(self, source: Path, into: Path) -> Path:
        """Copy a project folder to ``into`` and pip-install the copy (no dependencies, no build isolation)."""
        shutil.copytree(source, into, ignore=COPY_IGNORE)
        self.pip_install(into)
        return into

    def pip_install(self, project: Path) -> None:
        """``pip install --no-deps --no-build-isolation PROJECT``; fails the test with pip's output if it fails."""
        result = self.run([str(self.bin / "python"), "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation", str(project)],
                          cwd=project)
        assert result.returncode == 0, f"pip install {project} failed:\n{result.stdout}\n{result.stderr}"


def make_fresh_venv(root: Path) -> FreshVenv:
    """A new environment at ``root`` with ropescout installed from a copy of this work tree; skips if none can be made."""
    made = subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(root / "venv")], capture_output=True, text=True)
    if made.returncode != 0:
        pytest.skip(f"cannot create a virtual environment with {sys.executable} -m venv: {made.stderr.strip()}")
    venv = FreshVenv(root / "venv")
    (site_packages(venv) / "host-site-packages.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    source = root / "ropescout-src"
    source.mkdir()
    for name in ROPESCOUT_FILES:
        if (REPO / name).is_dir():
            shutil.copytree(REPO / name, source / name, ignore=COPY_IGNORE)
        else:
            shutil.copy2(REPO / name, source / name)
    venv.pip_install(source)
    return venv


def site_packages(venv: FreshVenv) -> Path:
    """The environment's own site-packages folder."""
    query = "import sysconfig; print(sysconfig.get_paths()['purelib'])"
    return Path(subprocess.run([str(venv.bin / "python"), "-c", query], capture_output=True, text=True, check=True).stdout.strip())
