"""Study storage under load: trials per second and database round trips, journal file vs PostgreSQL.

One task (the lighting example's catalog and targets, random sampler so that the sampler's cost
does not hide the storage's), ``--trials`` trials on one fresh study per row, wall time of the
whole ``cf.solve`` (worker start-up, study checks and reading the results included), with 1, 2
and 4 processes (``--processes``). PostgreSQL is a throw-away server started like the tests do
(tests/pgtest.py: Debian binaries, bound to 127.0.0.1) that logs every statement
(``log_statement=all``): ``round trips/trial`` is the statements it ran for the row's database
over the trials (every client request is one; the run's own opening, checks and final read of
the study are in it). ``--url`` uses a
database of yours instead (no round-trip count). The baseline row ``postgresql-optuna`` is
Optuna's own RDBStorage (the project's storage before issue 25) with 1 process. Run from the
repository root:

    .venv/bin/python benchmarks/storage.py [--trials 400] [--processes 1,2,4] [--url postgresql://...]
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
import tempfile
import time
import uuid
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import configurator as cf  # noqa: E402


def _baseline(task: cf.Task, trials: int, url: str, folder: str, out: "multiprocessing.Queue") -> None:
    """One process on Optuna's own RDBStorage (in a process of its own: the switch is module state)."""
    from configurator.search import _storage

    _storage.BATCHED_POSTGRES = False
    out.put(one(task, trials, 1, url, Path(folder)))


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
    parser.add_argument("--processes", default="1,2,4", help="process counts, comma-separated (default 1,2,4)")
    parser.add_argument("--url", help="a PostgreSQL database URL (default: start a throw-away server)")
    args = parser.parse_args()
    counts = [int(c) for c in args.processes.split(",")]
    base = cf.load_task(ROOT / "examples" / "lighting.toml").with_overrides(sampler="random")
    server = None
    url = args.url
    if url is None:
        sys.path.append(str(ROOT / "tests"))
        import pgtest

        server = pgtest.start(log_statements=True)
    rows = []  # (storage, processes, seconds, trials held, round trips a trial or None)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            plan = [("journal", p) for p in counts] + [("postgresql", p) for p in counts] + [("postgresql-optuna", 1)]
            for storage, processes in plan:
                # A study (and database) of its own per row.
                task = cf.Task.from_dict({**base.document, "name": f"bench-{uuid.uuid4().hex[:8]}"},
                                         source=base.path).with_overrides(sampler="random")
                where = None if storage == "journal" else (url or server.fresh_database())
                before = server.statements(where.rsplit("/", 1)[1]) if server and where else 0
                folder = Path(tmp) / task.name
                if storage == "postgresql-optuna":
                    out = multiprocessing.get_context("spawn").Queue()
                    proc = multiprocessing.get_context("spawn").Process(
                        target=_baseline, args=(task, args.trials, where, str(folder), out))
                    proc.start()
                    seconds, held = out.get()
                    proc.join()
                else:
                    seconds, held = one(task, args.trials, processes, where, folder)
                trips = (server.statements(where.rsplit("/", 1)[1]) - before) / held if server and where else None
                rows.append((storage, processes, seconds, held, trips))
                print(f"{storage:17s} {processes} processes: {held} trials in {seconds:.1f} s"
                      + (f", {trips:.1f} round trips a trial" if trips is not None else ""), flush=True)
    finally:
        if server is not None:
            server.stop()
    print(f"\n{args.trials} trials a row, lighting task, random sampler, {multiprocessing.cpu_count()} cores")
    print(f"{'storage':17s} {'processes':>9s} {'trials/s':>9s} {'vs 1 process':>13s} {'vs journal':>11s} "
          f"{'round trips/trial':>18s}")
    for storage, processes, seconds, held, trips in rows:
        same_1 = next(r for r in rows if r[0] == storage and r[1] == 1)
        journal = next(r for r in rows if r[0] == "journal" and r[1] == processes)
        print(f"{storage:17s} {processes:9d} {held / seconds:9.2f} {(held / seconds) / (same_1[3] / same_1[2]):12.2f}x "
              f"{(held / seconds) / (journal[3] / journal[2]):10.2f}x {'-' if trips is None else f'{trips:.2f}':>18s}")


if __name__ == "__main__":
    main()
