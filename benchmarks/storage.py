"""Study storage under load: trials per second with 1 and 8 processes, journal file vs PostgreSQL.

One task (the lighting example's catalog and targets, random sampler so that the sampler's cost
does not hide the storage's), ``--trials`` trials on one fresh study per row, wall time of the
whole ``cf.solve`` (worker start-up included). PostgreSQL is ``--url`` (a database to fill; each
row uses a study of its own), else a throw-away server started like the tests do
(tests/pgtest.py: Debian binaries, bound to 127.0.0.1). Run from the repository root:

    .venv/bin/python benchmarks/storage.py [--trials 400] [--processes 8] [--url postgresql://...]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import uuid
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import configurator as cf  # noqa: E402


def one(task: cf.Task, trials: int, processes: int, url: str | None, folder: Path) -> tuple[float, int]:
    """Seconds for ``trials`` trials in ``processes`` processes, and how many trials the study holds."""
    named = task.with_overrides(trials=trials)
    started = time.perf_counter()
    run = cf.solve(named, out=folder, storage=url, workers=processes, write=False)
    seconds = time.perf_counter() - started
    return seconds, len(run.trials())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=400)
    parser.add_argument("--processes", type=int, default=8)
    parser.add_argument("--url", help="a PostgreSQL database URL (default: start a throw-away server)")
    args = parser.parse_args()
    base = cf.load_task(ROOT / "examples" / "lighting.toml").with_overrides(sampler="random")
    server = None
    url = args.url
    if url is None:
        sys.path.insert(0, str(ROOT / "tests"))
        import pgtest

        server = pgtest.start()
        url = server.fresh_database()
    rows = []
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for storage, where in (("journal", None), ("postgresql", url)):
                for processes in (1, args.processes):
                    # A study name of its own per row: the same database serves every row.
                    task = cf.Task.from_dict({**base.document, "name": f"bench-{uuid.uuid4().hex[:8]}"},
                                             source=base.path)
                    task = task.with_overrides(sampler="random")
                    seconds, held = one(task, args.trials, processes, where, Path(tmp) / task.name)
                    rows.append((storage, processes, seconds, held))
                    print(f"{storage:10s} {processes} processes: {held} trials in {seconds:.1f} s", flush=True)
    finally:
        if server is not None:
            server.stop()
    journal_1 = next(r[2] for r in rows if r[0] == "journal" and r[1] == 1)
    pg_1 = next(r[2] for r in rows if r[0] == "postgresql" and r[1] == 1)
    print(f"\n{args.trials} trials, {args.processes} processes max, lighting task, random sampler")
    print(f"{'storage':10s} {'processes':>9s} {'trials/s':>9s} {'vs 1 process':>13s} {'vs journal':>11s}")
    for storage, processes, seconds, held in rows:
        same_1 = journal_1 if storage == "journal" else pg_1
        journal = next(r[2] for r in rows if r[0] == "journal" and r[1] == processes)
        print(f"{storage:10s} {processes:9d} {held / seconds:9.2f} {same_1 / seconds:12.2f}x {journal / seconds:10.2f}x")


if __name__ == "__main__":
    main()
