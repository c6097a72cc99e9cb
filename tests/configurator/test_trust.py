"""Runs you can trust on one machine: the fingerprint refuses another problem, kill -9 loses
nothing, stale trials and cut journal lines are repaired, workers die with the main process,
seeds never repeat, and only a candidate's own failure fails its trial."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import optuna
import pytest

from configurator.cli._cli import main
from configurator.search._storage import ATTR_OWNER, fail_stale_trials, open_storage, repair_journal
from configurator.search._workers import (ATTR_PROCESSES, SEED_LIMIT, SearchSettings, create_study, open_study,
                                          process_seed, run_search)
from configurator.task._task import load_task

from testkit import two_joint_task

ROOT = Path(__file__).resolve().parents[2]



def _task(tmp_path: Path, trials: int = 6, tx: float = 0.15, name: str = "t") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(two_joint_task("trust", trials, ((tx, 0.05, 0.30),)))
    return path


def _cli(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "configurator", *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _study(run_dir: Path) -> optuna.Study:
    return optuna.load_study(study_name="trust", storage=open_storage(run_dir, None))


def _states(study: optuna.Study) -> dict[str, int]:
    out: dict[str, int] = {}
    for t in study.get_trials(deepcopy=False):
        out[t.state.name] = out.get(t.state.name, 0) + 1
    return out


def test_a_changed_task_is_refused_and_budget_or_seed_resume(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "run"
    task = _task(tmp_path, trials=3)
    assert main(["solve", str(task), "--out", str(out), "--quiet", "--no-recording"]) == 0
    # Budget and seed are not the problem: they resume.
    assert main(["solve", str(task), "--out", str(out), "--quiet", "--no-recording", "--trials", "2", "--seed", "9"]) == 0
    assert _states(_study(out)) == {"COMPLETE": 5}
    before = (out / "study.journal").read_bytes()
    capsys.readouterr()
    moved = _task(tmp_path, trials=3, tx=0.25, name="moved")
    assert main(["solve", str(moved), "--out", str(out), "--quiet", "--no-recording"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "[[targets]] changed" in err and "--out" in err and "--new" in err, err
    assert (out / "study.journal").read_bytes() == before
    # So is another joint count, named as the task file names it.
    assert main(["solve", str(task), "--out", str(out), "--quiet", "--no-recording", "--joints", "3"]) == 2
    assert "[search] joints changed" in capsys.readouterr().err


def test_the_catalog_content_is_in_the_fingerprint(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    catalog = tmp_path / "cat.toml"
    catalog.write_text((ROOT / "catalogs" / "actuator_module.toml").read_text())
    task = _task(tmp_path, trials=2)
    task.write_text(task.read_text().replace('"actuator_module"', f'"{catalog}"'))
    out = tmp_path / "run"
    assert main(["solve", str(task), "--out", str(out), "--quiet", "--no-recording"]) == 0
    catalog.write_text(catalog.read_text().replace("rated_torque = ", "rated_torque = 1", 1))
    assert main(["solve", str(task), "--out", str(out), "--quiet", "--no-recording"]) == 2
    assert "the catalog's content changed" in capsys.readouterr().err


def test_process_numbers_never_repeat_and_seeds_stay_in_range(tmp_path: Path) -> None:
    task = load_task(_task(tmp_path))
    storage = open_storage(tmp_path, None)
    assert open_study(task, storage, 1, "here") == [0]
    assert open_study(task, storage, 3, "here") == [1, 2, 3]
    assert storage.get_study_system_attrs(create_study(task, storage)._study_id)[ATTR_PROCESSES] == 4
    seeds = {process_seed(SEED_LIMIT - 1, n) for n in range(1000)}
    assert len(seeds) == 1000 and all(0 <= s < SEED_LIMIT for s in seeds)
    assert process_seed(7, 0) == 7
    # Samplers accept every one of them (numpy's limit is the reason for SEED_LIMIT).
    optuna.samplers.RandomSampler(seed=max(seeds)).reseed_rng()


def test_only_dead_processes_trials_are_failed(tmp_path: Path) -> None:
    study = optuna.create_study(storage=open_storage(tmp_path, None), directions=["minimize", "minimize"])
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    owners = {"live": [socket.gethostname(), os.getppid()], "dead": [socket.gethostname(), dead.pid],
              "other host": ["elsewhere", dead.pid], "no owner": None}
    trials = {}
    for what, owner in owners.items():
        trials[what] = study.ask()
        if owner is not None:
            study._storage.set_trial_system_attr(trials[what]._trial_id, ATTR_OWNER, owner)
    assert fail_stale_trials(study) == [trials["dead"].number]
    states = {what: study._storage.get_trial(t._trial_id).state.name for what, t in trials.items()}
    assert states == {"live": "RUNNING", "dead": "FAIL", "other host": "RUNNING", "no owner": "RUNNING"}


def test_a_cut_last_journal_line_is_dropped_with_a_warning(tmp_path: Path) -> None:
    out = tmp_path / "run"
    task = _task(tmp_path, trials=4)
    assert main(["solve", str(task), "--out", str(out), "--quiet", "--no-recording"]) == 0
    journal = out / "study.journal"
    lines = journal.read_bytes().splitlines(keepends=True)
    journal.write_bytes(b"".join(lines[:-1]) + lines[-1][: len(lines[-1]) // 2])
    with pytest.warns(RuntimeWarning, match="dropped its last line"):
        assert repair_journal(journal)
    assert journal.read_bytes() == b"".join(lines[:-1])
    assert not repair_journal(journal)
    # Each trial is one journal write (search/_loop.py): the cut write was the whole last trial,
    # so it is gone; the resumed run adds 2 to the 3 left and nothing is RUNNING.
    proc = subprocess.run([sys.executable, "-m", "configurator", "solve", str(task), "--out", str(out), "--quiet",
                           "--no-recording", "--trials", "2"], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    states = _states(_study(out))
    assert sum(states.values()) == 5 and states.get("RUNNING", 0) == 0, states


def test_kill_9_during_the_search_loses_no_trial_and_blocks_nothing(tmp_path: Path) -> None:
    out = tmp_path / "run"
    task = _task(tmp_path, trials=2000)
    proc = _cli("solve", str(task), "--out", str(out), "--quiet", "--no-recording", "--workers", "2")
    try:
        workers = _owners(out, 2, finished=10)
    finally:
        proc.kill()
    assert proc.pid in workers
    proc.wait()
    # The worker process dies with the main one (within a trial or two).
    (worker,) = workers - {proc.pid}
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and _alive(worker):
        time.sleep(0.1)
    assert not _alive(worker)
    before = {t.number for t in _study(out).get_trials(deepcopy=False)
              if t.state == optuna.trial.TrialState.COMPLETE}
    # The lock Optuna's default journal lock leaves behind when killed (older versions used it).
    (out / "study.journal.lock").symlink_to(out / "study.journal")
    started = time.monotonic()
    assert main(["solve", str(task), "--out", str(out), "--quiet", "--no-recording", "--trials", "3"]) == 0
    assert time.monotonic() - started < 25  # no stale lock waited for (Optuna's grace period is 30 s)
    assert not (out / "study.journal.lock").is_symlink()
    after = _study(out).get_trials(deepcopy=False)
    assert before <= {t.number for t in after if t.state == optuna.trial.TrialState.COMPLETE}
    assert not [t for t in after if t.state == optuna.trial.TrialState.RUNNING]


def _owners(run_dir: Path, count: int, finished: int = 0, seconds: float = 120) -> set[int]:
    """Wait until ``count`` processes run trials of the run's study and ``finished`` trials are done."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        time.sleep(0.3)
        try:
            trials = _study(run_dir).get_trials(deepcopy=False)
        except KeyError:  # the study is not created yet
            continue
        pids = {t.system_attrs[ATTR_OWNER][1] for t in trials if ATTR_OWNER in t.system_attrs}
        if len(pids) >= count and sum(t.state.is_finished() for t in trials) >= finished:
            return pids
    raise AssertionError(f"{count} processes did not start trials in {seconds} s")


def _alive(pid: int) -> bool:
    from configurator.search._storage import pid_alive

    return pid_alive(pid)


def test_a_dead_worker_makes_the_run_fail_with_its_reason(tmp_path: Path) -> None:
    out = tmp_path / "run"
    # 500 trials a process: with duplicates skipping the evaluation, 206 trials had finished when
    # the spawned worker (which imports the stack first) was killed in one clean-clone CI run,
    # above the 200 a process of 400 trials; the main one must be far from its share.
    task = _task(tmp_path, trials=1000)
    proc = _cli("solve", str(task), "--out", str(out), "--quiet", "--no-recording", "--workers", "2")
    try:
        (worker,) = _owners(out, 2) - {proc.pid}
    except BaseException:
        proc.kill()
        raise
    os.kill(worker, signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("configurator: the search stopped: a worker process failed: exited with status -9; "
                           "the "), err
    # The main process stopped soon after (not at the end of its 500 trials) and wrote the outputs.
    kept = json.loads((out / "pareto.json").read_text())["trials"]
    assert f"the {kept} finished trials are kept and written" in last and kept < 500, err


def test_an_error_that_is_not_a_candidates_stops_the_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                          capsys: pytest.CaptureFixture) -> None:
    from configurator.search import _search

    calls = []
    real = _search.evaluate_design

    def broken(*args):
        calls.append(1)
        if len(calls) == 3:
            raise ZeroDivisionError("a bug, not a candidate")
        return real(*args)

    monkeypatch.setattr(_search, "evaluate_design", broken)
    task = load_task(_task(tmp_path, trials=10))
    with pytest.raises(ZeroDivisionError, match="a bug"):
        run_search(task, tmp_path / "run", SearchSettings(sampler="random"))
    assert _states(_study(tmp_path / "run")) == {"COMPLETE": 2, "FAIL": 1}
    # From the command line: one line, exit 1, the outputs of the finished trials written.
    calls.clear()
    out = tmp_path / "cli"
    assert main(["solve", str(_task(tmp_path, trials=10)), "--out", str(out), "--quiet", "--no-recording"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "the search stopped: ZeroDivisionError: a bug, not a candidate" in err, err
    assert json.loads((out / "pareto.json").read_text())["trials"] == 3


def test_a_warning_says_when_no_design_reaches_a_target(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    far = _task(tmp_path, trials=3, tx=5.0, name="far")
    assert main(["solve", str(far), "--out", str(tmp_path / "far"), "--no-recording"]) == 0
    err = capsys.readouterr().err
    assert "configurator: warning: target 1 at (5, 0.05, 0.3) m: no design on the front reaches it within 1 mm" in err
    near = _task(tmp_path, trials=3)
    assert main(["solve", str(near), "--out", str(tmp_path / "near"), "--no-recording"]) == 0
    front = json.loads((tmp_path / "near" / "pareto.json").read_text())
    reached = any(t["error"] < 1e-3 for d in front["designs"] for t in d["targets"])
    assert ("no design on the front reaches it" in capsys.readouterr().err) == (not reached)
