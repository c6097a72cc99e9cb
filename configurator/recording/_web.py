"""``configurator view RUN_DIR --web``: the Rerun web viewer and the recording, served on 127.0.0.1.

The web viewer's offline build (shipped in the wheel) is served by ``rerun --serve-web``, and the
recording as a file beside it (:func:`serve_web`): the page is
``http://127.0.0.1:P/?url=<http://127.0.0.1:F/candidates.rrd>``. A file, not a stream:
``rerun --serve-web FILE`` would stream the recording over gRPC, and the viewer would treat it
as live and follow it; a file plays once to the end of its timeline and stops there, on the
opening design (``_layout.time_panel``). Everything listens on 127.0.0.1 only and needs no
network.

What is served, to any web page the user has open as much as to the viewer: the viewer's own page
and assets (Rerun's server) and one file, the recording, at ``/candidates.rrd`` only, and only if
it resolves inside the run folder (its outputs are links through ``.outputs/current/``, inside
it; a link out of the folder is refused). No other path, no directory listing; the cross-origin
header names the viewer's page only. Ctrl-C, SIGTERM and SIGHUP stop the web viewer's process
(and its gRPC server) and the file server; on Linux the viewer also goes if this process is
killed outright.
"""

from __future__ import annotations

import ctypes
import http.server
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import urllib.parse
from pathlib import Path

from .._errors import ConfiguratorError
from .._files import RECORDING_NAME
from ._rerun import LOCALHOST, free_port, listening, rerun_binary, viewer_env

#: Seconds the web viewer's server may take to listen.
START_TIMEOUT = 30.0
#: Seconds a viewer process may take to go after Ctrl-C before it is killed.
STOP_TIMEOUT = 10.0
#: What to tell a user whose browser has no WebGPU (or a software one that crashes on it).
WEBGL_HINT = "a blank or crashed page (no WebGPU in this browser): open this one instead, which renders with WebGL:"


def web_viewer_command(port: int, grpc_port: int) -> list[str]:
    """The web viewer's server (the page only, no recording) on 127.0.0.1: ``port`` for the page,
    ``grpc_port`` for the gRPC server it always starts (not Rerun's default, which a live
    ``solve --spawn`` viewer may hold)."""
    return [rerun_binary(), "--serve-web", "--web-viewer-port", str(port), "--port", str(grpc_port),
            "--bind", LOCALHOST]


def web_url(port: int, file_url: str, webgl: bool = False) -> str:
    """The web viewer's page opening the recording at ``file_url``, with WebGL instead of WebGPU
    when ``webgl``."""
    return f"http://{LOCALHOST}:{port}/?url={urllib.parse.quote(file_url, safe='')}" + ("&renderer=webgl" if webgl else "")


def served_file(path: Path) -> Path:
    """The file a run folder's recording ``path`` resolves to, which must lie inside the run
    folder (``path.parent``): a link out of it would serve a file the run did not write."""
    folder = path.parent.resolve()
    real = path.resolve()
    if not real.is_relative_to(folder):
        raise ConfiguratorError(f"{path} leads out of its run folder (to {real}); --web serves only a recording "
                                f"inside the run folder")
    if not real.is_file():
        raise ConfiguratorError(f"{path}: no recording in this run folder (run `configurator solve` without --no-recording)")
    return real


class _RecordingServer(http.server.ThreadingHTTPServer):
    """The file server: ``recording`` (a run folder's ``candidates.rrd``) at ``/candidates.rrd``
    and nothing else; ``origins`` may read it from another port (the viewer's page)."""

    daemon_threads = True

    def __init__(self, recording: Path, origins: tuple[str, ...]) -> None:
        super().__init__((LOCALHOST, 0), _RecordingHandler)
        self.recording, self.origins = recording, origins

    @property
    def url(self) -> str:
        return f"http://{LOCALHOST}:{self.server_address[1]}/{urllib.parse.quote(RECORDING_NAME)}"


class _RecordingHandler(http.server.BaseHTTPRequestHandler):
    """GET and HEAD of ``/candidates.rrd``: the recording, resolved again at each request (a
    resumed run relinks its outputs) and served only while inside the run folder; any other
    path, method or host: an error without content."""

    server: _RecordingServer

    def do_GET(self) -> None:  # noqa: N802 (the base class's names)
        self._answer(body=True)

    def do_HEAD(self) -> None:  # noqa: N802
        self._answer(body=False)

    def _answer(self, body: bool) -> None:
        # The Host header: a page whose own name was made to point at 127.0.0.1 (DNS rebinding)
        # sends its name, not ours.
        if self.headers.get("Host") != f"{LOCALHOST}:{self.server.server_address[1]}":
            return self.send_error(403)
        if self.path != "/" + urllib.parse.quote(RECORDING_NAME):
            return self.send_error(404)
        try:
            file = served_file(self.server.recording).open("rb")
        except (ConfiguratorError, OSError):
            return self.send_error(404)
        with file:
            self.send_response(200)
            self.send_header("Content-Type", "application/octet-stream")
            self.send_header("Content-Length", str(os.fstat(file.fileno()).st_size))
            self.end_headers()
            if body:
                shutil.copyfileobj(file, self.wfile)

    def end_headers(self) -> None:
        origin = self.headers.get("Origin")
        if origin in self.server.origins:
            self.send_header("Access-Control-Allow-Origin", origin)
            self.send_header("Vary", "Origin")
        super().end_headers()

    def log_message(self, format: str, *args: object) -> None:  # noqa: A002 (the base class's name)
        pass


#: Signals that stop ``view --web`` (and every server it started), as Ctrl-C does.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class _Stopped(Exception):
    """A stop signal arrived (raised in the main thread by its handler)."""


def serve_web(path: Path, port: int) -> int:
    """Serve the recording ``path`` (a run folder's, :func:`served_file`) and the web viewer
    until Ctrl-C, SIGTERM or SIGHUP (0) or the viewer's server exits (its status), then stop
    both; prints the page's URL and the WebGL fallback."""
    if listening(port):
        raise ConfiguratorError(f"--port {port} is already in use on {LOCALHOST}; choose another with --port")
    served_file(path)
    main = threading.current_thread() is threading.main_thread()  # signal handlers live there only
    previous: dict[int, object] = {}
    files, serving, viewer, log = None, None, None, None
    try:
        for sig in STOP_SIGNALS if main else ():
            previous[sig] = signal.signal(sig, _raise_stopped)
        files = _RecordingServer(path, (f"http://{LOCALHOST}:{port}", f"http://localhost:{port}"))
        # Its log goes to a file, not a pipe: a long-lived server would fill a pipe nobody reads and block.
        log = tempfile.TemporaryFile()
        # Started before the file server's thread: preexec_fn runs in the forked child.
        viewer = subprocess.Popen(web_viewer_command(port, free_port()), env=viewer_env(), stdin=subprocess.DEVNULL,
                                  stdout=log, stderr=log, start_new_session=True, preexec_fn=_die_with_parent())
        serving = threading.Thread(target=files.serve_forever, daemon=True)
        serving.start()
        deadline = time.monotonic() + START_TIMEOUT
        while not listening(port):
            if viewer.poll() is not None:
                log.seek(0)
                message = log.read().decode(errors="replace").strip().splitlines()
                raise ConfiguratorError(f"the Rerun web viewer exited at start (status {viewer.returncode})"
                                        + (f": {message[-1]}" if message else ""))
            if time.monotonic() > deadline:
                raise ConfiguratorError(f"the Rerun web viewer did not listen on port {port} within {START_TIMEOUT:.0f} s")
            time.sleep(0.1)
        print(f"serving {path} (a file, not a stream: the viewer comes to rest on the opening design); Ctrl-C stops\n"
              f"  {web_url(port, files.url)}\n"
              f"{WEBGL_HINT}\n  {web_url(port, files.url, webgl=True)}", flush=True)
        return viewer.wait()
    except (KeyboardInterrupt, _Stopped):
        return 0
    finally:
        for sig in previous:  # a second signal must not cut the clean-up short
            signal.signal(sig, signal.SIG_IGN)
        if viewer is not None:
            _stop(viewer)
        if log is not None:
            log.close()
        if files is not None:
            if serving is not None:
                files.shutdown()  # waits for serve_forever, so only once it runs
            files.server_close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _raise_stopped(signum: int, frame: object) -> None:
    raise _Stopped(signum)


def _die_with_parent():
    """A ``preexec_fn`` that has Linux send SIGTERM to the child when this process dies (killed
    outright included), so no web viewer outlives us; None elsewhere."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl  # looked up here: only the call runs in the child
    except (OSError, AttributeError):
        return None
    pr_set_pdeathsig = 1  # <linux/prctl.h>

    def preexec() -> None:
        prctl(pr_set_pdeathsig, int(signal.SIGTERM))

    return preexec


def _stop(process: subprocess.Popen) -> None:
    """End a process started in its own session, and any children it has: SIGINT to the group,
    then SIGKILL if it does not go within :data:`STOP_TIMEOUT`."""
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
