"""Every private piece of Optuna the configurator relies on, in one place (Optuna 5.1).

The rest of the package uses Optuna's public API and the names here. Each piece is used for a
reason the public API has no answer to:

- ids: ``study._storage``, ``study._study_id``, ``trial._trial_id``: the storage calls that
  record a trial's owner, fail a dead process's trial, or write a whole trial at once take ids;
  :func:`renumbered` gives a written template its storage id; :func:`backend_of` unwraps the
  cache Optuna puts around an RDB storage (``_CachedStorage._backend``).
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
- :func:`pg_write_trial_sql`, :func:`pg_read_trials`: Optuna's RDB schema
  (``optuna/storages/_rdb/models.py``: tables, columns, enum types, naive UTC datetimes, how
  values and infinities are stored), written and read in one request to PostgreSQL each:
  ``RDBStorage.create_new_trial(template_trial=...)`` takes about 60 round trips for a trial of
  lighting, ``get_trial`` 8 (search/_storage.py, :class:`~._storage.PostgresStorage`).

tests/configurator/test_optuna_contract.py checks each piece: present, called as here, and
behaving as relied on. An Optuna release that changes one fails there, loudly, not in a search;
pyproject.toml allows the versions it passed on (:data:`TESTED`).
"""

from __future__ import annotations

import contextlib
import copy
import datetime
import json
import math
from typing import Any, Callable, Iterable, Iterator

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


def backend_of(study: optuna.Study) -> optuna.storages.BaseStorage:
    """The storage the study was opened on: Optuna wraps an RDBStorage in a trial cache
    (``optuna.storages._cached_storage._CachedStorage._backend``), which reads new trials by id
    and so sees trials written past it."""
    storage = storage_of(study)
    return getattr(storage, "_backend", storage)


def study_id(study: optuna.Study) -> int:
    """The study's id in its storage (what the storage's study calls take)."""
    return study._study_id


def trial_id(trial: optuna.Trial | FrozenTrial) -> int:
    """The trial's id in its storage (unique across the storage's studies; not its number)."""
    return trial._trial_id


def renumbered(trial: FrozenTrial, number: int, storage_id: int) -> FrozenTrial:
    """A copy of ``trial`` with the number and id a storage gave it (as ``create_new_trial``
    returns a template it wrote). Shallow: its parameters and attributes are the finished
    trial's, which nothing changes any more (a deep copy cost 1 ms a trial of lighting)."""
    stored = copy.copy(trial)
    stored.number, stored._trial_id = number, storage_id
    return stored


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


#: The finished trial states, as Optuna's RDB schema spells them (enum ``trialstate``).
PG_FINISHED = ("COMPLETE", "FAIL", "PRUNED")


def _utc_naive(moment: datetime.datetime | None) -> str | None:
    """A FrozenTrial's (naive, local) time as the RDB schema stores it: naive UTC."""
    return None if moment is None else moment.astimezone(datetime.timezone.utc).replace(tzinfo=None).isoformat()


def _local_naive(moment: datetime.datetime | None) -> datetime.datetime | None:
    return None if moment is None else moment.replace(tzinfo=datetime.timezone.utc).astimezone().replace(tzinfo=None)


def _stored(value: float, nan: bool = False) -> list[Any]:
    """A value as the schema stores it: [value or None, type] (infinities as a type, no value)."""
    if value == math.inf:
        return [None, "INF_POS"]
    if value == -math.inf:
        return [None, "INF_NEG"]
    if nan and math.isnan(value):
        return [None, "NAN"]
    return [repr(float(value)), "FINITE"]


def pg_write_trial_sql(study: int, trial: FrozenTrial, after: int | None = None) -> str:
    """One request that writes a finished ``trial`` into study ``study`` as
    ``RDBStorage.create_new_trial(study, template_trial=trial)`` does, in one transaction.

    Its second result is one row (trial id, number). The number is the study's newest trial's
    plus one, taken under the lock on the study's row that Optuna's own writers take: unique,
    and the count of the study's other trials that Optuna gives (its writers count under the
    same lock, so numbers are 0, 1, 2, ... in id order), without counting them (a count costs
    in proportion to the study: 1 ms a write at 20000 trials here).
    Parameters go in their order (Optuna reads them back by id).

    ``after``: a last result with the study's finished trials of id above ``after`` (this one
    among them), as :func:`pg_trials` reads them. Every writer of a trial row holds the study's
    row lock until it commits, so ids grow in commit order: that result holds every trial
    written since the one of id ``after``, none missed by a commit still under way.
    """
    from psycopg import sql

    values = [] if trial.values is None else list(trial.values)
    doc = {
        "start": _utc_naive(trial.datetime_start), "complete": _utc_naive(trial.datetime_complete),
        "params": [[name, repr(float(trial.distributions[name].to_internal_repr(value))),
                    optuna.distributions.distribution_to_json(trial.distributions[name])]
                   for name, value in trial.params.items()],
        "values": [[k, *_stored(v)] for k, v in enumerate(values)],
        "user": [[k, json.dumps(v)] for k, v in trial.user_attrs.items()],
        "system": [[k, json.dumps(v)] for k, v in trial.system_attrs.items()],
        "steps": [[step, *_stored(v, nan=True)] for step, v in trial.intermediate_values.items()],
    }
    # A simple-protocol request of several statements is one transaction (rolled back whole on
    # an error); each statement sees the rows committed before it began (READ COMMITTED).
    return sql.SQL("""SELECT study_id FROM studies WHERE study_id = {sid} FOR UPDATE;
WITH doc AS (SELECT {doc}::jsonb AS d),
new AS (INSERT INTO trials (number, study_id, state, datetime_start, datetime_complete)
        SELECT coalesce((SELECT number + 1 FROM trials WHERE study_id = {sid} ORDER BY trial_id DESC LIMIT 1), 0),
               {sid}, {state}::trialstate,
               (d->>'start')::timestamp, (d->>'complete')::timestamp FROM doc
        RETURNING trial_id, number),
params AS (INSERT INTO trial_params (trial_id, param_name, param_value, distribution_json)
           SELECT new.trial_id, e.x->>0, (e.x->>1)::float8, e.x->>2
           FROM new, doc, jsonb_array_elements(d->'params') WITH ORDINALITY AS e(x, i) ORDER BY e.i),
vals AS (INSERT INTO trial_values (trial_id, objective, value, value_type)
         SELECT new.trial_id, (e.x->>0)::int, (e.x->>1)::float8, (e.x->>2)::trialvaluetype
         FROM new, doc, jsonb_array_elements(d->'values') AS e(x)),
users AS (INSERT INTO trial_user_attributes (trial_id, key, value_json)
          SELECT new.trial_id, e.x->>0, e.x->>1 FROM new, doc, jsonb_array_elements(d->'user') AS e(x)),
systems AS (INSERT INTO trial_system_attributes (trial_id, key, value_json)
            SELECT new.trial_id, e.x->>0, e.x->>1 FROM new, doc, jsonb_array_elements(d->'system') AS e(x)),
steps AS (INSERT INTO trial_intermediate_values (trial_id, step, intermediate_value, intermediate_value_type)
          SELECT new.trial_id, (e.x->>0)::int, (e.x->>1)::float8, (e.x->>2)::trialintermediatevaluetype
          FROM new, doc, jsonb_array_elements(d->'steps') AS e(x))
SELECT trial_id, number FROM new""" + ("" if after is None else f""";
{_PG_READ} t.study_id = {{sid}} AND t.state IN ('COMPLETE', 'FAIL', 'PRUNED') AND t.trial_id > {{after}}
ORDER BY t.trial_id""")).format(sid=sql.Literal(int(study)), doc=sql.Literal(json.dumps(doc)),
                                 state=sql.Literal(trial.state.name), after=sql.Literal(int(after or 0)))


_PG_READ = """SELECT t.trial_id, t.number, t.state::text, t.datetime_start, t.datetime_complete,
  (SELECT coalesce(json_agg(json_build_array(p.param_name, p.param_value, p.distribution_json) ORDER BY p.param_id), '[]')
   FROM trial_params p WHERE p.trial_id = t.trial_id),
  (SELECT coalesce(json_agg(json_build_array(v.objective, v.value, v.value_type::text)), '[]')
   FROM trial_values v WHERE v.trial_id = t.trial_id),
  (SELECT coalesce(json_agg(json_build_array(a.key, a.value_json)), '[]')
   FROM trial_user_attributes a WHERE a.trial_id = t.trial_id),
  (SELECT coalesce(json_agg(json_build_array(a.key, a.value_json)), '[]')
   FROM trial_system_attributes a WHERE a.trial_id = t.trial_id),
  (SELECT coalesce(json_agg(json_build_array(s.step, s.intermediate_value, s.intermediate_value_type::text)), '[]')
   FROM trial_intermediate_values s WHERE s.trial_id = t.trial_id)
FROM trials t WHERE """


def _loaded(value: float | None, kind: str) -> float:
    return {"INF_POS": math.inf, "INF_NEG": -math.inf, "NAN": math.nan}.get(kind, value)  # type: ignore[arg-type]


def pg_read_trials(conn: Any, study: int | None = None, exclude: Iterable[int] = (),
                   trial: int | None = None) -> list[FrozenTrial]:
    """On the psycopg connection ``conn``: trial ``trial`` (one request), or the finished trials
    of study ``study`` whose ids are not in ``exclude``, in id order (one request; two with
    ``exclude``: the finished ids, then the trials missing from it), as Optuna's RDBStorage
    builds them (``_build_frozen_trial_from_trial_model``)."""
    if trial is not None:
        return pg_trials(conn.execute(_PG_READ + "t.trial_id = %s", (int(trial),)).fetchall())
    finished = "t.study_id = %s AND t.state IN ('COMPLETE', 'FAIL', 'PRUNED')"
    known = set(exclude)
    if not known:
        return pg_trials(conn.execute(_PG_READ + finished + " ORDER BY t.trial_id", (int(study),)).fetchall())
    # Sending the known ids to the server cost 0.4 s of its CPU at 20000 of them; the ids alone back are cheap.
    ids = [tid for (tid,) in conn.execute(f"SELECT t.trial_id FROM trials t WHERE {finished}", (int(study),))]
    missing = sorted(tid for tid in ids if tid not in known)
    if not missing:
        return []
    return pg_trials(conn.execute(_PG_READ + "t.trial_id = ANY(%s) ORDER BY t.trial_id", (missing,)).fetchall())


def pg_trials(rows: Iterable[tuple]) -> list[FrozenTrial]:
    """The trials of rows of :func:`pg_read_trials`' query, as Optuna's RDBStorage builds them."""
    trials = []
    for tid, number, state, start, complete, params, values, user, system, steps in rows:
        dists = {name: optuna.distributions.json_to_distribution(d) for name, _, d in params}
        ordered = [0.0] * len(values)
        for objective, value, kind in values:
            ordered[objective] = _loaded(value, kind)
        trials.append(FrozenTrial(
            number=number, state=TrialState[state], value=None, values=ordered or None,
            datetime_start=_local_naive(start), datetime_complete=_local_naive(complete),
            params={name: dists[name].to_external_repr(v) for name, v, _ in params}, distributions=dists,
            user_attrs={k: json.loads(v) for k, v in user}, system_attrs={k: json.loads(v) for k, v in system},
            intermediate_values={step: _loaded(v, kind) for step, v, kind in steps}, trial_id=tid))
    return trials
