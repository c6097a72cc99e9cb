"""The project's sampler: multivariate grouped TPE whose fits are reused for several candidates.

Optuna's TPE fits its two Parzen estimators (good and bad trials) again for every parameter
group of every trial. With ``group=True`` and the grammar's conditional space that is several fits
a trial, each sorting all trials by non-domination rank: the time per trial grows linearly with
the study (measured: 51 ms at trial 100 to 177 ms at trial 900 on lighting, evaluation 10 ms).

:class:`RefitTPE` keeps each group's fit and draws candidates from it (each draw is a fresh
argmax of the acquisition over ``n_ei_candidates`` samples, so consecutive candidates differ)
until the study has grown by ``refit_fraction`` since the fit; ``BATCH`` draws at a time share one
vectorised acquisition call. A fit costs O(n), it happens
every ``refit_fraction * n`` trials: the cost per trial stays flat as the study grows. The
group decomposition of the search space is updated with new trials only, not rebuilt. A trial
whose design the study had evaluated counts among the bad trials only.

It uses TPESampler's internals (the split, the Parzen estimators, the acquisition) through
search/_optuna.py, where every Optuna internal is kept and contract-tested; ``benchmarks/search.py``
compares it with the plain sampler (``tpe-plain``) in the same run.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
import optuna
from optuna.distributions import BaseDistribution
from optuna.trial import FrozenTrial

from ._attrs import ATTR_DUPLICATE
from ._optuna import SearchSpaceGroups, TPEBase, cached_finished_trials

#: Refit a group's estimators once the study has this many more trials than at the fit [-].
REFIT_FRACTION = 0.1
#: Candidates drawn from a fit at once (one vectorised acquisition call instead of BATCH calls).
BATCH = 16
#: Most trials in the "bad" density: beyond it a seeded uniform subsample stands for them, so a
#: draw's cost (24 samples against every kernel) stops growing with the study.
ABOVE_CAP = 256
#: Random trials before TPE starts, and the share of random trials after it [-]. The grammar
#: has many topologies and the refinement makes each one's trade-off cheap to trace, so TPE's
#: good density narrows early onto one family: on Target-1 with 3 joints, 1 of 4 seeds never
#: found the yaw-pitch-pitch family without random trials (hypervolume ratio 0.09); with 20 % of
#: them the worst of the 4 was 0.56 (ratios at 40 s, mean 0.75 -> 0.87; lighting 0.87 -> 0.90,
#: monitor 0.93 -> 0.92).
STARTUP_TRIALS = 10
EXPLORE = 0.2


class RefitTPE(TPEBase):
    """Multivariate, grouped TPE (no constant liar) that refits every ``refit_fraction`` of growth."""

    def __init__(self, seed: int | None = None, refit_fraction: float = REFIT_FRACTION, explore: float | None = None,
                 **kwargs: Any) -> None:
        kwargs.setdefault("n_startup_trials", STARTUP_TRIALS)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            super().__init__(seed=seed, multivariate=True, group=True, constant_liar=False, **kwargs)
        self._refit_fraction = refit_fraction
        self._explore = EXPLORE if explore is None else explore
        self._explore_seed = 0 if seed is None else seed
        self._fits: dict[tuple, tuple[int, Any, Any]] = {}
        self._groups = SearchSpaceGroups()
        self._grouped: set[int] = set()
        self._finished: list[FrozenTrial] = []

    def reseed_rng(self) -> None:
        super().reseed_rng()
        self._fits.clear()

    def infer_relative_search_space(self, study: optuna.Study, trial: FrozenTrial) -> dict[str, BaseDistribution]:
        # Incremental version of _GroupDecomposedSearchSpace.calculate: only new trials are added.
        # The finished trials are read once a trial here, not once per group.
        self._finished = cached_finished_trials(study)
        for t in self._finished:
            if t.number not in self._grouped:
                self._grouped.add(t.number)
                self._groups.add(t.distributions)
        self.use_groups(self._groups)
        return {name: d for space in self._groups.spaces for name, d in sorted(space.items()) if not d.single()}

    def _explores(self, trial: FrozenTrial) -> bool:
        """This trial is drawn at random (seeded by the sampler's seed and the trial number)."""
        return self._explore > 0.0 and np.random.default_rng((self._explore_seed, trial.number)).random() < self._explore

    def sample_group(self, study: optuna.Study, trial: FrozenTrial,
                     search_space: dict[str, BaseDistribution]) -> dict[str, Any]:
        if not search_space or len(self._finished) < self.startup_trials or self._explores(trial):
            return {}
        return self.sample_params(study, trial, search_space)

    def sample_independent(self, study: optuna.Study, trial: FrozenTrial, param_name: str,
                           param_distribution: BaseDistribution) -> Any:
        if self._explores(trial):
            return self.random_sampler.sample_independent(study, trial, param_name, param_distribution)
        return super().sample_independent(study, trial, param_name, param_distribution)

    def sample_params(self, study: optuna.Study, trial: FrozenTrial,
                      search_space: dict[str, BaseDistribution]) -> dict[str, Any]:
        trials = self._finished
        if not trials or trials[-1].number >= trial.number:  # sample_independent outside infer...: read again
            trials = cached_finished_trials(study)
        n = len(trials)
        key = tuple(sorted((name, repr(d)) for name, d in search_space.items()))
        fit = self._fits.get(key)
        if fit is None or n >= fit[0] + max(1, math.ceil(self._refit_fraction * fit[0])):
            gamma = self.gamma(study)
            # A trial whose design the study had evaluated (``ATTR_DUPLICATE``) counts once among
            # the good and every time among the bad. On lighting 45 % of the trials refine to a
            # design already seen (another torque weight, the same base): counted as new, those
            # copies fill the good density and narrow TPE onto a few designs; left out altogether,
            # TPE stops learning once it only proposes known designs (a grammar of 16 designs: 12
            # found in 80 trials). As bad, a proposal that gave nothing new steers TPE away.
            # Hypervolume ratios at 60 s, seeds 0-2, medians: lighting 0.905 -> 0.924, Target-1
            # 0.965 -> 0.973; left out altogether 0.942 and 0.967.
            unique = [t for t in trials if not t.user_attrs.get(ATTR_DUPLICATE)]
            below, above = self.split(study, unique, gamma(len(unique)))
            above += [t for t in trials if t.user_attrs.get(ATTR_DUPLICATE)]
            if len(above) > ABOVE_CAP:
                keep = np.sort(np.random.default_rng(n).choice(len(above), ABOVE_CAP, replace=False))
                above = [above[i] for i in keep]
            fit = (n, self.build_estimator(study, search_space, below, below=True),
                   self.build_estimator(study, search_space, above, below=False), [])
            self._fits[key] = fit
        _, mpe_below, mpe_above, ready = fit
        if not ready:
            ready.extend(self._draw(mpe_below, mpe_above, BATCH))
        best = ready.pop()
        return {name: dist.to_external_repr(best[name]) for name, dist in search_space.items()}

    def _draw(self, mpe_below: Any, mpe_above: Any, count: int) -> list[dict[str, Any]]:
        """``count`` candidates from one fit, in one vectorised acquisition: each is the argmax
        over its own ``n_ei_candidates`` samples, as ``count`` separate draws would be."""
        m = self.ei_candidates
        samples = self.sample_estimator(mpe_below, self.rng, m * count)
        acquisition = self.acquisition(samples, mpe_below, mpe_above).reshape(count, m)
        best = np.argmax(acquisition, axis=1) + m * np.arange(count)
        # Popped from the end: reverse so the first draw is served first.
        return [{name: values[i].item() for name, values in samples.items()} for i in best[::-1]]
