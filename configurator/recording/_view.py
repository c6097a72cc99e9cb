"""``configurator view RUN_DIR``: open a run's ``candidates.rrd`` in the Rerun viewer.

The viewer is the ``rerun`` executable the ``rerun-sdk`` package installs next to this Python.
``--web`` serves the viewer's offline web build (shipped in the wheel) on 127.0.0.1 instead of
opening a window, and serves the recording as a file beside it (:func:`serve_web`): the page is
``http://127.0.0.1:P/?url=<http://127.0.0.1:F/candidates.rrd>``. A file, not a stream:
``rerun --serve-web FILE`` would stream the recording over gRPC, and the viewer would treat it
as live and follow it; a file plays once to the end of its timeline and stops there, on the
opening design (``_layout.time_panel``). Everything listens on 127.0.0.1 only and needs no
network. Ctrl-C stops the web viewer's process and the file server.

Usage data: the Rerun viewer sends anonymous usage statistics unless told otherwise. Every viewer
this package starts runs with ``CI=1`` in its environment, which Rerun honours by turning its
analytics off for that process ("Analytics disabled on CI"), without touching the user's own
Rerun settings. ``rerun analytics disable`` turns them off for good; set
``FORCE_RERUN_ANALYTICS=1`` to send them anyway.
"""

from __future__ import annotations

import functools
import http.server
import os
import signal
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.parse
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


#: Seconds the web viewer's server may take to listen.
START_TIMEOUT = 30.0
#: Seconds a viewer process may take to go after Ctrl-C before it is killed.
STOP_TIMEOUT = 10.0
#: What to tell a user whose browser has no WebGPU (or a software one that crashes on it).
WEBGL_HINT = "a blank or crashed page (no WebGPU in this browser): open this one instead, which renders with WebGL:"


def viewer_command(path: Path) -> list[str]:
    """The native viewer's command line; its server listens on 127.0.0.1 only."""
    return [rerun_executable(), "--bind", LOCALHOST, str(path)]


def web_viewer_command(port: int, grpc_port: int) -> list[str]:
    """The web viewer's server (the page only, no recording) on 127.0.0.1: ``port`` for the page,
    ``grpc_port`` for the gRPC server it always starts (not Rerun's default, which a live
    ``solve --spawn`` viewer may hold)."""
    return [rerun_executable(), "--serve-web", "--web-viewer-port", str(port), "--port", str(grpc_port),
            "--bind", LOCALHOST]


def web_url(port: int, file_url: str, webgl: bool = False) -> str:
    """The web viewer's page opening the recording at ``file_url``, with WebGL instead of WebGPU
    when ``webgl``."""
    return f"http://{LOCALHOST}:{port}/?url={urllib.parse.quote(file_url, safe='')}" + ("&renderer=webgl" if webgl else "")


class _FileHandler(http.server.SimpleHTTPRequestHandler):
    """Serves the one recording file, readable from the viewer's page on another port (CORS)."""

    def end_headers(self) -> None:
        self.send_header("Access-Control-Allow-Origin", "*")
        super().end_headers()

    def log_message(self, format: str, *args: object) -> None:  # noqa: A002 (the base class's name)
        pass


def free_port() -> int:
    with socket.socket() as s:
        s.bind((LOCALHOST, 0))
        return s.getsockname()[1]


def serve_web(path: Path, port: int) -> int:
    """Serve ``path`` and the web viewer until Ctrl-C (0) or the viewer's server exits (its
    status), then stop both; prints the page's URL and the WebGL fallback."""
    if _listening(port):
        raise ConfiguratorError(f"--port {port} is already in use on {LOCALHOST}; choose another with --port")
    real = path.resolve()  # a run folder links its outputs: serve the folder the file is in
    directory = str(real.parent)
    files = http.server.ThreadingHTTPServer((LOCALHOST, 0), functools.partial(_FileHandler, directory=directory))
    threading.Thread(target=files.serve_forever, daemon=True).start()
    viewer, log = None, None
    try:
        # Its log goes to a file, not a pipe: a long-lived server would fill a pipe nobody reads and block.
        log = tempfile.TemporaryFile()
        viewer = subprocess.Popen(web_viewer_command(port, free_port()), env=viewer_env(), stdin=subprocess.DEVNULL,
                                  stdout=log, stderr=log, start_new_session=True)
        deadline = time.monotonic() + START_TIMEOUT
        while not _listening(port):
            if viewer.poll() is not None:
                log.seek(0)
                message = log.read().decode(errors="replace").strip().splitlines()
                raise ConfiguratorError(f"the Rerun web viewer exited at start (status {viewer.returncode})"
                                        + (f": {message[-1]}" if message else ""))
            if time.monotonic() > deadline:
                raise ConfiguratorError(f"the Rerun web viewer did not listen on port {port} within {START_TIMEOUT:.0f} s")
            time.sleep(0.1)
        file_url = f"http://{LOCALHOST}:{files.server_address[1]}/{urllib.parse.quote(real.name)}"
        print(f"serving {path} (a file, not a stream: the viewer comes to rest on the opening design); Ctrl-C stops\n"
              f"  {web_url(port, file_url)}\n"
              f"{WEBGL_HINT}\n  {web_url(port, file_url, webgl=True)}", flush=True)
        try:
            return viewer.wait()
        except KeyboardInterrupt:
            return 0
    finally:
        if viewer is not None:
            _stop(viewer)
        if log is not None:
            log.close()
        files.shutdown()
        files.server_close()


def _stop(process: subprocess.Popen) -> None:
    """End a process started in its own session, and its children (the rerun wrapper starts the
    viewer binary): SIGINT to the group, then SIGKILL if it does not go."""
    for sig in (signal.SIGINT, signal.SIGKILL):
        try:
            os.killpg(process.pid, sig)
        except ProcessLookupError:
            break
        try:
            process.wait(timeout=STOP_TIMEOUT)
            break
        except subprocess.TimeoutExpired:
            continue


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
