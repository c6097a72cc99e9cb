"""``configurator solve TASK``: validate everything first, then search, then write the outputs.

Nothing touches the run folder until the task, the catalog and the options are all valid.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import configurator as cf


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
    task, run_dir = prepare(args)
    progress = Progress(task.trials, args.quiet)
    try:
        run = cf.solve(task, out=run_dir, storage=args.storage, workers=args.workers, on_trial=progress,
                       write=False, spawn_viewer=bool(getattr(args, "spawn", False)))
    finally:
        progress.close()
    # With --spawn the viewer already has every candidate, streamed live: write the file only.
    run.write(recording=not getattr(args, "no_recording", False))
    if not args.quiet:
        _summary(run)
    return 0


def _summary(run: "cf.Run") -> None:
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
