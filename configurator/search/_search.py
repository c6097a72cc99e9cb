"""The outer loop: multi-objective TPE over the grammar, one Optuna study per run folder.

Objectives (E_x [m], E_tau [N m]), both minimised; the overlap violation (and, when the task
asks, the rated-torque excess) are Optuna constraints, so overlapping designs are infeasible
and never reach the IK. A design already evaluated in this study is not evaluated again.
"""

from __future__ import annotations

import time
import warnings

import optuna

from grammar import Grammar

from ..evaluation._candidate import CandidateResult, evaluate_design
from ..evaluation._design import Design
from ._space import DesignSpace
from ..task._task import Task

#: User attributes each trial carries (read back by results and recording).
ATTR_DESIGN, ATTR_RESULT, ATTR_EVAL_SECONDS = "design", "result", "eval_seconds"


class CandidateFailed(Exception):
    """One candidate could not be evaluated; its trial fails, the study goes on.

    The only exception that fails a trial alone: any other stops the run (search/_workers.py).
    """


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
