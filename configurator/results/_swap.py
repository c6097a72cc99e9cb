"""Writing a run's outputs as one set: a reader (or a kill -9) never sees a mix of two writes.

The set is written into a fresh folder ``.outputs/new-<pid>``; publishing it is one atomic
rename of the symbolic link ``.outputs/current``. The names people open (``pareto.json``,
``trials.csv``, ``designs/`` ...) are links through ``.outputs/current``, made once, so they
always show the latest complete set. The study file is not part of the set and never moves.

A user's files are never moved or removed: :func:`check_run_folder` refuses a folder that is
not a run folder (unless it is empty) and a run folder where one of the names a set publishes
is a file or folder of the user's (anything but our link).
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import time
from pathlib import Path
from typing import Iterator

from .._errors import ConfiguratorError, OutputError
from .._files import CATALOG_COPY, JOURNAL_NAME, OUTPUT_NAMES, OUTPUTS_DIR, OUTPUTS_LOCK, RUN_INFO, TASK_COPY
from .._lock import file_lock

#: The link to the current set inside ``.outputs``.
CURRENT = "current"
#: What the folder holds when it is a run folder of ours (any one of them).
_MARKS = (JOURNAL_NAME, RUN_INFO, f"{OUTPUTS_DIR}/{OUTPUTS_LOCK}")
#: Names listed when a folder is refused.
_SHOWN = 4


def check_run_folder(run_dir: Path) -> None:
    """Refuse (:class:`ConfiguratorError`, one line) a run folder whose outputs would replace a user's files.

    Allowed: no folder yet, an empty folder, or a run folder of ours (a study journal, a
    run.json or an ``.outputs`` folder) whose output names are absent or our own links.
    """
    run_dir = Path(run_dir)
    if not run_dir.exists() and not run_dir.is_symlink():
        return
    if not run_dir.is_dir():
        raise ConfiguratorError(f"{run_dir}: the run folder (--out) must be a folder; this is a file")
    entries = sorted(p.name + ("/" if p.is_dir() and not p.is_symlink() else "") for p in run_dir.iterdir())
    if not entries:
        return
    if not any((run_dir / mark).exists() or (run_dir / mark).is_symlink() for mark in _MARKS):
        shown = ", ".join(entries[:_SHOWN]) + (f" and {len(entries) - _SHOWN} more" if len(entries) > _SHOWN else "")
        raise ConfiguratorError(f"{run_dir}: not a configurator run folder and not empty (it holds {shown}); "
                                "give a new or empty folder as the run folder (--out)")
    for name in OUTPUT_NAMES:
        path = run_dir / name
        if (path.exists() or path.is_symlink()) and not _ours(run_dir, name):
            kind = "folder" if path.is_dir() and not path.is_symlink() else "file"
            raise ConfiguratorError(f"{path}: a {kind} configurator did not make, where the run writes its "
                                    f"{name} (a link into {OUTPUTS_DIR}/{CURRENT}); move it away or give another "
                                    "run folder (--out)")


@contextlib.contextmanager
def output_set(run_dir: Path, carry: bool = False) -> Iterator[Path]:
    """Yield an empty folder to write a complete output set into; published when the block ends.

    With ``carry`` the folder starts with the current set's files but the task copy (hard
    links: a published file is never written again), so writing a new task copy keeps the rest.
    An exception in the block publishes nothing (the previous set stays); a failing write
    (disk full, read-only, permissions) is an :class:`OutputError` naming the run folder's file.
    Writers of one run folder take turns (an ``flock``, released by the kernel if the writer is
    killed).
    """
    run_dir = Path(run_dir)
    check_run_folder(run_dir)
    base = run_dir / OUTPUTS_DIR
    staging = base / f"new-{os.getpid()}"
    try:
        base.mkdir(parents=True, exist_ok=True)
        with file_lock(base / OUTPUTS_LOCK):
            _remove_unpublished(base)
            staging.mkdir()
            try:
                current = current_set(run_dir)
                if carry and current is not None:
                    shutil.copytree(current, staging, copy_function=_link_or_copy, dirs_exist_ok=True,
                                    ignore=lambda folder, names: {TASK_COPY, CATALOG_COPY, RUN_INFO} & set(names))
                yield staging
            except BaseException:
                shutil.rmtree(staging, ignore_errors=True)
                raise
            published = base / f"set-{time.time_ns()}"
            os.rename(staging, published)
            link = base / f".{CURRENT}.{os.getpid()}"
            link.unlink(missing_ok=True)
            os.symlink(published.name, link)
            os.replace(link, base / CURRENT)  # the moment the new set becomes the run's outputs
            _link_names(run_dir, published)
            _remove_unpublished(base)
    except OSError as exc:
        if exc.filename is None and exc.errno not in _ADVICE:
            raise  # not a file write (a lost connection, say): the caller's error as it is
        raise _output_error(run_dir, staging, exc) from None


def current_set(run_dir: Path) -> Path | None:
    """The folder of the published output set, or None before the first write."""
    link = Path(run_dir) / OUTPUTS_DIR / CURRENT
    return link.resolve() if link.is_symlink() and link.resolve().is_dir() else None


def _ours(run_dir: Path, name: str) -> bool:
    path = run_dir / name
    return path.is_symlink() and os.readlink(path) == f"{OUTPUTS_DIR}/{CURRENT}/{name}"


def _link_or_copy(source: str, target: str) -> None:
    try:
        os.link(source, target)
    except OSError:  # a file system without hard links
        shutil.copy2(source, target)


#: What to do about a failed write, by errno.
_ADVICE = {errno.ENOSPC: "free space on that disk", errno.EDQUOT: "free space within your quota",
           errno.EROFS: "the file system is read-only: copy the run folder to a writable place",
           errno.EACCES: "make the run folder writable", errno.EPERM: "make the run folder writable",
           errno.EFBIG: "raise the file size limit (ulimit -f)"}


def _output_error(run_dir: Path, staging: Path, exc: OSError) -> OutputError:
    """The failed write as one line: the run folder's file (not the staging copy) and what to do."""
    name = Path(exc.filename) if exc.filename else staging
    with contextlib.suppress(ValueError):
        parts = name.relative_to(staging).parts  # none: the staging folder itself
        name = run_dir / Path(*[p.split(".tmp")[0].lstrip(".") if p.startswith(".") else p for p in parts]) \
            if parts else run_dir / OUTPUTS_DIR  # a writer that named no file (matplotlib's savefig): the set's folder
    advice = _ADVICE.get(exc.errno, "fix the cause")
    return OutputError(f"could not write {name}: {exc.strerror or exc}; the study is intact and the outputs "
                       f"written before are kept: {advice}, then run `configurator report {run_dir}`")


def _remove_unpublished(base: Path) -> None:
    """Every set but the current one: older sets, and sets a killed writer left half-written."""
    keep = os.readlink(base / CURRENT) if (base / CURRENT).is_symlink() else None
    for entry in base.iterdir():
        if entry.name in (CURRENT, OUTPUTS_LOCK, keep):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)


def _link_names(run_dir: Path, published: Path) -> None:
    """Make ``run_dir/<name>`` a link through ``.outputs/current`` for each entry of the set.

    Links already right are left alone, so after the first write nothing here changes; names
    the new set no longer has are unlinked. A file or folder of the user's under one of the
    names (made while the search ran, after :func:`check_run_folder`) is left as it is.
    """
    names = {p.name for p in published.iterdir()}
    for name in sorted(names):
        path = run_dir / name
        target = f"{OUTPUTS_DIR}/{CURRENT}/{name}"
        if path.is_symlink() and os.readlink(path) == target:
            continue
        if path.exists() or path.is_symlink():
            continue  # not ours: never replaced
        tmp = run_dir / f".{name}.link{os.getpid()}"
        tmp.unlink(missing_ok=True)
        os.symlink(target, tmp)
        os.replace(tmp, path)
    for path in run_dir.iterdir():
        if path.is_symlink() and os.readlink(path).startswith(f"{OUTPUTS_DIR}/{CURRENT}/") and path.name not in names:
            path.unlink()
