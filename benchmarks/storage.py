"""Study storage under load: trials per second, CPU and database round trips a trial, journal file vs PostgreSQL.

One task (the lighting example's catalog and targets, random sampler so that the sampler's cost
does not hide the storage's), ``--trials`` trials on a fresh study per row, with 1, 2 and 4
processes (``--processes``), each row run ``--repeats`` times in turn with the others (the
median is shown: other work on the machine comes and goes). PostgreSQL is a throw-away server
started like the tests do (tests/pgtest.py: Debian binaries, bound to 127.0.0.1, logging every
statement with ``log_statement=all``). Columns:

- ``steady/s``: trials per second while every process ran (:func:`steady_rate`), ``wall/s``
  over the whole ``cf.solve`` (worker start-up, study checks and the final read included);
- ``client ms``: CPU time of the solve's processes a trial (every process, the server not);
- ``server ms``: CPU time of the database server a trial;
- ``trips``: statements the server ran for the row's database a trial (every client request is
  one; the run's opening, checks and final read are in it).

``postgresql-optuna`` is Optuna's own RDBStorage (the project's PostgreSQL path before issue 25,
``CONFIGURATOR_PLAIN_RDB=1``) with 1 process, the baseline of ``postgresql``.

Run from the repository root:

    .venv/bin/python benchmarks/storage.py [--trials 600] [--processes 1,2,4] [--repeats 3]
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import resource
import statistics
import sys
import tempfile
import time
import uuid
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import configurator as cf  # noqa: E402

#: The environment variable that opens PostgreSQL studies on Optuna's RDBStorage as it is
#: (configurator/search/_storage.py, PLAIN_RDB_ENV): the baseline row.
PLAIN_RDB = "CONFIGURATOR_PLAIN_RDB"
#: The trial system attribute naming the process that ran a trial (search/_storage.py, ATTR_OWNER).
OWNER = "configurator:owner"


def _cpu() -> float:
    """CPU seconds of this process and its ended children (the solve's workers)."""
    return sum(getattr(resource.getrusage(who), f) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)
               for f in ("ru_utime", "ru_stime"))


def one(task: cf.Task, trials: int, processes: int, url: str | None, folder: Path) -> tuple[float, int, float | None]:
    """Seconds for ``trials`` trials in ``processes`` processes, how many trials the study holds,
    and the trials per second while every process ran (:func:`steady_rate`)."""
    named = task.with_overrides(trials=trials)
    started = time.perf_counter()
    run = cf.solve(named, out=folder, storage=url, workers=processes, write=False)
    seconds = time.perf_counter() - started
    return seconds, len(run.trials()), steady_rate(run.study.get_trials(deepcopy=False))


def steady_rate(trials: list) -> float | None:
    """Trials per second between the moment every process had finished a trial and the moment
    the first process finished its last, from the trials' completion times (each process stamps
    its own): the search's rate without worker start-up and the uneven end. None when no such
    moment exists (a process ended before the last one started)."""
    by_process: dict[tuple, list] = {}
    for t in trials:
        by_process.setdefault(tuple(t.system_attrs[OWNER]), []).append(t.datetime_complete)
    begin = max(min(times) for times in by_process.values())
    end = min(max(times) for times in by_process.values())
    inside = sum(begin < t.datetime_complete <= end for t in trials)
    return inside / (end - begin).total_seconds() if end > begin and inside >= 10 else None


def _row(storage: str, processes: int, trials: int, base: cf.Task, server, tmp: Path) -> dict:
    # A study and a database of its own per run.
    task = cf.Task.from_dict({**base.document, "name": f"bench-{uuid.uuid4().hex[:8]}"},
                             source=base.path).with_overrides(sampler="random")
    url = None if storage == "journal" else server.fresh_database()
    database = url.rsplit("/", 1)[1] if url else None
    statements, server_cpu, cpu = (server.statements(database) if url else 0), server.cpu_seconds(), _cpu()
    folder = tmp / task.name
    if storage == "postgresql-optuna":
        os.environ[PLAIN_RDB] = "1"
    try:
        seconds, held, steady = one(task, trials, processes, url, folder)
    finally:
        os.environ.pop(PLAIN_RDB, None)
    return {"seconds": seconds, "held": held, "steady": steady, "client": (_cpu() - cpu) / held,
            "server": (server.cpu_seconds() - server_cpu) / held,
            "trips": (server.statements(database) - statements) / held if url else None}


def _median(runs: list[dict], key: str) -> float | None:
    values = [r[key] for r in runs if r[key] is not None]
    return statistics.median(values) if values else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=600)
    parser.add_argument("--processes", default="1,2,4", help="process counts, comma-separated (default 1,2,4)")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    counts = [int(c) for c in args.processes.split(",")]
    base = cf.load_task(ROOT / "examples" / "lighting.toml").with_overrides(sampler="random")
    sys.path.append(str(ROOT / "tests"))
    import pgtest

    server = pgtest.start(log_statements=True)
    plan = [(s, p) for p in counts for s in ("journal", "postgresql")] + [("postgresql-optuna", 1)]
    runs: dict[tuple[str, int], list[dict]] = {key: [] for key in plan}
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for repeat in range(args.repeats):
                for storage, processes in plan:
                    if storage == "postgresql-optuna" and repeat:  # slow, and far from the others: once
                        continue
                    r = _row(storage, processes, args.trials, base, server, Path(tmp))
                    runs[storage, processes].append(r)
                    print(f"{storage:17s} {processes} processes: {r['held']} trials in {r['seconds']:.1f} s", flush=True)
    finally:
        server.stop()
    table = {key: {k: _median(v, k) for k in ("seconds", "held", "steady", "client", "server", "trips")}
             for key, v in runs.items()}
    for row in table.values():
        row["wall"] = row["held"] / row["seconds"]
    print(f"\n{args.trials} trials a run, lighting task, random sampler, {multiprocessing.cpu_count()} cores, "
          f"median of {args.repeats} runs (postgresql-optuna: 1)")
    print(f"{'storage':17s} {'processes':>9s} {'steady/s':>9s} {'vs 1 process':>13s} {'vs journal':>11s} {'wall/s':>7s} "
          f"{'vs journal':>11s} {'client ms':>10s} {'server ms':>10s} {'trips':>6s}")

    def ratio(a: float | None, b: float | None) -> str:
        return f"{a / b:.2f}x" if a is not None and b else "-"

    for (storage, processes), row in table.items():
        ones = table[storage, 1]
        journal = table["journal", processes]
        baseline = table["postgresql-optuna", 1]
        steady = "-" if row["steady"] is None else f"{row['steady']:.1f}"
        trips = "-" if row["trips"] is None else f"{row['trips']:.2f}"
        print(f"{storage:17s} {processes:9d} {steady:>9s} {ratio(row['steady'], ones['steady']):>13s} "
              f"{ratio(row['steady'], journal['steady']):>11s} {row['wall']:7.1f} {ratio(row['wall'], journal['wall']):>11s} "
              f"{1000 * row['client']:10.1f} {1000 * row['server']:10.2f} "
              f"{trips:>6s}")
    pg, base_pg = table["postgresql", 1], table["postgresql-optuna", 1]
    print(f"\npostgresql against Optuna's RDBStorage, 1 process: {ratio(pg['wall'], base_pg['wall'])} trials/s (wall), "
          f"{ratio(base_pg['trips'], pg['trips'])} fewer round trips, {ratio(base_pg['server'], pg['server'])} less "
          "server CPU a trial")
    print(f"postgresql against the journal, 1 process: {ratio(pg['steady'], table['journal', 1]['steady'])} (steady), "
          f"{ratio(pg['wall'], table['journal', 1]['wall'])} (wall)")

if __name__ == "__main__":
    main()
