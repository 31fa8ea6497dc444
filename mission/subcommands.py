"""What a plugin's ``ropescout`` subcommand is (``ropescout_cli_commands``), and the error it raises for bad input."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

if TYPE_CHECKING:
    import pluggy


class UsageError(Exception):
    """Bad input from the user: printed as one line, exit code 2."""


@dataclass(frozen=True)
class CliCommand:
    """A ``ropescout`` subcommand a plugin adds: ``add_arguments(parser)`` declares its arguments, and
    ``run(args, pm)`` does it with the loaded plugins and returns the exit code; bad input raises ``UsageError``."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: "Callable[[argparse.Namespace, pluggy.PluginManager], int]"
