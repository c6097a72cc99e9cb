"""Processes the tests start: each in its own process group, waited on for a condition (a port,
a line, a file, an exit), and always stopped, also when the test fails (the ``processes``
fixture of tests/conftest.py).

Waiting is on conditions, not budgets. :data:`HANG` only turns a hang into a failure: what is
waited for takes seconds on an idle machine, so a test that reaches it is broken, not slow.
"""

from __future__ import annotations

import os
import queue
import signal
import socket
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path

#: [s] After this long a wait fails as a hang (see the module docstring).
HANG = 300.0
LOCALHOST = "127.0.0.1"


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now, chosen by the system (never a fixed number: another
    viewer may hold it)."""
    with socket.socket() as s:
        s.bind((LOCALHOST, 0))
        return s.getsockname()[1]


def listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(1.0)
        return s.connect_ex((LOCALHOST, port)) == 0


def wait_for(condition: Callable[[], object], what: str, process: subprocess.Popen | None = None) -> object:
    """Poll ``condition`` until it returns a true value (returned); fails if ``process`` exits
    first, or after :data:`HANG`."""
    deadline = time.monotonic() + HANG
    while True:
        value = condition()
        if value:
            return value
        if process is not None and process.poll() is not None:
            raise AssertionError(f"{what}: the process exited first (status {process.returncode})")
        if time.monotonic() > deadline:
            raise AssertionError(f"{what}: not within {HANG:.0f} s, a hang")
        time.sleep(0.05)


def read_lines(process: subprocess.Popen, n: int) -> list[str]:
    """The next ``n`` lines of ``process``'s stdout (a text pipe); fails if it ends first.

    Read by a thread: ``select`` on the pipe cannot see lines already in the file's buffer."""
    lines: queue.Queue[str] = queue.Queue()

    def read() -> None:
        for _ in range(n):
            lines.put(process.stdout.readline())

    threading.Thread(target=read, daemon=True).start()
    got: list[str] = []
    deadline = time.monotonic() + HANG
    while len(got) < n:
        try:
            line = lines.get(timeout=max(0.0, deadline - time.monotonic()))
        except queue.Empty:
            raise AssertionError(f"{n} lines not printed within {HANG:.0f} s: {got}") from None
        if not line:
            raise AssertionError(f"the process ended (status {process.wait()}) after {got}")
        got.append(line)
    return got


def children(pid: int) -> list[int]:
    """Process ids of ``pid``'s children (Linux /proc)."""
    found: list[int] = []
    for task in Path(f"/proc/{pid}/task").glob("*/children"):
        found += [int(c) for c in task.read_text().split()]
    return found


def command_line(pid: int) -> list[str]:
    return Path(f"/proc/{pid}/cmdline").read_bytes().decode().split("\0")[:-1]


def alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie, exited but not yet reaped, counts as gone)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False


class Processes:
    """Starts processes in their own sessions (a signal to the group reaches their children)
    and stops every one still running at :meth:`stop_all`."""

    def __init__(self) -> None:
        self.started: list[subprocess.Popen] = []

    def start(self, argv: list[str], **kwargs: object) -> subprocess.Popen:
        kwargs.setdefault("stdin", subprocess.DEVNULL)
        process = subprocess.Popen(argv, start_new_session=True, **kwargs)
        self.started.append(process)
        return process

    def stop_all(self) -> None:
        """SIGKILL to every started process's group (its children too), then reap them."""
        for process in self.started:
            try:
                os.killpg(process.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            process.wait()
            for pipe in (process.stdin, process.stdout, process.stderr):
                if pipe is not None:
                    pipe.close()
