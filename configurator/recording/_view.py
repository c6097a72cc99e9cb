"""``configurator view RUN_DIR``: open a run's ``candidates.rrd`` in the Rerun viewer, native
(a window) or ``--web`` (a page served on 127.0.0.1: :mod:`._web`), and the native viewer that
``solve --spawn`` streams to.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from .._errors import ConfiguratorError
from .._files import RECORDING_NAME
from ._rerun import LOCALHOST, VIEWER_PORT, listening, rerun_executable, viewer_env
from ._web import serve_web

def recording_path(run_dir: str | Path) -> Path:
    run = Path(run_dir)
    if not run.is_dir():
        raise ConfiguratorError(f"{run}: no such run folder (give the folder `configurator solve` wrote, e.g. runs/<name>)")
    path = run / RECORDING_NAME
    if not path.is_file():
        raise ConfiguratorError(f"{path}: no recording in this run folder (run `configurator solve` without --no-recording)")
    return path


def viewer_command(path: Path) -> list[str]:
    """The native viewer's command line; its server listens on 127.0.0.1 only."""
    return [rerun_executable(), "--bind", LOCALHOST, str(path)]


def view(run_dir: str | Path, *, web: bool = False, port: int = 9090) -> int:
    """Open a run's recording in the Rerun viewer (native, or ``web``: served on 127.0.0.1:``port``)
    and wait until it is closed (or Ctrl-C); returns the viewer's exit status."""
    path = recording_path(run_dir)
    if web and not 0 < port < 65536:
        raise ConfiguratorError(f"--port must be a TCP port (1..65535), got {port}")
    if web:
        return serve_web(path, port)
    require_display()
    try:
        return subprocess.run(viewer_command(path), env=viewer_env(), check=False).returncode
    except KeyboardInterrupt:
        return 0


def require_display() -> None:
    """Raise unless a native window can open: on Linux the viewer needs X11 or Wayland, and
    without one it opens its server first and dies after, which looks like a working viewer."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ConfiguratorError(
            "no display for the native Rerun viewer (neither DISPLAY nor WAYLAND_DISPLAY is set); "
            "`configurator view RUN_DIR --web` serves the recording to a browser instead"
        )


def spawn_viewer(port: int = VIEWER_PORT, timeout: float = 10.0) -> str:
    """Start a native viewer listening on ``port`` (unless one already is); returns its gRPC URL."""
    url = f"rerun+http://{LOCALHOST}:{port}/proxy"
    if not listening(port):
        require_display()
        viewer = subprocess.Popen(
            [rerun_executable(), "--port", str(port), "--bind", LOCALHOST, "--expect-data-soon"],
            env=viewer_env(), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        deadline = time.monotonic() + timeout
        while not listening(port):
            if viewer.poll() is not None:
                raise ConfiguratorError(f"the Rerun viewer exited at start (status {viewer.returncode}); is there a display? "
                                        "`configurator view RUN_DIR --web` serves it to a browser instead")
            if time.monotonic() > deadline:
                raise ConfiguratorError(f"the Rerun viewer did not start listening on port {port} within {timeout:.0f} s")
            time.sleep(0.1)
    return url
