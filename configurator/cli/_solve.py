"""``configurator solve TASK``: validate everything first, then search, then write the outputs.

Nothing touches the run folder until the task, the catalog and the options are all valid.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import threading
from pathlib import Path

import configurator as cf

from .._errors import RunFailed


class Progress:
    """Progress bar: trials done, share feasible, front size and hypervolume.

    The hypervolume's reference point is 1.1 x the worst feasible (E_x, E_tau) seen so far, so
    it shows progress within a run, not a number to compare between runs.
    """

    def __init__(self, total: int, quiet: bool) -> None:
        self.points: list[tuple[float, float]] = []
        self.done = 0
        self.bar = None
        if not quiet:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="trial", dynamic_ncols=True, file=sys.stderr)

    def __call__(self, row: "cf.TrialRecord") -> None:
        self.done += 1
        if row.feasible:
            self.points.append((row.result.e_x, row.result.e_tau))
        if self.bar is None:
            return
        self.bar.update(1)
        if self.done % 10 == 0 or self.done == self.bar.total:
            front = cf.non_dominated(self.points) if self.points else []
            hv = 0.0
            if self.points:
                worst = [1.1 * max(p[k] for p in self.points) + 1e-9 for k in (0, 1)]
                hv = cf.hypervolume(self.points, worst)
            self.bar.set_postfix(feasible=f"{len(self.points) / self.done:.0%}", front=len(front), hv=f"{hv:.3g}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def prepare(args: argparse.Namespace) -> tuple["cf.Task", Path]:
    """Every check that can fail on user input, before anything is written."""
    from grammar import Grammar

    task = cf.load_task(args.task).with_overrides(trials=args.trials, seed=args.seed, joints=args.joints,
                                                  sampler=args.sampler)
    Grammar(task.catalog)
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
    return 0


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


def _summary(run: "cf.Run") -> None:
    from ..evaluation._evaluate import REACHED

    trials = run.trials()
    front = run.front()
    failed = [t for t in trials if t.state == "FAIL"]
    print(f"{len(trials)} trials in {run.path}, {len(front)} Pareto designs:")
    for d in front:
        mark = "*" if d.overall else " "
        urdf = d.urdf_path.relative_to(run.path)
        print(f" {mark} trial {d.trial:5d}  joints {d.joints}  E_x {d.e_x:.4f} m  E_tau {d.e_tau:.3f} N m  {urdf}")
    if failed:
        reason = failed[0].result.reason if failed[0].result is not None else "an exception"
        print(f"{len(failed)} candidates failed, e.g. trial {failed[0].number}: {reason}")
    if len({d.joints for d in front}) > 1:
        print("(* non-dominated across joint counts)")
    reached = [t for d in front for t in d.result.targets if t.error < REACHED]
    if front and not reached:
        best = min(d.e_x for d in front)
        print(f"No design reaches any target (to {REACHED * 1e3:g} mm; the best E_x is {best:.3g} m over "
              f"{len(run.task.targets)} targets): the targets may be out of reach from the base box with this catalog.")
