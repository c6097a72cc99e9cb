"""Running a study's trials in one or several processes, on one host or several.

- Opening a study: created or loaded under the study lock, its fingerprint checked (or recorded),
  and a number drawn for every process from a counter in the study's system attributes, so no
  two processes ever share a seed, whatever host they run on.
- Only :class:`CandidateFailed` fails a trial and goes on; any other exception stops the run.
- Worker processes die with the main process (``PR_SET_PDEATHSIG`` and a parent watch), stop
  after their current trial when the run is asked to stop, and hand every finished trial to
  the main process (for the progress bar; the trial itself, not its id: no read of the storage)
  and their failure (for the exit status).
"""

from __future__ import annotations

import multiprocessing
import os
import queue
import signal
import sys
import threading
import time
import traceback
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import optuna

from .._errors import ConfiguratorError, RunFailed
from ..objectives._registry import DEFAULT_OBJECTIVES, metric_names
from ..task._task import Task
from ._fingerprint import ATTR_FINGERPRINT, FingerprintMismatch, changes, check_fingerprint, run_fingerprint
from ._optuna import study_id
from ._reference import check_evaluation
from ._storage import (describe_url, fail_stale_trials, folder_study, lost_connection, mark_owner, open_storage,
                       study_lock, study_names)

#: Seeds the samplers take: numpy's RandomState accepts 0 .. 2**32 - 1.
SEED_LIMIT = 2**32
#: Study system attribute: how many processes have ever run trials of this study.
ATTR_PROCESSES = "configurator:processes"

#: The default objectives' names, as optuna-dashboard shows them (``Study.set_metric_names``;
#: a task's own from ``objectives._registry.metric_names``).
METRIC_NAMES = tuple(metric_names(DEFAULT_OBJECTIVES))

Callback = Callable[[optuna.Study, optuna.trial.FrozenTrial], None]
StopFlag = Callable[[], bool]


@dataclass(frozen=True)
class SearchSettings:
    """How to run: where the study lives, how many processes, which sampler."""

    storage: str | None = None  # an Optuna RDB URL; None: a journal file in the run folder
    workers: int = 1
    sampler: str | None = None  # None: the task's; else one of search._search.SAMPLERS


def process_seed(task_seed: int, number: int) -> int:
    """The sampler seed of the study's process ``number``: the task seed for the first, then a
    hash of both, always within the samplers' range (resumed runs never overflow it)."""
    if number == 0:
        return task_seed % SEED_LIMIT
    return int(np.random.SeedSequence([task_seed, number]).generate_state(1)[0])


def create_study(task: Task, storage: optuna.storages.BaseStorage,
                 sampler: optuna.samplers.BaseSampler | None = None) -> optuna.Study:
    """The task's study in ``storage``, created when missing."""
    try:  # load first: a create of an existing study still writes a record to a journal
        return optuna.load_study(study_name=task.name, storage=storage, sampler=sampler)
    except KeyError:
        pass
    study = optuna.create_study(study_name=task.name, storage=storage, directions=["minimize"] * len(task.objectives),
                                sampler=sampler, load_if_exists=True)
    with warnings.catch_warnings():  # named for optuna-dashboard, which shows "0" and "1" otherwise
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        study.set_metric_names(metric_names(task.objectives))
    return study


def load_study(task: Task, run_dir: Path, url: str | None = None) -> optuna.Study:
    """The run's existing study, read only (nothing in the run folder is written), its
    evaluation checked (search/_reference.py).

    Raises ConfiguratorError when there is none, :class:`EvaluationChanged` when the current
    code evaluates its first trials differently.
    """
    storage = open_storage(run_dir, url, read_only=True)
    try:
        study = optuna.load_study(study_name=task.name, storage=storage, sampler=optuna.samplers.RandomSampler())
    except KeyError:
        raise ConfiguratorError(f"{run_dir}: no study named {task.name!r} (run `configurator solve` first)") from None
    check_evaluation(task, study.get_trials(deepcopy=False), str(run_dir) if url is None else describe_url(url))
    return study


def check_one_study(task: Task, storage: optuna.storages.BaseStorage, run_dir: Path, journal: bool,
                    where: str) -> None:
    """A run folder holds one study: refuse a task of another name, as a changed task.

    The folder's study is every study of its journal, or, in a database (which holds many), the
    one its outputs were made from (run.json) while it still exists there.
    """
    present = study_names(storage)
    if journal:
        others = sorted(present - {task.name})
    else:
        recorded = folder_study(run_dir)
        others = [recorded] if recorded is not None and recorded != task.name and recorded in present else []
    if not others:
        return
    old = others[0]
    recorded = storage.get_study_system_attrs(storage.get_study_id_from_name(old)).get(ATTR_FINGERPRINT)
    changed = [f"the name ({old!r} -> {task.name!r})"] + (changes(recorded, run_fingerprint(task)) if recorded else [])
    raise FingerprintMismatch(
        f"{where}: the study there was made for another problem ({', '.join(changed)} changed; a run folder "
        "holds one study); start a new run with another --out, or pass --new to move the old study aside")


def open_study(task: Task, storage: optuna.storages.BaseStorage, processes: int, where: str) -> list[int]:
    """Create or load the task's study, check its fingerprint, draw ``processes`` process numbers.

    Raises :class:`FingerprintMismatch` when the study was made for another problem.
    """
    current = run_fingerprint(task)
    with study_lock(storage):
        study = create_study(task, storage)
        attrs = storage.get_study_system_attrs(study_id(study))
        recorded = attrs.get(ATTR_FINGERPRINT)
        if recorded is None and not study.get_trials(deepcopy=False):
            storage.set_study_system_attr(study_id(study), ATTR_FINGERPRINT, current)
        else:
            check_fingerprint(recorded, current, where)
    # Outside the lock (evaluations take a while) and before any write: a refused study is untouched.
    check_evaluation(task, study.get_trials(deepcopy=False), where)
    with study_lock(storage):
        first = int(storage.get_study_system_attrs(study_id(study)).get(ATTR_PROCESSES, 0))
        storage.set_study_system_attr(study_id(study), ATTR_PROCESSES, first + processes)
    fail_stale_trials(study)
    return list(range(first, first + processes))


def _owned(objective: Callable[[optuna.Trial], tuple[float, float]]) -> Callable[[optuna.Trial], tuple[float, float]]:
    def run(trial: optuna.Trial) -> tuple[float, float]:
        mark_owner(trial)
        return objective(trial)

    return run


def optimize(task: Task, storage: optuna.storages.BaseStorage, sampler: str, seed: int, trials: int,
             callbacks: list[Callback]) -> optuna.Study:
    """Run ``trials`` trials of the task's study in this process with sampler seed ``seed``."""
    from grammar import Grammar

    from ._search import CandidateFailed, Objective, known_results, make_sampler

    study = create_study(task, storage, make_sampler(sampler, seed))
    objective = Objective(task, Grammar(task.catalog), known_results(study), sampler)
    if sampler == "tpe-plain":  # the search before issue 12, kept for comparison
        study.optimize(_owned(objective), n_trials=trials, catch=(CandidateFailed,), callbacks=callbacks)
    else:
        from ._loop import MirroredLoop

        MirroredLoop(study).run(_owned(objective), trials, (CandidateFailed,), callbacks)
    return study


def _die_with_parent(parent: int) -> None:
    """Ask the kernel for SIGTERM when the parent dies; check it did not die already."""
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent:
        os._exit(1)


def _worker(task: Task, run_dir: Path, settings: SearchSettings, seed: int, trials: int, parent: int,
            stop: "multiprocessing.synchronize.Event", events: "multiprocessing.Queue") -> None:
    # Ctrl-C and a closed terminal reach the whole process group: the main process decides, workers only stop.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    _die_with_parent(parent)
    optuna.logging.set_verbosity(optuna.logging.ERROR)

    def report(study: optuna.Study, trial: optuna.trial.FrozenTrial) -> None:
        events.put(("trial", trial))  # the trial itself: the main process need not read it back
        if stop.is_set() or os.getppid() != parent:
            study.stop()

    try:
        optimize(task, open_storage(run_dir, settings.storage), settings.sampler or task.sampler, seed, trials,
                 [report])
    except BaseException as exc:  # noqa: BLE001 - every failure goes to the main process, then exit 1
        lost = lost_connection(exc, settings.storage)
        line = str(lost) if lost is not None else f"{type(exc).__name__}: {exc}".splitlines()[0]
        events.put(("error", line, traceback.format_exc()))
        events.close()
        events.join_thread()
        os._exit(1)
    events.close()
    events.join_thread()


def run_search(task: Task, run_dir: Path, settings: SearchSettings = SearchSettings(),
               callbacks: list[Callback] | None = None, stop: StopFlag | None = None,
               on_open: Callable[[], None] | None = None) -> optuna.Study:
    """Add ``task.trials`` trials to the study (shared among ``settings.workers`` processes).

    ``stop()`` is polled; once true every process ends after its current trial. Raises
    :class:`RunFailed` when a worker process failed, and any exception that is not a candidate's
    own failure (the trials finished before it stay in the study). ``on_open()`` is called once
    the study is open and its fingerprint checked, before the first trial.
    """
    level = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.ERROR)  # no INFO line per trial; the caller's level back after
    try:
        return _run_search(task, run_dir, settings, list(callbacks or []), stop, on_open)
    except Exception as exc:
        lost = lost_connection(exc, settings.storage)
        if lost is None:
            raise
        lost.detail = traceback.format_exc()  # for --debug
        raise lost from exc
    finally:
        optuna.logging.set_verbosity(level)


def _run_search(task: Task, run_dir: Path, settings: SearchSettings, callbacks: list[Callback],
                stop: StopFlag | None, on_open: Callable[[], None] | None) -> optuna.Study:
    storage = open_storage(run_dir, settings.storage)
    workers = max(1, min(settings.workers, task.trials))
    check_one_study(task, storage, run_dir, settings.storage is None, str(run_dir))
    numbers = open_study(task, storage, workers, str(run_dir) if settings.storage is None else "--storage")
    if on_open is not None:
        on_open()
    shares = [task.trials // workers + (k < task.trials % workers) for k in range(workers)]
    context = multiprocessing.get_context("spawn")
    stop_all = context.Event()
    events = context.Queue()
    helpers = [context.Process(target=_worker, daemon=True,
                               args=(task, run_dir, settings, process_seed(task.seed, numbers[k]), shares[k],
                                     os.getpid(), stop_all, events))
               for k in range(1, workers)]
    for p in helpers:
        p.start()
    watching = threading.Event()
    errors: list[tuple[str, str]] = []

    def forward(study: optuna.Study) -> None:
        """Hand the workers' finished trials to the callbacks, from the main thread; a worker
        that died (killed: no message) stops the run."""
        for p in helpers:
            if p.exitcode not in (None, 0) and not errors:
                errors.append((f"exited with status {p.exitcode}", ""))
                stop_all.set()
        while True:
            try:
                kind, *rest = events.get_nowait()
            except queue.Empty:
                return
            if kind == "trial":
                for cb in callbacks:
                    cb(study, rest[0])
            else:
                errors.append((rest[0], rest[1]))
                stop_all.set()

    def watch_stop() -> None:
        while not watching.is_set():
            if stop is not None and stop():
                stop_all.set()
            if stop_all.is_set():
                return
            time.sleep(0.05)

    def main_callback(study: optuna.Study, trial: optuna.trial.FrozenTrial) -> None:
        for cb in callbacks:
            cb(study, trial)
        forward(study)
        if stop_all.is_set():
            study.stop()

    watcher = threading.Thread(target=watch_stop, daemon=True)
    watcher.start()
    study = create_study(task, storage)
    try:
        if not stop_all.is_set():
            study = optimize(task, storage, settings.sampler or task.sampler, process_seed(task.seed, numbers[0]), shares[0],
                             [main_callback])
    except BaseException:
        stop_all.set()
        raise
    finally:
        while any(p.is_alive() for p in helpers):
            forward(study)
            for p in helpers:
                p.join(timeout=0.05)
        watching.set()
        forward(study)
    if errors:
        failed = RunFailed(f"a worker process failed: {errors[0][0]}")
        failed.detail = errors[0][1]  # the worker's traceback, for --debug
        raise failed
    return study
