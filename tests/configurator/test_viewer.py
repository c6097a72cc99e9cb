"""What a person browsing a run meets: the ``pareto`` timeline through pareto.json's front, the
design the viewer comes to rest on, one view per posture framed on the arm, the run summary,
the study in optuna-dashboard, and ``configurator view`` serving the file until Ctrl-C. Where the
web viewer really opens is checked in a browser by docs/screenshots.py."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import optuna
import pytest

from configurator._errors import ConfiguratorError
from configurator.cli._cli import main
from configurator.recording import _layout as L
from configurator.recording import _recording as R
from configurator.recording._view import recording_path, viewer_command, viewer_env, web_url, web_viewer_command
from rrdkit import blueprint_rows, brute_front, one, read_rows

def reaches_all(result: Any) -> bool:
    return bool(result.targets) and max(t.error for t in result.targets) < 1e-3

def test_pareto_timeline_steps_through_pareto_json(setup: dict) -> None:
    """Steps 1..n pareto.json's overall front in order of E_x, step n + 1 the opening design."""
    import json

    from configurator.results._results import write_outputs

    run = setup["run"].parent / "outputs"
    front = json.loads(json.dumps(write_outputs(run, setup["task"], setup["grammar"], setup["study"])))
    overall = sorted((d for d in front["designs"] if d["overall"]), key=lambda d: (d["e_x"], d["e_tau"], d["trial"]))
    trials = [d["trial"] for d in overall]
    assert trials == brute_front({n: (r.e_x, r.e_tau) for n, r in setup["results"].items() if r.feasible})
    rows = read_rows(setup["path"], R.PARETO_TIMELINE)
    assert sorted(rows[L.INSTRUCTIONS]) == list(range(1, len(trials) + 2))
    # The opening design: the least E_tau among the designs reaching every target within 1 mm,
    # else the least E_x.
    results = setup["results"]
    reaching = [n for n in trials if reaches_all(results[n])]
    opening = min(reaching, key=lambda n: results[n].e_tau) if reaching else trials[0]
    for step, trial in enumerate(trials + [opening], start=1):
        text = one(rows, L.INSTRUCTIONS, step)["TextDocument:text"][0]
        assert text.startswith(f"## Trial {trial}\n" if step <= len(trials) else "**The opening design**")
        assert f"## Trial {trial}\n" in text
        place = trials.index(trial) + 1
        assert f"place {place} of {len(trials)}" in text
        assert one(rows, L.FRONT_CURRENT, step)["Points2D:labels"] == [f"trial {trial}"]
        # The 3D view shows that design: its parts at each target's posture.
        for k, target in enumerate(results[trial].targets, start=1):
            (reached,) = one(rows, L.REACHED.format(k=k), step)["Points3D:positions"]
            assert np.allclose(reached, target.reached, atol=1e-6)
        assert one(rows, L.CANDIDATE, step)["Clear:is_recursive"] == [True]
    # The background of the plot at every step: every feasible candidate, the final front.
    assert sorted(rows[L.FRONT_CANDIDATES]) == [1]
    assert len(one(rows, L.FRONT_CANDIDATES, 1)["Points2D:positions"]) == 3
    assert one(rows, L.FRONT_PARETO, 1)["Points2D:labels"] == [f"trial {n}" for n in trials]
    # On the trial timeline, a candidate's document says whether it made the final front.
    for n in range(len(setup["designs"])):
        text = one(setup["rows"], L.INSTRUCTIONS, n)["TextDocument:text"][0]
        if n in trials:
            assert f"on the final front: place {trials.index(n) + 1} of {len(trials)}" in text
        elif n != 4:
            assert "not on the final front" in text

def test_opening_design_rule() -> None:
    """Against hand-made results: reaching every target beats a lower E_tau that misses one."""
    from configurator.evaluation._candidate import CandidateResult, TargetResult
    from configurator.recording._front import opening_design
    from configurator.results._results import TrialRecord

    def record(number: int, errors: list[float], e_tau: float) -> TrialRecord:
        targets = tuple(TargetResult((0.0, 0.0, 0.0), (0.0,), (e, 0.0, 0.0), e, (0.0,)) for e in errors)
        result = CandidateResult(True, 0.0, (), float(sum(errors)), e_tau, 0.0, targets)
        return TrialRecord(number, "COMPLETE", None, result, {})

    front = [record(1, [0.0, 0.0], 5.0), record(2, [0.0, 0.0009], 4.0), record(3, [0.0, 0.002], 1.0),
             record(4, [0.5, 0.5], 0.0)]
    assert opening_design(front).number == 2
    assert opening_design(front[2:]).number == 3  # none reaches every target: the least E_x
    assert opening_design([]) is None

def test_blueprint_comes_to_rest_on_the_opening_design(setup: dict) -> None:
    """The time panel is on ``pareto``, not looping: a file plays to the end of the timeline
    and stops there, and the last step is the opening design (where it really opens is seen in
    the browser: docs/screenshots.py)."""
    import rerun.blueprint as rrb

    merged = {k: v for _, r in blueprint_rows(setup["path"], "/time_panel") for k, v in r.items()}
    assert merged["TimePanelBlueprint:timeline"] == ["pareto"]
    assert merged["TimePanelBlueprint:loop_mode"] == [rrb.components.LoopMode.Off.value]
    rows = read_rows(setup["path"], R.PARETO_TIMELINE)
    last = max(rows[L.INSTRUCTIONS])
    assert one(rows, L.INSTRUCTIONS, last)["TextDocument:text"][0].startswith("**The opening design**")

def test_one_view_per_posture_framed_on_the_arm(setup: dict) -> None:
    from configurator.recording._front import final_front, opening_design
    from configurator.results._results import records

    task = setup["task"]
    views = [L.posture_view(k, None) for k in (1, 2)]
    for k, view in enumerate(views, start=1):
        contents = " ".join(str(c) for c in view.contents) if not isinstance(view.contents, str) else view.contents
        assert f"target_{k}/" in contents and f"target_{3 - k}/" not in contents
    opening = opening_design(final_front(records(setup["study"])))
    points = R.framed_points(task, setup["grammar"], opening)
    # Every framed point (targets, the opening design's boxes at every posture) is within 40 deg
    # of the view axis, and the eye is no further than 3 x the framed extent.
    eye = L.camera(points)
    position = np.array(eye.position.as_arrow_array().to_pylist()[0])
    look = np.array(eye.look_target.as_arrow_array().to_pylist()[0])
    axis = (look - position) / np.linalg.norm(look - position)
    for p in points:
        to = (p - position) / np.linalg.norm(p - position)
        assert np.degrees(np.arccos(np.clip(to @ axis, -1, 1))) < 40.0
    extent = np.linalg.norm(np.ptp(points, axis=0))
    assert np.linalg.norm(look - position) <= 3.0 * extent
    assert all(np.allclose(p, t.position) for p, t in zip(points, task.targets))

def test_run_summary_names_the_front_and_the_opening(setup: dict) -> None:
    rows, results = setup["rows"], setup["results"]
    text = one(rows, L.SUMMARY, None)["TextDocument:text"][0]
    trials = brute_front({n: (r.e_x, r.e_tau) for n, r in results.items() if r.feasible})
    assert text.startswith(f"# {setup['task'].name}\n")
    assert f"{len(setup['designs'])} trials, 3 feasible, {len(trials)} designs on the final front" in text
    table = [line for line in text.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert [int(line.split("|")[2].strip(" *")) for line in table] == trials
    assert "## Opens on trial" in text

def test_optuna_dashboard_names_the_objectives(setup: dict, tmp_path: Path) -> None:
    """The study of a run folder (a journal file), opened by optuna-dashboard as the README
    says: its objectives are named E_x [m] and E_tau [N m], not 0 and 1."""
    import json
    import wsgiref.util

    from optuna.storages.journal import JournalFileBackend
    from optuna_dashboard import wsgi

    from configurator.search._search import make_sampler
    from configurator.search._workers import create_study

    journal = str(tmp_path / "study.journal")
    study = create_study(setup["task"], optuna.storages.JournalStorage(JournalFileBackend(journal)),
                         make_sampler("random", 0))
    study.add_trial(setup["study"].trials[0])
    app = wsgi(optuna.storages.JournalStorage(JournalFileBackend(journal)))

    def get(path: str) -> Any:
        environ: dict[str, Any] = {"PATH_INFO": path}
        wsgiref.util.setup_testing_defaults(environ)
        status: list[str] = []
        body = b"".join(app(environ, lambda s, headers, exc=None: status.append(s)))
        assert status == ["200 OK"], (path, status, body[:200])
        return json.loads(body)

    (summary,) = get("/api/studies")["study_summaries"]
    detail = get(f"/api/studies/{summary['study_id']}")
    assert detail["objective_names"] == ["E_x [m]", "E_tau [N m]"]
    assert len(detail["trials"]) == 1

def test_view_errors_and_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ConfiguratorError, match="no such run folder"):
        recording_path(tmp_path / "missing")
    with pytest.raises(ConfiguratorError, match="no recording"):
        recording_path(tmp_path)
    assert main(["view", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("configurator: ")
    assert main(["view", str(tmp_path), "--web"]) == 2
    (tmp_path / R.RECORDING_NAME).write_bytes(b"")
    command = web_viewer_command(9123, 9124)
    assert Path(command[0]).name == "rerun"
    assert command[1:] == ["--serve-web", "--web-viewer-port", "9123", "--port", "9124", "--bind", "127.0.0.1"]
    assert viewer_command(tmp_path / R.RECORDING_NAME)[1:] == ["--bind", "127.0.0.1", str(tmp_path / R.RECORDING_NAME)]
    url = web_url(9123, "http://127.0.0.1:5/candidates.rrd")
    assert url == "http://127.0.0.1:9123/?url=http%3A%2F%2F127.0.0.1%3A5%2Fcandidates.rrd"
    assert "CI" in viewer_env() or "FORCE_RERUN_ANALYTICS" in viewer_env()

def test_view_without_a_display_is_one_line(setup: dict, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from configurator.cli._cli import main

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", str(setup["run"])]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no display" in err and "--web" in err

def test_view_web_serves_the_file_until_ctrl_c(setup: dict, tmp_path: Path) -> None:
    """`view --web` prints the page, serves the recording file beside the viewer, and stops
    every process it started on Ctrl-C (SIGINT)."""
    import os
    import signal
    import subprocess
    import sys
    import urllib.parse
    import urllib.request

    from configurator.recording._view import free_port

    port = free_port()
    root = Path(__file__).resolve().parents[2]
    view = subprocess.Popen([sys.executable, "-m", "configurator", "view", str(setup["run"]), "--web", "--port", str(port)],
                            cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        lines = [view.stdout.readline() for _ in range(4)]
        assert "Ctrl-C" in lines[0] and "WebGPU" in lines[2], lines
        page, webgl = lines[1].strip(), lines[3].strip()
        assert webgl == page + "&renderer=webgl"
        target = urllib.parse.parse_qs(urllib.parse.urlsplit(page).query)["url"][0]
        file_url = target
        assert urllib.request.urlopen(file_url, timeout=30).read() == setup["path"].read_bytes()
        assert urllib.request.urlopen(page, timeout=30).status == 200
        assert viewer_processes(port), "the web viewer's server runs"
    finally:
        os.kill(view.pid, signal.SIGINT)
        assert view.wait(timeout=30) == 0, view.stderr.read()
    import socket

    with socket.socket() as s:
        assert s.connect_ex(("127.0.0.1", port)) != 0, "the web viewer still listens after Ctrl-C"
    with pytest.raises(OSError):
        urllib.request.urlopen(file_url, timeout=5)
    assert not viewer_processes(port), "a viewer process outlived Ctrl-C"

def viewer_processes(port: int) -> list[str]:
    """Process ids whose command line is the web viewer's server on ``port``."""
    import subprocess

    found = subprocess.run(["pgrep", "-f", "--", f"--web-viewer-port {port} "], capture_output=True, text=True)
    return found.stdout.split()


def test_a_run_without_a_feasible_design_opens_on_its_trials(setup: dict, tmp_path: Path) -> None:
    """No front: no ``pareto`` timeline; the time panel is on ``trial`` and the summary says why."""
    study = optuna.create_study(directions=["minimize", "minimize"])
    for t in setup["study"].get_trials():
        if t.number in (1, 3, 4):  # overlapping, not derivable, failed
            study.add_trial(t)
    path = R.record_run(tmp_path, setup["task"], setup["grammar"], study)
    merged = {k: v for _, r in blueprint_rows(path, "/time_panel") for k, v in r.items()}
    assert merged["TimePanelBlueprint:timeline"] == ["trial"]
    assert not read_rows(path, R.PARETO_TIMELINE)[L.INSTRUCTIONS]
    text = one(read_rows(path), L.SUMMARY, None)["TextDocument:text"][0]
    assert "0 feasible, 0 designs on the final front" in text and "No feasible design" in text
