"""A real PostgreSQL server for the tests, started by them, bound to 127.0.0.1 on a free port.

The Debian binaries (``apt-get install postgresql``; .ci/run installs them when missing). PostgreSQL refuses to run as root: as root the server runs as the
``postgres`` user (or ``nobody``) from a data folder it owns.
"""

from __future__ import annotations

import glob
import os
import pwd
import shutil
import socket
import subprocess
import tempfile
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

PASSWORD = "configurator-test"


def _bindir() -> Path | None:
    found = shutil.which("pg_ctl")
    if found:
        return Path(os.path.realpath(found)).parent
    versions = sorted(glob.glob("/usr/lib/postgresql/*/bin/pg_ctl"))
    if versions:
        return Path(versions[-1]).parent
    # The pgserver wheel (test extra) bundles a server: the README's test command needs nothing
    # else on a machine without Debian's packages. Found without importing it (as root its
    # import would create a user of its own).
    import importlib.util

    spec = importlib.util.find_spec("pgserver")
    bundled = Path(spec.origin).parent / "pginstall" / "bin" if spec is not None and spec.origin else None
    return bundled if bundled is not None and (bundled / "pg_ctl").is_file() else None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Server:
    """A running server; ``url(db)`` is its URL for database ``db`` (password authentication)."""

    port: int
    data: Path
    bindir: Path
    user: str | None  # the OS user the server runs as (None: this process's user)
    options: str = ""  # the server options it was started with (port, socket folder)

    def url(self, database: str = "postgres", password: str = PASSWORD) -> str:
        return f"postgresql://postgres:{password}@127.0.0.1:{self.port}/{database}"

    def fresh_database(self) -> str:
        """Create an empty database; returns its URL."""
        import psycopg

        name = f"t_{uuid.uuid4().hex[:12]}"
        with psycopg.connect(self.url(), autocommit=True) as conn:
            conn.execute(f'CREATE DATABASE "{name}"')
        return self.url(name)

    def halt(self) -> None:
        """Stop the server at once (as a crash or a lost network would), keeping its data."""
        _run(self.user, [str(self.bindir / "pg_ctl"), "-D", str(self.data), "-m", "immediate", "stop"], check=False)

    def restart(self) -> None:
        """Start a halted server again on the same port, with the same data; returns once it answers."""
        _run(self.user, [str(self.bindir / "pg_ctl"), "-D", str(self.data), "-o", self.options, "-l",
                         str(self.data.parent / "log"), "-w", "start"])
        _wait(self)

    def statements(self, database: str) -> int:
        """How many statements the server has run for ``database`` so far, from its log (a server
        started with ``start(log_statements=True)``): one per client request, i.e. a round trip."""
        log = self.data.parent / "log"
        prefix = f"[{database}] LOG:  "
        with open(log, errors="replace") as f:
            return sum(line.startswith(prefix) and line[len(prefix):].startswith(("statement: ", "execute "))
                       for line in f)

    def cpu_seconds(self) -> float:
        """CPU time the server has used so far [s]: its main process, its live backends and the
        backends that ended (the kernel adds an ended child's time to its parent's), from /proc."""
        main = int((self.data / "postmaster.pid").read_text().split()[0])
        tick = os.sysconf("SC_CLK_TCK")
        total = 0
        for stat in glob.glob("/proc/[0-9]*/stat"):
            try:
                fields = Path(stat).read_text().rsplit(")", 1)[1].split()
            except OSError:  # ended meanwhile: counted in its parent's children's time
                continue
            pid, ppid = int(Path(stat).parent.name), int(fields[1])
            if pid == main:
                total += sum(int(f) for f in fields[11:15])  # utime stime cutime cstime
            elif ppid == main:
                total += int(fields[11]) + int(fields[12])
        return total / tick

    def stop(self) -> None:
        self.halt()
        shutil.rmtree(self.data.parent, ignore_errors=True)


def _run(user: str | None, argv: list[str], check: bool = True) -> subprocess.CompletedProcess:
    if user is not None:
        argv = ["runuser", "-u", user, "--", *argv]
    return subprocess.run(argv, check=check, capture_output=True, text=True)


def start(log_statements: bool = False) -> Server:
    """Start a throw-away server; raises RuntimeError saying what is missing.

    ``log_statements``: the server logs every statement it runs, with its database
    (``log_statement=all``), for :meth:`Server.statements`.
    """
    bindir = _bindir()
    if bindir is None:
        return _start_pgserver()
    user = None
    if os.geteuid() == 0:
        user = next(u for u in ("postgres", "nobody") if _has_user(u))
    root = Path(tempfile.mkdtemp(prefix="configurator-pg-"))
    data = root / "data"
    pwfile = root / "pw"
    pwfile.write_text(PASSWORD + "\n")
    if user is not None:
        uid = pwd.getpwnam(user).pw_uid
        os.chown(root, uid, -1)
        os.chown(pwfile, uid, -1)
    _run(user, [str(bindir / "initdb"), "-D", str(data), "-U", "postgres", "--auth=scram-sha-256",
                f"--pwfile={pwfile}", "-E", "UTF8", "--no-sync"])
    port = _free_port()
    options = f"-c listen_addresses=127.0.0.1 -c port={port} -c unix_socket_directories={root} -c fsync=off"
    if log_statements:
        options += ' -c log_statement=all -c "log_line_prefix=[%d] "'  # pg_ctl runs it through sh
    _run(user, [str(bindir / "pg_ctl"), "-D", str(data), "-o", options, "-l", str(root / "log"), "-w", "start"])
    server = Server(port, data, bindir, user, options)
    _wait(server)
    return server


def _has_user(name: str) -> bool:
    try:
        pwd.getpwnam(name)
        return True
    except KeyError:
        return False


def _wait(server: Server, seconds: float = 30.0) -> None:
    import psycopg

    deadline = time.monotonic() + seconds
    while True:
        try:
            psycopg.connect(server.url(), connect_timeout=2).close()
            return
        except psycopg.OperationalError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def _start_pgserver() -> Server:
    raise RuntimeError("the PostgreSQL tests need a server's binaries: pip install -e '.[test]' brings the "
                       "pgserver wheel's (Linux, Python < 3.13), or apt-get install postgresql (Debian)")
