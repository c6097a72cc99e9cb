"""``configurator view RUN_DIR``: open a run's ``candidates.rrd`` in the Rerun viewer.

The viewer is the ``rerun`` executable the ``rerun-sdk`` package installs next to this Python.
``--web`` serves the viewer's offline web build (shipped in the wheel) on 127.0.0.1 instead of
opening a window: ``rerun --serve-web --web-viewer-port P --bind 127.0.0.1 FILE``.

Both listen on 127.0.0.1 only (``--bind``); the web build is served from the wheel, so no network
is needed. The served page is ``http://127.0.0.1:P/?url=rerun+http://127.0.0.1:9876/proxy``
(URL-encoded): the viewer's gRPC server on Rerun's default port 9876 holds the recording.

Usage data: the Rerun viewer sends anonymous usage statistics unless told otherwise. Every viewer
this package starts runs with ``CI=1`` in its environment, which Rerun honours by turning its
analytics off for that process ("Analytics disabled on CI"), without touching the user's own
Rerun settings. ``rerun analytics disable`` turns them off for good; set
``FORCE_RERUN_ANALYTICS=1`` to send them anyway.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

from .._errors import ConfiguratorError
from .._files import RECORDING_NAME

#: Port of the viewer's gRPC server (Rerun's default) that ``solve --spawn`` streams to.
VIEWER_PORT = 9876
LOCALHOST = "127.0.0.1"


def rerun_executable() -> str:
    """The ``rerun`` executable installed with the SDK (next to this Python), else on PATH."""
    beside = Path(sys.executable).with_name("rerun")
    if beside.is_file():
        return str(beside)
    found = shutil.which("rerun")
    if found is None:
        raise ConfiguratorError("the Rerun viewer is not installed: no `rerun` executable next to Python or on PATH (pip install rerun-sdk)")
    return found


def viewer_env() -> dict[str, str]:
    """The environment of a viewer process: Rerun's analytics off unless the user forces them."""
    env = dict(os.environ)
    if "FORCE_RERUN_ANALYTICS" not in env:
        env.setdefault("CI", "1")
    return env


def recording_path(run_dir: str | Path) -> Path:
    run = Path(run_dir)
    if not run.is_dir():
        raise ConfiguratorError(f"{run}: no such run folder (give the folder `configurator solve` wrote, e.g. runs/<name>)")
    path = run / RECORDING_NAME
    if not path.is_file():
        raise ConfiguratorError(f"{path}: no recording in this run folder (run `configurator solve` without --no-recording)")
    return path


def viewer_command(path: Path, web: bool = False, port: int = 9090) -> list[str]:
    """The viewer's command line; its servers listen on 127.0.0.1 only."""
    command = [rerun_executable()]
    if web:
        command += ["--serve-web", "--web-viewer-port", str(port)]
    return command + ["--bind", LOCALHOST, str(path)]


def web_url(port: int) -> str:
    """The page of the served web viewer, connected to the recording it serves."""
    return f"http://{LOCALHOST}:{port}/?url=rerun%2Bhttp%3A%2F%2F{LOCALHOST}%3A{VIEWER_PORT}%2Fproxy"


def view(run_dir: str | Path, *, web: bool = False, port: int = 9090) -> int:
    """Open a run's recording in the Rerun viewer (native, or ``web``: served on 127.0.0.1:``port``)
    and wait until it is closed (or Ctrl-C); returns the viewer's exit status."""
    path = recording_path(run_dir)
    if web and not 0 < port < 65536:
        raise ConfiguratorError(f"--port must be a TCP port (1..65535), got {port}")
    if not web:
        require_display()
    command = viewer_command(path, web, port)
    if web:
        print(f"serving {path}: open {web_url(port)} (Ctrl-C to stop)", file=sys.stderr)
    try:
        return subprocess.run(command, env=viewer_env(), check=False).returncode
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
    if not _listening(port):
        require_display()
        viewer = subprocess.Popen(
            [rerun_executable(), "--port", str(port), "--bind", LOCALHOST, "--expect-data-soon"],
            env=viewer_env(), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        deadline = time.monotonic() + timeout
        while not _listening(port):
            if viewer.poll() is not None:
                raise ConfiguratorError(f"the Rerun viewer exited at start (status {viewer.returncode}); is there a display? "
                                        "`configurator view RUN_DIR --web` serves it to a browser instead")
            if time.monotonic() > deadline:
                raise ConfiguratorError(f"the Rerun viewer did not start listening on port {port} within {timeout:.0f} s")
            time.sleep(0.1)
    return url


def _listening(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.2)
        return s.connect_ex((LOCALHOST, port)) == 0
