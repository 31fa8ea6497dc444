"""ropescout: a mission executive for drones that inspect elevator hoist ropes."""

import pluggy

PROJECT = "ropescout"
__version__ = "0.1.0"

hookimpl = pluggy.HookimplMarker(PROJECT)
"""Marker for plugin hook implementations: ``from mission import hookimpl``."""

__all__ = ["PROJECT", "hookimpl", "__version__"]
