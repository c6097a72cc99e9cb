"""``configurator solve TASK``: validate everything first, then search, then write the outputs.

Nothing touches the run folder until the task, the catalog and the options are all valid.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import threading
from pathlib import Path

import configurator as cf

from .._errors import RunFailed


class Progress:
    """Progress bar: trials done, share feasible, front size and hypervolume.

    ``front`` counts distinct designs (``Design.key()``) on the fronts of each joint count: the
    set ``pareto.json`` and the summary list (``results.pareto_designs``), of this process's trials.
    The hypervolume's reference point is 1.1 x the worst feasible (E_x, E_tau) seen so far, so
    it shows progress within a run, not a number to compare between runs.
    """

    def __init__(self, total: int, quiet: bool) -> None:
        self.points: list[tuple[float, float]] = []
        self.front: list["cf.TrialRecord"] = []  # the fronts so far: a design enters once
        self.seen: set[tuple] = set()
        self.feasible = 0
        self.done = 0
        self.bar = None
        if not quiet:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="trial", dynamic_ncols=True, file=sys.stderr)

    def __call__(self, row: "cf.TrialRecord") -> None:
        from ..results._results import pareto_designs

        self.done += 1
        if row.feasible:
            self.feasible += 1
            key = row.design.key()
            if key not in self.seen:  # a repeated design is the same design: counted once
                self.seen.add(key)
                self.points.append((row.result.e_x, row.result.e_tau))
                # The fronts of the designs so far are the fronts of the last fronts and the new one.
                self.front = [r for r, _ in pareto_designs(self.front + [row])]
        if self.bar is None:
            return
        self.bar.update(1)
        if self.done % 10 == 0 or self.done == self.bar.total:
            hv = 0.0
            if self.points:
                worst = [1.1 * max(p[k] for p in self.points) + 1e-9 for k in (0, 1)]
                hv = cf.hypervolume(self.points, worst)
            self.bar.set_postfix(feasible=f"{self.feasible / self.done:.0%}", front=len(self.front), hv=f"{hv:.3g}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def prepare(args: argparse.Namespace) -> tuple["cf.Task", Path]:
    """Every check that can fail on user input, before anything is written."""
    from grammar import Grammar, load_catalog

    task = cf.load_task(args.task).with_overrides(trials=args.trials, seed=args.seed, joints=args.joints,
                                                  sampler=args.sampler)
    Grammar(load_catalog(task.catalog_path))
    if args.workers < 1:
        raise cf.TaskError("command line", "", "--workers", f"must be >= 1, got {args.workers}")
    if args.storage and "://" not in args.storage:
        raise cf.TaskError("command line", "", "--storage", f"must be a database URL such as sqlite:///study.db or postgresql://host/db, got {args.storage!r}")
    run_dir = Path(args.out) if args.out else Path("runs") / task.name
    if run_dir.exists() and not run_dir.is_dir():
        raise cf.TaskError("command line", "", "--out", f"must be a folder, {run_dir} is a file")
    return task, run_dir


def solve_command(args: argparse.Namespace) -> int:
    """Search, then write the outputs of what is done, however the search ended.

    SIGINT and SIGTERM end it after the trials under way (in every worker process); a second
    signal ends it at once. Exit 130 / 143 with one line saying how to resume; an error that is
    not a candidate's own failure: the outputs of the finished trials, one line, exit 1.
    """
    import signal

    task, run_dir = prepare(args)
    print_warnings(_task_warnings(task))
    if getattr(args, "new", False):
        from ..search._storage import move_study_aside

        aside = move_study_aside(run_dir, args.storage, task.name)
        if aside is not None and not args.quiet:
            print(f"configurator: the old study is kept as {aside}", file=sys.stderr)
    stop = threading.Event()
    received: list[int] = []

    def on_signal(number: int, frame: object) -> None:
        received.append(number)
        stop.set()
        # A second signal: the default action (KeyboardInterrupt / termination) at once.
        signal.signal(number, signal.default_int_handler if number == signal.SIGINT else signal.SIG_DFL)

    previous = {n: signal.signal(n, on_signal) for n in (signal.SIGINT, signal.SIGTERM)}
    progress = Progress(task.trials, args.quiet)
    failure: Exception | None = None
    try:
        run = cf.solve(task, out=run_dir, storage=args.storage, workers=args.workers, on_trial=progress,
                       write=False, stop=stop, spawn_viewer=bool(getattr(args, "spawn", False)))
    except (cf.ConfiguratorError, *_grammar_errors()) as exc:
        if not isinstance(exc, RunFailed):
            raise  # bad input, a changed task, a storage that cannot be opened: nothing to write
        failure = exc
    except Exception as exc:  # a bug or a lost storage: keep what is done, then say so
        failure = exc
    finally:
        progress.close()
        for n, handler in previous.items():
            signal.signal(n, handler)
    if failure is not None:
        run = _run_or_none(run_dir, task, args.storage)
    # With --spawn the viewer already has every candidate, streamed live: write the file only.
    if run is not None:
        run.write(recording=not getattr(args, "no_recording", False))
    if failure is not None:
        if getattr(args, "debug", False):
            print(getattr(failure, "detail", "") or "", end="", file=sys.stderr)
            raise failure
        kept = f"; the {len(run.trials())} finished trials are kept and written" if run is not None else ""
        what = str(failure) if isinstance(failure, RunFailed) else f"{type(failure).__name__}: {failure}"
        print(f"configurator: the search stopped: {what.splitlines()[0] if what else type(failure).__name__}{kept} "
              "(--debug shows the traceback)", file=sys.stderr)
        return 1
    if not args.quiet:
        _summary(run)
    print_warnings(_front_warnings(run))
    if received:
        name = signal.Signals(received[0]).name
        print(f"configurator: stopped by {name} after {len(run.trials())} trials, outputs written to {run_dir}; "
              f"resume with: {_resume_command(args, run_dir)}", file=sys.stderr)
        return 128 + received[0]
    return 0


def report_command(args: argparse.Namespace) -> int:
    """``configurator report RUN_DIR``: the outputs again from the study, as one set; no trials added."""
    run = cf.open_run(Path(args.run_dir), storage=args.storage)
    run.write(recording=not args.no_recording)
    if not args.quiet:
        _summary(run)
    print_warnings(_front_warnings(run))
    return 0


def _task_warnings(task: "cf.Task") -> list[str]:
    from grammar import Grammar, load_catalog

    from ..results._warnings import task_warnings

    return task_warnings(task, Grammar(load_catalog(task.catalog_path)))


def _front_warnings(run: "cf.Run") -> list[str]:
    from ..results._warnings import front_warnings

    return front_warnings(run.task, run.trials())


def _grammar_errors() -> tuple[type[Exception], ...]:
    from grammar import GrammarError

    return (GrammarError,)


def _run_or_none(run_dir: Path, task: "cf.Task", storage: str | None) -> "cf.Run | None":
    """The run, when its study exists and can still be read."""
    try:
        run = cf.open_run(run_dir, task, storage)
        run.study
        return run
    except Exception:  # noqa: BLE001 - the storage itself may be what failed: nothing to write then
        return None


def _resume_command(args: argparse.Namespace, run_dir: Path) -> str:
    from ..search._storage import describe_url

    parts = ["configurator", "solve", shlex.quote(str(args.task)), "--out", shlex.quote(str(run_dir))]
    if args.storage:
        parts += ["--storage", shlex.quote(describe_url(args.storage))]
    if args.workers > 1:
        parts += ["--workers", str(args.workers)]
    return " ".join(parts)


#: Front designs the summary lists (spread along the front); pareto.json has them all.
SUMMARY_LINES = 10


def shown_path(path: Path) -> str:
    """``path`` as the user can open it from where they stand: relative to the working folder
    when inside it, else absolute."""
    # abspath, not resolve: the run folder's outputs are symlinks into the published set, and
    # the user should see the names that stay.
    absolute = Path(os.path.abspath(path))
    try:
        return str(absolute.relative_to(Path.cwd()))
    except ValueError:
        return str(absolute)


def _length(metres: float) -> str:
    """A length for people: mm below 1 m, else m (below a micrometre: the objectives' resolution)."""
    if abs(metres) < 1e-6:
        return "< 0.001 mm"
    return f"{1000 * metres:.3g} mm" if abs(metres) < 1.0 else f"{metres:.3g} m"


def print_warnings(lines: list[str]) -> None:
    """Warnings on stderr, one line each (printed with --quiet too: they are not progress)."""
    for line in lines:
        print(f"configurator: warning: {line}", file=sys.stderr)


def _spread(count: int, most: int) -> list[int]:
    """Up to ``most`` indices of ``range(count)`` spread evenly, both ends included."""
    if count <= most:
        return list(range(count))
    return sorted({round(i * (count - 1) / (most - 1)) for i in range(most)})


def _summary(run: "cf.Run") -> None:
    """The run on stdout: the recommended design first, then the front, then what to do next."""
    from ..evaluation._evaluate import REACHED
    from ..results._recommend import RULE, recommend, targets_reached
    from .._files import PARETO_NAME, PLOT_NAME, RECORDING_NAME

    trials = run.trials()
    front = run.front()
    failed = [t for t in trials if t.state == "FAIL"]
    here = shown_path(run.path)
    mm = f"{1000 * REACHED:g} mm"
    counts = sorted({d.joints for d in front})
    per_count = f"the fronts of {', '.join(map(str, counts))} joints" if len(counts) > 1 else "the Pareto front"
    print(f"{len(trials)} trials in {here}: {len(front)} designs on {per_count}."
          + (" E_x is the sum of the targets' position errors, E_tau the sum of their joint-torque norms." if front else ""))
    if failed:
        reason = failed[0].result.reason if failed[0].result is not None else "an exception"
        print(f"{len(failed)} candidates failed, e.g. trial {failed[0].number}: {reason}")
    chosen = recommend(trials)
    if chosen is None:
        print("No feasible design: nothing to recommend.")
        return
    r = chosen.record
    design = next(d for d in front if d.trial == r.number)
    print("")
    print(f"Recommended: trial {r.number}, {r.joints} joints: E_x {_length(r.result.e_x)} ({chosen.reached} of "
          f"{chosen.targets} targets within {mm}; the worst, target {chosen.worst_target + 1}, "
          f"{_length(chosen.worst_error)}), E_tau {r.result.e_tau:.3g} N m")
    print(f"  why:          {chosen.reason}")
    print(f"  the rule:     {RULE}")
    print(f"  URDF:         {shown_path(design.urdf_path)}")
    print(f"  instructions: {shown_path(design.instructions_path)}")
    recording = run.path / RECORDING_NAME
    if recording.exists():
        print(f"  recording:    {shown_path(recording)} (opens on this design)")
    print("")
    shown = _spread(len(front), SUMMARY_LINES)
    what = "" if len(shown) == len(front) else f", {len(shown)} of {len(front)} spread along it"
    print(f"{per_count[0].upper()}{per_count[1:]} (by joints, then E_x{what}):")
    print(f"  {'trial':>6}  {'joints':>6}  {'E_x':>10}  {'E_tau [N m]':>11}  within {mm}")
    for i in shown:
        d = front[i]
        k = targets_reached(d)
        mark = "  <- recommended" if d.trial == r.number else ""
        print(f"  {d.trial:>6}  {d.joints:>6}  {_length(d.e_x):>10}  {d.e_tau:>11.3g}  "
              f"{k} of {len(d.result.targets)}{mark}")
    if len(shown) < len(front):
        print(f"  ... {len(front) - len(shown)} more in {shown_path(run.path / PARETO_NAME)}")
    print("")
    print("Next:")
    if recording.exists():
        print(f"  configurator view {shlex.quote(here)}     the recording in the Rerun viewer")
    print(f"  configurator verify {shlex.quote(here)}   re-derive the front from the URDFs (pinocchio, coal)")
    print(f"  configurator report {shlex.quote(here)}   write the outputs again from the study")
    print(f"  {shown_path(run.path / PLOT_NAME)} is the front per joint count, {shown_path(run.path / PARETO_NAME)} every design")
