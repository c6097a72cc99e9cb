"""Writing a run's outputs as one set: a reader (or a kill -9) never sees a mix of two writes.

The set is written into a fresh folder ``.outputs/set-<n>``; publishing it is one atomic rename
of the symbolic link ``.outputs/current``. The names people open (``pareto.json``,
``trials.csv``, ``designs/`` ...) are links through ``.outputs/current``, made once, so they
always show the latest complete set. The study file is not part of the set and never moves.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import time
from pathlib import Path
from typing import Iterator

from .._lock import file_lock

#: The folder of output sets inside a run folder, and the link to the current one.
OUTPUTS_DIR, CURRENT = ".outputs", "current"


@contextlib.contextmanager
def output_set(run_dir: Path) -> Iterator[Path]:
    """Yield an empty folder to write a complete output set into; published when the block ends.

    An exception in the block publishes nothing (the previous set stays). Writers of one run
    folder take turns (an ``flock``, released by the kernel if the writer is killed).
    """
    base = Path(run_dir) / OUTPUTS_DIR
    base.mkdir(parents=True, exist_ok=True)
    with file_lock(base / ".lock"):
        _remove_unpublished(base)
        staging = base / f"new-{os.getpid()}"
        staging.mkdir()
        try:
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
        _link_names(Path(run_dir), published)
        _remove_unpublished(base)


def current_set(run_dir: Path) -> Path | None:
    """The folder of the published output set, or None before the first write."""
    link = Path(run_dir) / OUTPUTS_DIR / CURRENT
    return link.resolve() if link.is_symlink() and link.resolve().is_dir() else None


def _remove_unpublished(base: Path) -> None:
    """Every set but the current one: older sets, and sets a killed writer left half-written."""
    keep = os.readlink(base / CURRENT) if (base / CURRENT).is_symlink() else None
    for entry in base.iterdir():
        if entry.name in (CURRENT, ".lock", keep):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)


def _link_names(run_dir: Path, published: Path) -> None:
    """Make ``run_dir/<name>`` a link through ``.outputs/current`` for each entry of the set.

    Links already right are left alone, so after the first write nothing here changes; names
    the new set no longer has are unlinked. A regular file or folder from before output sets
    (an older version's run folder) is replaced.
    """
    names = {p.name for p in published.iterdir()}
    for name in sorted(names):
        path = run_dir / name
        target = f"{OUTPUTS_DIR}/{CURRENT}/{name}"
        if path.is_symlink() and os.readlink(path) == target:
            continue
        if path.is_dir() and not path.is_symlink():
            aside = run_dir / OUTPUTS_DIR / f"old-{name}-{os.getpid()}"
            os.rename(path, aside)  # removed with the unpublished sets
        tmp = run_dir / f".{name}.link{os.getpid()}"
        tmp.unlink(missing_ok=True)
        os.symlink(target, tmp)
        os.replace(tmp, path)
    for path in run_dir.iterdir():
        if path.is_symlink() and os.readlink(path).startswith(f"{OUTPUTS_DIR}/{CURRENT}/") and path.name not in names:
            path.unlink()
