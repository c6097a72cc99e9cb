"""A lock between processes on a file: one place for the compile cache, the journal and the
output sets (exclusive for writers; shared for a reader that may not write, e.g. ``report`` on a
read-only run folder).

``fcntl.flock`` on POSIX, ``msvcrt.locking`` on Windows (no fcntl there). The operating system
drops either when its holder dies, so a killed process never leaves a lock behind.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Iterator


def lock(fd: int, shared: bool = False) -> None:
    """Block until this process holds the exclusive lock of the open file ``fd``; with ``shared``
    a shared one (readers share it, a writer's exclusive lock waits for them, and they for it),
    which a file opened read-only can take. Windows has no shared lock: readers take none there."""
    try:
        import fcntl
    except ImportError:  # Windows
        if shared:
            return
        import msvcrt

        os.lseek(fd, 0, os.SEEK_SET)
        while True:
            try:
                msvcrt.locking(fd, msvcrt.LK_LOCK, 1)  # retries for 10 s, then raises
                return
            except OSError:
                continue
    fcntl.flock(fd, fcntl.LOCK_SH if shared else fcntl.LOCK_EX)


def unlock(fd: int, shared: bool = False) -> None:
    """Release the lock of :func:`lock` (closing ``fd`` releases it too)."""
    try:
        import fcntl
    except ImportError:  # Windows
        if shared:
            return
        import msvcrt

        os.lseek(fd, 0, os.SEEK_SET)
        msvcrt.locking(fd, msvcrt.LK_UNLCK, 1)
        return
    fcntl.flock(fd, fcntl.LOCK_UN)


@contextlib.contextmanager
def shared_lock(path: str | Path) -> Iterator[None]:
    """Hold the shared lock of ``path`` for the block, opened read-only: nothing is created or
    written (no lock is taken when ``path`` does not exist: no writer ever locked it)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        yield
        return
    try:
        lock(fd, shared=True)
        try:
            yield
        finally:
            unlock(fd, shared=True)
    finally:
        os.close(fd)


@contextlib.contextmanager
def file_lock(path: str | Path) -> Iterator[None]:
    """Hold the exclusive lock of ``path`` (created if missing) for the ``with`` block."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        lock(fd)
        try:
            yield
        finally:
            unlock(fd)
    finally:
        os.close(fd)
