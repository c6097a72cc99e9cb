"""The outer loop: multi-objective TPE over the grammar, one Optuna study per run folder.

Objectives (E_x [m], E_tau [N m]), both minimised; the overlap violation (and, when the task
asks, the rated-torque excess) are Optuna constraints, so overlapping designs are infeasible
and never reach the IK. A design already evaluated in this study is not evaluated again.
"""

from __future__ import annotations

import multiprocessing
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import optuna

from grammar import Grammar, load_catalog

from ..evaluation._candidate import CandidateResult, evaluate_design
from ..evaluation._design import Design
from ._space import DesignSpace
from ..task._task import Task
from .._files import JOURNAL_NAME

#: User attributes each trial carries (read back by results and recording).
ATTR_DESIGN, ATTR_RESULT, ATTR_EVAL_SECONDS = "design", "result", "eval_seconds"


class CandidateFailed(Exception):
    """One candidate could not be evaluated; its trial fails, the study goes on."""


@dataclass(frozen=True)
class SearchSettings:
    """How to run: where the study lives, how many processes, which sampler."""

    storage: str | None = None  # an Optuna RDB URL; None: a journal file in the run folder
    workers: int = 1
    sampler: str = "tpe"  # "tpe" (the project's), "tpe-default", "random", "nsga2"


def make_sampler(kind: str, seed: int) -> optuna.samplers.BaseSampler:
    """The project's TPE (multivariate, grouped for the conditional joint counts) or a baseline."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        if kind == "tpe":
            return optuna.samplers.TPESampler(seed=seed, multivariate=True, group=True)
        if kind == "tpe-default":
            return optuna.samplers.TPESampler(seed=seed)
        if kind == "random":
            return optuna.samplers.RandomSampler(seed=seed)
        if kind == "nsga2":
            return optuna.samplers.NSGAIISampler(seed=seed)
    raise ValueError(f"sampler must be one of tpe, tpe-default, random, nsga2; got {kind!r}")


def open_storage(run_dir: Path, url: str | None) -> optuna.storages.BaseStorage:
    if url:
        return optuna.storages.RDBStorage(url)
    from optuna.storages.journal import JournalFileBackend

    return optuna.storages.JournalStorage(JournalFileBackend(str(run_dir / JOURNAL_NAME)))


class Objective:
    """Optuna objective for one task; keeps a cache of designs already evaluated."""

    def __init__(self, task: Task, grammar: Grammar, known: dict[str, CandidateResult] | None = None) -> None:
        self.task = task
        self.grammar = grammar
        self.space = DesignSpace(grammar, task)
        self.cache: dict[str, CandidateResult] = dict(known or {})

    def __call__(self, trial: optuna.Trial) -> tuple[float, float]:
        design = self.space.suggest(trial)
        started = time.perf_counter()
        key = design.key()
        result = self.cache.get(key)
        if result is None:
            result = evaluate_design(self.grammar, self.task, design)
            self.cache[key] = result
        else:
            trial.set_user_attr("duplicate", True)
        trial.set_user_attr(ATTR_DESIGN, design.to_json())
        trial.set_user_attr(ATTR_RESULT, result.to_json())
        trial.set_user_attr(ATTR_EVAL_SECONDS, time.perf_counter() - started)
        if not result.ok:
            raise CandidateFailed(result.reason)
        trial.set_constraint("overlap", result.violation)
        if self.task.within_rating:
            trial.set_constraint("rating", result.rating_excess)
        return result.e_x, result.e_tau


def known_results(study: optuna.Study) -> dict[str, CandidateResult]:
    """Designs the study has already evaluated, so a resumed run does not evaluate them twice."""
    out = {}
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL)):
        if ATTR_DESIGN in t.user_attrs and ATTR_RESULT in t.user_attrs:
            out[Design.from_json(t.user_attrs[ATTR_DESIGN]).key()] = CandidateResult.from_json(t.user_attrs[ATTR_RESULT])
    return out


#: The objectives' names as optuna-dashboard shows them (``study.set_metric_names``).
METRIC_NAMES = ("E_x [m]", "E_tau [N m]")


def create_study(task: Task, storage: optuna.storages.BaseStorage, sampler: optuna.samplers.BaseSampler) -> optuna.Study:
    study = optuna.create_study(
        study_name=task.name,
        storage=storage,
        directions=["minimize", "minimize"],
        sampler=sampler,
        load_if_exists=True,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        study.set_metric_names(list(METRIC_NAMES))
    return study


def _optimize(
    task: Task,
    storage: optuna.storages.BaseStorage,
    settings: SearchSettings,
    seed: int,
    trials: int,
    callbacks: list[Callable[[optuna.Study, optuna.trial.FrozenTrial], None]] | None = None,
) -> optuna.Study:
    """Run ``trials`` trials of the task's study in this process, with its own seed."""
    study = create_study(task, storage, make_sampler(settings.sampler, seed))
    objective = Objective(task, Grammar(load_catalog(task.catalog_path)), known_results(study))
    study.optimize(objective, n_trials=trials, catch=(Exception,), callbacks=callbacks)
    return study


def _worker(task: Task, run_dir: Path, settings: SearchSettings, seed: int, trials: int) -> None:
    optuna.logging.set_verbosity(optuna.logging.ERROR)
    _optimize(task, open_storage(run_dir, settings.storage), settings, seed, trials)


def run_search(
    task: Task,
    run_dir: Path,
    settings: SearchSettings = SearchSettings(),
    callbacks: list[Callable[[optuna.Study, optuna.trial.FrozenTrial], None]] | None = None,
) -> optuna.Study:
    """Add ``task.trials`` trials to the run folder's study and return the study.

    Every run adds its budget: running the same task again resumes the study and the trials add
    up. The seed of a run is the task seed plus the number of trials already in the study, so a
    fresh run and a resumed one are both reproducible; worker ``k`` adds ``k`` more.
    """
    optuna.logging.set_verbosity(optuna.logging.ERROR)
    storage = open_storage(run_dir, settings.storage)
    probe = create_study(task, storage, make_sampler(settings.sampler, task.seed))
    seed = task.seed + len(probe.get_trials(deepcopy=False))
    workers = max(1, settings.workers)
    shares = [task.trials // workers + (k < task.trials % workers) for k in range(workers)]
    context = multiprocessing.get_context("spawn")
    helpers = [
        context.Process(target=_worker, args=(task, run_dir, settings, seed + k, shares[k]))
        for k in range(1, workers)
    ]
    for p in helpers:
        p.start()
    try:
        return _optimize(task, storage, settings, seed, shares[0], callbacks)
    finally:
        for p in helpers:
            p.join()
