"""Every private piece of Optuna the configurator relies on, in one place (Optuna 5.1).

The rest of the package uses Optuna's public API and the names here. Each piece is used for a
reason the public API has no answer to:

- ids: ``study._storage``, ``study._study_id``, ``trial._trial_id``: the storage calls that
  record a trial's owner, fail a dead process's trial, or write a whole trial at once take ids.
- :func:`optimize_loop`: ``study.stop()`` works only inside ``study.optimize``
  (``_thread_local.in_optimize_loop``, ``_stop_flag``); the project's own trial loop
  (search/_loop.py) keeps callbacks that call it working.
- :func:`cached_finished_trials`: ``study._get_trials(use_cache=True)``, the trial list TPE
  itself reads, without a copy or a storage read per call.
- :class:`JournalFileLock`: the base class ``JournalFileBackend(lock_obj=...)`` expects
  (``optuna.storages.journal._file.BaseJournalFileLock``, not re-exported).
- :class:`TPEBase`: what a TPESampler subclass needs to reuse its fits (search/_sampler.py):
  the Parzen estimators, the acquisition, the good/bad split, the startup count and random
  fallback, and the search-space groups ``sample_relative`` walks, under public names.
- :class:`SearchSpaceGroups`: Optuna's group decomposition of a conditional space
  (``optuna.search_space.group_decomposed._SearchSpaceGroup``), updated with new trials only.

tests/configurator/test_optuna_contract.py checks each piece: present, called as here, and
behaving as relied on. An Optuna release that changes one fails there, loudly, not in a search;
pyproject.toml allows the versions it passed on (:data:`TESTED`).
"""

from __future__ import annotations

import contextlib
import copy
from typing import Any, Callable, Iterator

import numpy as np
import optuna
from optuna.distributions import BaseDistribution
from optuna.samplers._tpe import sampler as _tpe
from optuna.search_space.group_decomposed import _SearchSpaceGroup
from optuna.storages.journal._file import BaseJournalFileLock
from optuna.trial import FrozenTrial, TrialState

#: The Optuna minor versions the contract test passed on.
TESTED = ("5.1",)

#: The base class of a journal lock (``JournalFileBackend(path, lock_obj=...)``).
JournalFileLock = BaseJournalFileLock


def storage_of(study: optuna.Study) -> optuna.storages.BaseStorage:
    """The storage a study reads and writes."""
    return study._storage


def study_id(study: optuna.Study) -> int:
    """The study's id in its storage (what the storage's study calls take)."""
    return study._study_id


def trial_id(trial: optuna.Trial | FrozenTrial) -> int:
    """The trial's id in its storage (unique across the storage's studies; not its number)."""
    return trial._trial_id


def set_trial_system_attr(trial: optuna.Trial, key: str, value: Any) -> None:
    """A system attribute on a running trial (the public API sets user attributes only)."""
    storage_of(trial.study).set_trial_system_attr(trial_id(trial), key, value)


def fail_trial(study: optuna.Study, trial: FrozenTrial) -> None:
    """Mark a RUNNING trial of ``study`` FAIL; raises RuntimeError when it finished meanwhile."""
    storage_of(study).set_trial_state_values(trial_id(trial), TrialState.FAIL)


def cached_finished_trials(study: optuna.Study) -> list[FrozenTrial]:
    """The COMPLETE and PRUNED trials, as TPE reads them (no copy; the study's trial cache)."""
    return study._get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED), use_cache=True)


@contextlib.contextmanager
def optimize_loop(study: optuna.Study) -> Iterator[Callable[[], bool]]:
    """Run a trial loop of our own as ``study.optimize`` would: inside it ``study.stop()`` is
    allowed; yields a function telling whether it was called."""
    study._stop_flag = False
    study._thread_local.in_optimize_loop = True
    try:
        yield lambda: bool(study._stop_flag)
    finally:
        study._thread_local.in_optimize_loop = False


class SearchSpaceGroups:
    """The groups of parameters that always appear together, updated one trial at a time
    (Optuna's decomposition for ``TPESampler(group=True)``)."""

    def __init__(self) -> None:
        self._group = _SearchSpaceGroup()

    def add(self, distributions: dict[str, BaseDistribution]) -> None:
        self._group.add_distributions(distributions)

    @property
    def spaces(self) -> list[dict[str, BaseDistribution]]:
        return self._group.search_spaces


class TPEBase(optuna.samplers.TPESampler):
    """TPESampler with the pieces a subclass reuses, under public names.

    A subclass overrides :meth:`sample_group` (called by ``sample_relative`` once per group of
    :meth:`use_groups`) and :meth:`sample_params` (the draw itself, for a group and for
    ``sample_independent``) instead of Optuna's private ``_sample_relative`` and ``_sample``.
    """

    @property
    def startup_trials(self) -> int:
        return self._n_startup_trials

    @property
    def ei_candidates(self) -> int:
        """Samples of the good density per draw; the draw is the best by acquisition."""
        return self._n_ei_candidates

    @property
    def random_sampler(self) -> optuna.samplers.RandomSampler:
        """The seeded random sampler TPE falls back on."""
        return self._random_sampler

    @property
    def rng(self) -> np.random.RandomState:
        return self._rng.rng

    def gamma(self, study: optuna.Study) -> Callable[[int], int]:
        """How many of n trials are good: the sampler's ``gamma``, else Optuna's default."""
        if self._gamma is not None:
            return self._gamma
        return _tpe.default_gamma if len(study.directions) <= 1 else _tpe.default_gamma_multiobjective

    @staticmethod
    def split(study: optuna.Study, trials: list[FrozenTrial], n_below: int) -> tuple[list[FrozenTrial], list[FrozenTrial]]:
        """TPE's split into ``n_below`` good trials and the bad (feasible by non-domination rank,
        infeasible after them), each in trial-number order."""
        return _tpe._split_trials(study, trials, n_below)

    def build_estimator(self, study: optuna.Study, search_space: dict[str, BaseDistribution],
                        trials: list[FrozenTrial], below: bool) -> Any:
        """The Parzen estimator of ``trials`` over ``search_space`` (``below``: the good one)."""
        return self._build_parzen_estimator(study, search_space, trials, handle_below=below)

    @staticmethod
    def sample_estimator(estimator: Any, rng: np.random.RandomState, count: int) -> dict[str, np.ndarray]:
        """``count`` samples of an estimator, in internal representation, per parameter."""
        return estimator.sample(rng, count)

    def acquisition(self, samples: dict[str, np.ndarray], below: Any, above: Any) -> np.ndarray:
        """TPE's acquisition of each sample (log good density - log bad density)."""
        return self._compute_acquisition_func(samples, below, above)

    def use_groups(self, groups: SearchSpaceGroups) -> None:
        """The groups ``sample_relative`` walks for the next trial (a snapshot of ``groups``)."""
        snapshot = copy.copy(groups._group)
        snapshot._search_spaces = list(groups.spaces)
        self._search_space_group = snapshot

    def sample_group(self, study: optuna.Study, trial: FrozenTrial,
                     search_space: dict[str, BaseDistribution]) -> dict[str, Any]:
        """Parameters for one group of the relative search space (TPE's own by default)."""
        return super()._sample_relative(study, trial, search_space)

    def _sample_relative(self, study: optuna.Study, trial: FrozenTrial,
                         search_space: dict[str, BaseDistribution]) -> dict[str, Any]:
        return self.sample_group(study, trial, search_space)

    def sample_params(self, study: optuna.Study, trial: FrozenTrial,
                      search_space: dict[str, BaseDistribution]) -> dict[str, Any]:
        """TPE's draw over ``search_space`` (external representation), TPE's own by default."""
        return super()._sample(study, trial, search_space)

    def _sample(self, study: optuna.Study, trial: FrozenTrial,
                search_space: dict[str, BaseDistribution]) -> dict[str, Any]:
        return self.sample_params(study, trial, search_space)
