"""The Rerun viewer this package starts: its executable, its environment, ports on 127.0.0.1.

The viewer is the ``rerun`` executable the ``rerun-sdk`` package installs next to this Python.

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
import sys
from pathlib import Path

from .._errors import ConfiguratorError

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


def rerun_binary() -> str:
    """The viewer program itself, not the Python script that runs it as a child (``rerun_cli``
    ships it beside its ``__main__``): a signal sent to it reaches the servers."""
    override = os.environ.get("RERUN_CLI_PATH")  # what the script would run
    if override:
        return override
    try:
        import rerun_cli
    except ImportError:
        return rerun_executable()
    binary = Path(rerun_cli.__file__).with_name("rerun.exe" if sys.platform.startswith("win") else "rerun")
    return str(binary) if binary.is_file() else rerun_executable()


def viewer_env() -> dict[str, str]:
    """The environment of a viewer process: Rerun's analytics off unless the user forces them."""
    env = dict(os.environ)
    if "FORCE_RERUN_ANALYTICS" not in env:
        env.setdefault("CI", "1")
    return env


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now (the system's choice)."""
    with socket.socket() as s:
        s.bind((LOCALHOST, 0))
        return s.getsockname()[1]


def listening(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.2)
        return s.connect_ex((LOCALHOST, port)) == 0
