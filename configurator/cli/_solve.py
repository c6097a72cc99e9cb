"""``configurator solve TASK``: validate everything first, then search, then write the outputs.

Nothing touches the run folder until the task, the catalog and the options are all valid.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import optuna

from grammar import Grammar, load_catalog

from .._errors import TaskError
from ..results._pareto import hypervolume, non_dominated
from ..search._search import ATTR_RESULT
from ..search._workers import SearchSettings, run_search
from ..task._task import Task, load_task, with_overrides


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

    def __call__(self, study: optuna.Study, trial: optuna.trial.FrozenTrial) -> None:
        self.done += 1
        result = trial.user_attrs.get(ATTR_RESULT, {})
        if trial.state == optuna.trial.TrialState.COMPLETE and result.get("ok") and result.get("violation", 1) <= 0:
            self.points.append((result["e_x"], result["e_tau"]))
        if self.bar is None:
            return
        self.bar.update(1)
        if self.done % 10 == 0 or self.done == self.bar.total:
            front = non_dominated(self.points) if self.points else []
            hv = 0.0
            if self.points:
                worst = [1.1 * max(p[k] for p in self.points) + 1e-9 for k in (0, 1)]
                hv = hypervolume(self.points, worst)
            self.bar.set_postfix(feasible=f"{len(self.points) / self.done:.0%}", front=len(front), hv=f"{hv:.3g}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def prepare(args: argparse.Namespace) -> tuple[Task, Grammar, Path, SearchSettings]:
    """Every check that can fail on user input, before anything is written."""
    task = with_overrides(load_task(args.task), trials=args.trials, seed=args.seed, joints=args.joints,
                          sampler=args.sampler)
    grammar = Grammar(load_catalog(task.catalog_path))
    if args.workers < 1:
        raise TaskError("command line", "", "--workers", f"must be >= 1, got {args.workers}")
    if args.storage and "://" not in args.storage:
        raise TaskError("command line", "", "--storage", f"must be a database URL such as sqlite:///study.db or postgresql://host/db, got {args.storage!r}")
    run_dir = Path(args.out) if args.out else Path("runs") / task.name
    if run_dir.exists() and not run_dir.is_dir():
        raise TaskError("command line", "", "--out", f"must be a folder, {run_dir} is a file")
    return task, grammar, run_dir, SearchSettings(storage=args.storage, workers=args.workers, sampler=task.sampler)


def solve_command(args: argparse.Namespace) -> int:
    task, grammar, run_dir, settings = prepare(args)
    # The run folder appears once the storage opened (a database error leaves nothing behind).
    progress = Progress(task.trials, args.quiet)
    callbacks = [progress]
    live = None
    if getattr(args, "spawn", False):
        from ..recording._recording import live_recording

        live = live_recording(task, grammar)
        if live is not None:
            callbacks.append(live)
    try:
        study = run_search(task, run_dir, settings, callbacks=callbacks)
    finally:
        progress.close()
        if live is not None:
            live.close()
    from ..results._results import write_outputs

    front = write_outputs(run_dir, task, grammar, study)
    if not getattr(args, "no_recording", False):
        from ..recording._recording import record_run

        # With --spawn the viewer already has every candidate, streamed live: write the file only.
        record_run(run_dir, task, grammar, study)
    if not args.quiet:
        _summary(run_dir, front, study)
    return 0


def _summary(run_dir: Path, front: dict, study: optuna.Study) -> None:
    trials = study.get_trials(deepcopy=False)
    failed = [t for t in trials if t.state == optuna.trial.TrialState.FAIL]
    print(f"{len(trials)} trials in {run_dir}, {len(front['designs'])} Pareto designs:")
    for d in front["designs"]:
        mark = "*" if d["overall"] else " "
        print(f" {mark} trial {d['trial']:5d}  joints {d['joints']}  E_x {d['e_x']:.4f} m  E_tau {d['e_tau']:.3f} N m  {d['urdf']}")
    if failed:
        reason = failed[0].user_attrs.get(ATTR_RESULT, {}).get("reason", "an exception")
        print(f"{len(failed)} candidates failed, e.g. trial {failed[0].number}: {reason}")
    if len({d["joints"] for d in front["designs"]}) > 1:
        print("(* non-dominated across joint counts)")
