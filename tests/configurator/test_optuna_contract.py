"""The contract with Optuna: every private piece configurator/search/_optuna.py relies on is
present, called as it is called there, and behaves as the search relies on.

An Optuna release that renames, re-signs or changes one of them fails here, with the piece's
name, before a search silently goes wrong. Public behaviour the search depends on in a way the
documentation does not promise (one journal write a trial, constraints honoured, FixedTrial's
record of distributions) is checked too.
"""

from __future__ import annotations

import inspect
import math
from pathlib import Path

import numpy as np
import optuna
import pytest
from optuna.distributions import CategoricalDistribution, FloatDistribution
from optuna.storages import JournalStorage
from optuna.storages.journal import JournalFileBackend
from optuna.trial import FrozenTrial, TrialState

from configurator.search import _optuna as adapter
from configurator.search._optuna import (JournalFileLock, SearchSpaceGroups, TPEBase, backend_of,
                                         cached_finished_trials, fail_trial, optimize_loop, pg_read_trials,
                                         pg_trials, pg_write_trial_sql, renumbered, set_trial_system_attr, storage_of,
                                         study_id, trial_id)
from configurator.search._sampler import RefitTPE


# TPESampler(group=True) is experimental since Optuna 2.8; the search uses it.
pytestmark = pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning")


def _parameters(function: object) -> list[str]:
    return list(inspect.signature(function).parameters)  # type: ignore[arg-type]


def test_the_installed_optuna_is_a_tested_version() -> None:
    minor = ".".join(optuna.__version__.split(".")[:2])
    assert minor in adapter.TESTED, (f"Optuna {optuna.__version__} is not one the contract was checked on "
                                     f"({adapter.TESTED}): run this file, then widen TESTED and pyproject.toml")


@pytest.fixture(params=["memory", "journal"])
def storage(request: pytest.FixtureRequest, tmp_path: Path) -> optuna.storages.BaseStorage:
    if request.param == "memory":
        return optuna.storages.InMemoryStorage()
    return JournalStorage(JournalFileBackend(str(tmp_path / "j.journal")))


def test_ids_name_the_study_and_trials_in_their_storage(storage: optuna.storages.BaseStorage) -> None:
    other = optuna.create_study(storage=storage, study_name="other")  # ids are not numbers: a second study
    other.optimize(lambda t: t.suggest_float("x", 0, 1), n_trials=2)
    study = optuna.create_study(storage=storage, study_name="s")
    assert storage_of(study) is storage
    assert study_id(study) == storage.get_study_id_from_name("s")
    running = study.ask()
    study.tell(study.ask(), 1.0)
    assert storage.get_trial(trial_id(running)).number == running.number == 0
    for frozen in study.get_trials(deepcopy=False):
        assert storage.get_trial(trial_id(frozen)).number == frozen.number
    assert trial_id(running) != 0  # the other study's trials came first


def test_a_system_attribute_on_a_running_trial_and_failing_it(storage: optuna.storages.BaseStorage) -> None:
    study = optuna.create_study(storage=storage)
    trial = study.ask()
    set_trial_system_attr(trial, "configurator:owner", ["host", 7])
    (frozen,) = study.get_trials(deepcopy=False)
    assert frozen.system_attrs["configurator:owner"] == ["host", 7] and frozen.state == TrialState.RUNNING
    fail_trial(study, frozen)
    assert study.get_trials(deepcopy=False)[0].state == TrialState.FAIL
    # A trial that finished meanwhile raises RuntimeError (search/_storage.py skips it then).
    done = study.ask()
    study.tell(done, 0.5)
    with pytest.raises(RuntimeError):
        fail_trial(study, study.get_trials(deepcopy=False)[-1])


def test_the_cached_finished_trials_follow_the_study() -> None:
    study = optuna.create_study()
    study.tell(study.ask(), 1.0)
    study.tell(study.ask(), state=TrialState.PRUNED)
    study.tell(study.ask(), state=TrialState.FAIL)
    study.ask()
    assert [t.number for t in cached_finished_trials(study)] == [0, 1]
    study.tell(study.ask(), 2.0)
    assert [t.number for t in cached_finished_trials(study)] == [0, 1, 4]


def test_our_loop_lets_study_stop_work_and_restores_the_state() -> None:
    study = optuna.create_study()
    with pytest.raises(RuntimeError, match="inside an objective function or a callback"):
        study.stop()  # what optimize_loop exists for
    with optimize_loop(study) as stop_requested:
        assert not stop_requested()
        study.stop()
        assert stop_requested()
    with pytest.raises(RuntimeError):
        study.stop()
    with optimize_loop(study) as stop_requested:  # a new loop starts unstopped
        assert not stop_requested()
    study.optimize(lambda t: t.suggest_float("x", 0, 1), n_trials=2)  # Optuna's own loop unaffected
    assert len(study.trials) == 2


def test_a_journal_lock_of_ours_guards_every_append(tmp_path: Path) -> None:
    assert JournalFileLock.__abstractmethods__ == {"acquire", "release"}
    assert _parameters(JournalFileLock.acquire) == ["self"] and _parameters(JournalFileLock.release) == ["self"]
    assert "lock_obj" in _parameters(JournalFileBackend)

    class Counting(JournalFileLock):
        held = acquired = 0

        def acquire(self) -> bool:
            self.held += 1
            self.acquired += 1
            return True

        def release(self) -> None:
            self.held -= 1

    lock = Counting()
    path = tmp_path / "j.journal"
    storage = JournalStorage(JournalFileBackend(str(path), lock_obj=lock))
    optuna.create_study(storage=storage).optimize(lambda t: t.suggest_float("x", 0, 1), n_trials=3)
    lines = len(path.read_bytes().splitlines())
    assert lock.held == 0 and lock.acquired >= lines > 0


def test_the_template_trial_is_one_journal_write_and_keeps_everything(tmp_path: Path) -> None:
    # search/_loop.py writes each trial with one create_new_trial(template_trial=...).
    mirror = optuna.create_study(directions=["minimize", "minimize"])
    trial = mirror.ask()
    trial.suggest_float("x", 0.0, 2.0)
    trial.suggest_categorical("c", ["a", "b"])
    trial.set_user_attr("design", {"base": "b", "lengths": [None, 0.1]})
    trial.set_constraint("overlap", 0.25)
    set_trial_system_attr(trial, "configurator:owner", ["h", 1])
    frozen = mirror.tell(trial, (1.0, 2.0))
    path = tmp_path / "j.journal"
    storage = JournalStorage(JournalFileBackend(str(path)))
    study = optuna.create_study(storage=storage, directions=["minimize", "minimize"])
    before = len(path.read_bytes().splitlines())
    tid = storage.create_new_trial(study_id(study), template_trial=frozen)
    assert len(path.read_bytes().splitlines()) == before + 1
    copied = JournalStorage(JournalFileBackend(str(path))).get_trial(tid)
    for field in ("params", "distributions", "user_attrs", "system_attrs", "values", "state"):
        assert getattr(copied, field) == getattr(frozen, field), field
    assert copied.constraints == {"overlap": 0.25}
    assert study.best_trials == []  # the copied constraint still makes it infeasible


def test_constraints_func_is_deprecated_and_set_constraint_is_honoured() -> None:
    # Optuna 5 deprecates constraints_func: the search uses Trial.set_constraint only.
    for make in (optuna.samplers.TPESampler, optuna.samplers.NSGAIISampler):
        with pytest.warns(FutureWarning, match="set_constraint"):
            make(constraints_func=lambda t: (0.0,))
    study = optuna.create_study(directions=["minimize", "minimize"])
    for value, violation in ((0.0, 1.0), (1.0, 0.0)):
        t = study.ask()
        t.set_constraint("overlap", violation)
        study.tell(t, (value, value))
    assert [t.number for t in study.best_trials] == [1]


def test_search_space_groups_split_conditional_parameters() -> None:
    x, y, z = FloatDistribution(0, 1), FloatDistribution(0, 2), CategoricalDistribution(["a", "b"])
    groups = SearchSpaceGroups()
    groups.add({"x": x, "y": y})
    groups.add({"x": x, "z": z})
    groups.add({"x": x})
    assert sorted(sorted(s) for s in groups.spaces) == [["x"], ["y"], ["z"]]
    assert {n: d for s in groups.spaces for n, d in s.items()} == {"x": x, "y": y, "z": z}


def _two_objective_study(feasible: int = 12, infeasible: int = 3) -> optuna.Study:
    study = optuna.create_study(directions=["minimize", "minimize"], sampler=optuna.samplers.RandomSampler(seed=1))
    rng = np.random.default_rng(0)
    for k in range(feasible + infeasible):
        t = study.ask()
        x = t.suggest_float("x", 0.0, 1.0)
        t.suggest_categorical("c", ["a", "b", "c"])
        t.set_constraint("overlap", 1.0 if k % 5 == 4 else 0.0)
        study.tell(t, (x, float(rng.uniform(0, 1)) + (1 - x) ** 2))
    return study


def _dominates(a: FrozenTrial, b: FrozenTrial) -> bool:
    return all(p <= q for p, q in zip(a.values, b.values)) and a.values != b.values


def test_the_tpe_pieces_are_present_and_signed_as_called() -> None:
    sampler = TPEBase(seed=3, multivariate=True, group=True, constant_liar=False, n_startup_trials=4)
    for name in ("_n_startup_trials", "_n_ei_candidates", "_random_sampler", "_rng", "_gamma", "_search_space_group"):
        assert hasattr(sampler, name), name
    assert sampler.startup_trials == 4 and sampler.ei_candidates == 24
    assert isinstance(sampler.random_sampler, optuna.samplers.RandomSampler)
    assert isinstance(sampler.rng, np.random.RandomState)
    tpe = optuna.samplers.TPESampler
    assert _parameters(tpe._build_parzen_estimator) == ["self", "study", "search_space", "trials", "handle_below"]
    assert _parameters(tpe._compute_acquisition_func) == ["self", "samples", "mpe_below", "mpe_above"]
    assert _parameters(tpe._sample) == ["self", "study", "trial", "search_space"]
    assert _parameters(tpe._sample_relative) == ["self", "study", "trial", "search_space"]
    from optuna.samplers._tpe import sampler as tpe_module
    from optuna.samplers._tpe.parzen_estimator import _ParzenEstimator

    assert _parameters(tpe_module._split_trials) == ["study", "trials", "n_below"]
    assert _parameters(_ParzenEstimator.sample) == ["self", "rng", "size"]
    assert _parameters(_ParzenEstimator.log_pdf) == ["self", "samples_dict"]
    study = _two_objective_study()
    assert sampler.gamma(study) is tpe_module.default_gamma_multiobjective
    with pytest.warns(FutureWarning, match="gamma"):  # deprecated in 4.9: the search never passes one
        assert TPEBase(gamma=lambda n: 2).gamma(study)(100) == 2


def test_the_tpe_split_estimators_and_acquisition_behave_as_relied_on() -> None:
    study = _two_objective_study()
    trials = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    sampler = TPEBase(seed=3, multivariate=True, group=True, constant_liar=False)
    below, above = sampler.split(study, trials, 4)
    assert len(below) == 4 and sorted(t.number for t in below + above) == [t.number for t in trials]
    assert [t.number for t in below] == sorted(t.number for t in below)  # trial-number order
    infeasible = {t.number for t in trials if max(t.constraints.values()) > 0}
    assert not infeasible & {t.number for t in below}
    # The good trials are the best by non-domination: none is dominated by a feasible bad one.
    feasible_above = [t for t in above if t.number not in infeasible]
    assert not any(_dominates(a, b) for b in below for a in feasible_above)
    space = {"x": FloatDistribution(0.0, 1.0), "c": CategoricalDistribution(["a", "b", "c"])}
    good = sampler.build_estimator(study, space, below, below=True)
    bad = sampler.build_estimator(study, space, above, below=False)
    samples = sampler.sample_estimator(good, sampler.rng, 7)
    assert set(samples) == {"x", "c"} and all(len(v) == 7 for v in samples.values())
    assert np.all((0.0 <= samples["x"]) & (samples["x"] <= 1.0)) and set(samples["c"].tolist()) <= {0, 1, 2}
    acquisition = sampler.acquisition(samples, good, bad)
    assert acquisition.shape == (7,) and np.all(np.isfinite(acquisition))
    assert acquisition == pytest.approx(good.log_pdf(samples) - bad.log_pdf(samples))
    # The good density is where the good trials are: it puts more weight near them than the bad one.
    at_good = {"x": np.array([below[0].params["x"]]), "c": np.array([["a", "b", "c"].index(below[0].params["c"])])}
    assert sampler.acquisition(at_good, good, bad)[0] > 0


def test_sample_relative_walks_our_groups_and_uses_our_draws() -> None:
    calls: list[tuple[str, tuple[str, ...]]] = []

    class Hooked(TPEBase):
        def infer_relative_search_space(self, study, trial):  # type: ignore[no-untyped-def]
            groups = SearchSpaceGroups()  # one group per parameter: not Optuna's own decomposition
            for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
                for name, d in t.distributions.items():
                    groups.add({name: d})
            self.use_groups(groups)
            return {n: d for s in groups.spaces for n, d in s.items() if not d.single()}

        def sample_group(self, study, trial, search_space):  # type: ignore[no-untyped-def]
            calls.append(("group", tuple(sorted(search_space))))
            return super().sample_group(study, trial, search_space)

        def sample_params(self, study, trial, search_space):  # type: ignore[no-untyped-def]
            calls.append(("params", tuple(sorted(search_space))))
            return {n: (d.high if isinstance(d, FloatDistribution) else d.choices[-1]) for n, d in search_space.items()}

    def objective(trial: optuna.Trial) -> tuple[float, float]:
        x = trial.suggest_float("x", 0.0, 1.0)
        if trial.suggest_categorical("branch", ["long", "short"]) == "long":
            return x, trial.suggest_float("y", 0.0, 3.0)
        return x, 1.0

    sampler = Hooked(seed=0, multivariate=True, group=True, constant_liar=False, n_startup_trials=6)
    study = optuna.create_study(directions=["minimize", "minimize"], sampler=sampler)
    optuna.logging.set_verbosity(optuna.logging.ERROR)
    study.optimize(objective, n_trials=10)
    # After the random start every group of ours was drawn by our hook, and the trial took its draw.
    assert {c[1] for c in calls if c[0] == "group"} == {("x",), ("branch",), ("y",)}, calls
    assert ("params", ("x",)) in calls and ("params", ("branch",)) in calls
    late = study.trials[-1]
    assert late.params["x"] == 1.0 and late.params["branch"] == "short"


def test_refit_tpe_shadows_no_private_name_of_tpe() -> None:
    # Our subclass adds attributes and methods; none may replace one of Optuna's by accident.
    tpe = optuna.samplers.TPESampler(multivariate=True, group=True, constant_liar=False)
    ours = RefitTPE(seed=1)
    added = set(vars(ours)) - set(vars(tpe))
    assert added and not added & set(dir(optuna.samplers.TPESampler)), added
    assert set(vars(tpe)) <= set(vars(ours))
    for cls in (RefitTPE, TPEBase):
        private = {n for n in vars(cls) if n.startswith("_") and not n.startswith("__")} - {"_abc_impl"}
        hooks = {"_sample", "_sample_relative"} if cls is TPEBase else set()
        assert private & set(dir(optuna.samplers.TPESampler)) == hooks, cls


def test_fixed_trial_replays_parameters_and_records_distributions() -> None:
    # search/_reference.py replays a trial's parameters through the search space with FixedTrial.
    fixed = optuna.trial.FixedTrial({"x": 0.5, "c": "b"}, 4)
    assert fixed.suggest_float("x", 0.0, 1.0) == 0.5 and fixed.suggest_categorical("c", ["a", "b"]) == "b"
    assert fixed.number == 4
    assert fixed.distributions == {"x": FloatDistribution(0.0, 1.0), "c": CategoricalDistribution(["a", "b"])}
    with pytest.raises(ValueError, match="not found"):
        fixed.suggest_float("missing", 0.0, 1.0)
    assert not math.isnan(fixed.params["x"])


# --- Optuna's RDB schema on PostgreSQL (search/_storage.py's PostgresStorage), on a real server.

@pytest.fixture(scope="module")
def pg_url() -> str:
    import pgtest

    server = pgtest.start()
    try:
        yield server.fresh_database()
    finally:
        server.stop()


def _rich_trial(mirror: optuna.Study, k: int) -> FrozenTrial:
    """A finished trial using every field the schema stores: float (log), int and categorical
    parameters in a set order, two values (one infinite), attributes, a constraint, steps."""
    trial = mirror.ask()
    trial.suggest_categorical("c", ["a", "b", None])
    trial.suggest_float("x", 1e-3, 2.0, log=True)
    trial.suggest_int("n", 0, 9)
    trial.set_user_attr("design", {"base": "b", "lengths": [None, 0.1 * k], "k": k})
    trial.set_constraint("overlap", 0.25 - k)
    set_trial_system_attr(trial, "configurator:owner", ["h", k])
    for step, value in ((0, 0.5), (3, float("nan"))):  # Trial.report is single-objective only
        storage_of(mirror).set_trial_intermediate_value(trial_id(trial), step, value)
    return mirror.tell(trial, (1.0 / 3.0 + k, float("inf") if k == 1 else -2.5e-300))


_FIELDS = ("number", "state", "params", "distributions", "user_attrs", "system_attrs", "values",
           "datetime_start", "datetime_complete")


def _same(a: FrozenTrial, b: FrozenTrial) -> None:
    for field in _FIELDS:
        assert getattr(a, field) == getattr(b, field), field
    assert list(a.params) == list(b.params)  # the order too: samplers walk it
    assert a.intermediate_values[0] == b.intermediate_values[0] == 0.5
    assert math.isnan(a.intermediate_values[3]) and math.isnan(b.intermediate_values[3])


def test_one_request_writes_a_trial_as_create_new_trial_does(pg_url: str) -> None:
    import psycopg

    storage = optuna.storages.RDBStorage(pg_url)
    study = optuna.create_study(storage=storage, directions=["minimize", "minimize"], study_name="w")
    study.optimize(lambda t: (t.suggest_float("y", 0, 1), 1.0), n_trials=2)  # Optuna's own trials first
    mirror = optuna.create_study(directions=["minimize", "minimize"])
    templates = [_rich_trial(mirror, k) for k in range(3)]
    with psycopg.connect(pg_url, autocommit=True) as conn:
        for k, frozen in enumerate(templates):
            cur = conn.execute(pg_write_trial_sql(study_id(study), frozen))
            while cur.nextset():
                pass
            tid, number = cur.fetchone()
            assert number == 2 + k  # numbered after every trial
            stored = storage.get_trial(tid)  # Optuna's reader: the schema was written as it expects
            _same(stored, renumbered(frozen, number, tid))
            assert frozen.number == k and trial_id(frozen) == k  # the mirror's own trial is left as it was
            assert stored.constraints == {"overlap": 0.25 - k} and trial_id(stored) == tid
        assert study.get_trials(deepcopy=False)[-1].number == 4  # Optuna's trial cache sees them
        assert backend_of(study) is storage and storage_of(study) is not storage  # the cache around it
        # The reader gives what Optuna's does, for Optuna's trials and ours, skipping the known ones.
        optunas = storage.get_all_trials(study_id(study))
        ours = pg_read_trials(conn, study=study_id(study))
        assert [t.number for t in ours] == [0, 1, 2, 3, 4]
        for a, b in zip(ours[2:], optunas[2:]):
            _same(a, b)
        assert ours[:2] == optunas[:2]
        assert [trial_id(t) for t in pg_read_trials(conn, study=study_id(study),
                                                    exclude={trial_id(optunas[0]), trial_id(optunas[3])})] == \
            [trial_id(optunas[k]) for k in (1, 2, 4)]
        _same(pg_read_trials(conn, trial=trial_id(optunas[3]))[0], optunas[3])
        assert pg_read_trials(conn, trial=10**9) == []
        # Running trials are not finished trials.
        study.ask()
        assert len(pg_read_trials(conn, study=study_id(study))) == 5
        # A write can bring back the finished trials above an id: here trial 4, and itself.
        cur = conn.execute(pg_write_trial_sql(study_id(study), templates[0], after=trial_id(optunas[3])))
        results = [cur.fetchall()]
        while cur.nextset():
            results.append(cur.fetchall())
        ((tid, number),) = results[1]
        assert number == 6  # after the running trial 5
        above = pg_trials(results[2])
        assert [trial_id(t) for t in above] == [trial_id(optunas[4]), tid]
        _same(above[0], optunas[4])
