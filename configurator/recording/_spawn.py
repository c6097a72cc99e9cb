"""Spawning a live viewer for a recording, or saying in one line why none started."""

from __future__ import annotations

import sys


def spawn_or_warn() -> str | None:
    """A live viewer's URL, or None (and a warning) when none can start: the file is written anyway."""
    from .._errors import ConfiguratorError
    from ._view import spawn_viewer

    try:
        return spawn_viewer()
    except ConfiguratorError as exc:
        print(f"configurator: no live viewer: {exc}; writing the recording only", file=sys.stderr)
        return None
