"""What a person browsing a run meets: the ``pareto`` timeline through pareto.json's front, the
design the viewer comes to rest on, one view per posture framed on the arm, the run summary,
the study in optuna-dashboard, and ``configurator view --web`` serving the recording and nothing
else until a signal stops it. Where the
web viewer really opens is checked in a browser by docs/screenshots.py."""

from __future__ import annotations

import http.client
import os
import shutil
import signal
import subprocess
import sys
import urllib.parse
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import pytest

from configurator._errors import ConfiguratorError
from configurator.cli._cli import main
from configurator.recording import _layout as L
from configurator.recording import _recording as R
from configurator.recording._view import recording_path, viewer_command, viewer_env
from configurator.recording._web import web_url, web_viewer_command
from prockit import Processes, alive, children, command_line, free_port, listening, read_lines, wait_for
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
    from configurator.recording._front import opening_design
    from configurator.results._recommend import final_front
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

ROOT = Path(__file__).resolve().parents[2]


def start_view(processes: Processes, run: Path) -> dict[str, Any]:
    """A real ``configurator view RUN --web`` on a free port, once it has printed its page: the
    process, the page, the file URL and every port its servers listen on."""
    port = free_port()
    view = processes.start([sys.executable, "-m", "configurator", "view", str(run), "--web", "--port", str(port)],
                           cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = read_lines(view, 4)
    assert "Ctrl-C" in lines[0] and "WebGPU" in lines[2], lines
    page, webgl = lines[1].strip(), lines[3].strip()
    assert webgl == page + "&renderer=webgl"
    file_url = urllib.parse.parse_qs(urllib.parse.urlsplit(page).query)["url"][0]
    # The web viewer's server: a child of view, its page and gRPC ports on its command line.
    (viewer,) = children(view.pid)
    argv = command_line(viewer)
    ports = [port, int(argv[argv.index("--port") + 1]), urllib.parse.urlsplit(file_url).port]
    assert int(argv[argv.index("--web-viewer-port") + 1]) == port
    assert all(listening(p) for p in ports), ports
    return {"process": view, "page": page, "file_url": file_url, "ports": ports, "viewer": viewer}


def stop_view(view: dict[str, Any], sig: signal.Signals) -> None:
    """Send ``sig`` to view --web: it exits 0 and no server it started is left (process, ports)."""
    process = view["process"]
    os.kill(process.pid, sig)
    wait_for(lambda: process.poll() is not None, f"view --web gone after {sig.name}")
    assert process.returncode == 0, process.stderr.read()
    wait_for(lambda: not alive(view["viewer"]), f"the web viewer's server gone after {sig.name}")
    assert not [p for p in view["ports"] if listening(p)], f"still listening after {sig.name}"


@pytest.fixture(scope="module")
def another_view(setup: dict) -> Any:
    """Another ``view --web`` running all along: the tests' own must not depend on being alone."""
    others = Processes()
    try:
        yield start_view(others, setup["run"])
    finally:
        others.stop_all()


def run_folder_as_solve_writes_it(setup: dict, folder: Path) -> Path:
    """A run folder whose outputs are links through ``.outputs/current/`` (as solve writes them)."""
    outputs = folder / ".outputs" / "set-1"
    outputs.mkdir(parents=True)
    shutil.copy(setup["path"], outputs / R.RECORDING_NAME)
    (outputs / "task.json").write_text("{}")
    (folder / ".outputs" / "current").symlink_to("set-1")
    for name in (R.RECORDING_NAME, "task.json"):
        (folder / name).symlink_to(Path(".outputs") / "current" / name)
    (folder / "study.journal").write_text("")
    return folder


def get(url: str, path: str, method: str = "GET", headers: dict[str, str] | None = None) -> tuple[int, dict, bytes]:
    """A raw HTTP request (the path as written: ``..`` and escapes are not normalised)."""
    parts = urllib.parse.urlsplit(url)
    connection = http.client.HTTPConnection(parts.hostname, parts.port, timeout=60)
    try:
        connection.request(method, path, headers=headers or {})
        response = connection.getresponse()
        return response.status, dict(response.getheaders()), response.read()
    finally:
        connection.close()


def test_view_web_serves_the_recording_and_nothing_else(setup: dict, another_view: dict, processes: Processes,
                                                        tmp_path: Path) -> None:
    """Only ``/candidates.rrd``, only while it resolves inside the run folder; no other file, no
    listing, no traversal; the cross-origin header names the viewer's page only."""
    run = run_folder_as_solve_writes_it(setup, tmp_path / "run")
    view = start_view(processes, run)
    recording = setup["path"].read_bytes()
    origin = f"http://127.0.0.1:{view['ports'][0]}"
    files = view["file_url"]
    assert urllib.request.urlopen(files, timeout=60).read() == recording
    assert urllib.request.urlopen(view["page"], timeout=60).status == 200
    status, headers, body = get(files, "/candidates.rrd", headers={"Origin": origin})
    assert (status, body, headers["Access-Control-Allow-Origin"]) == (200, recording, origin)
    status, headers, body = get(files, "/candidates.rrd", "HEAD")
    assert status == 200 and int(headers["Content-Length"]) == len(recording) and body == b""
    assert "Access-Control-Allow-Origin" not in get(files, "/candidates.rrd", headers={"Origin": "http://evil.example"})[1]
    # Another run's viewer page is another origin.
    other = f"http://127.0.0.1:{another_view['ports'][0]}"
    assert "Access-Control-Allow-Origin" not in get(files, "/candidates.rrd", headers={"Origin": other})[1]
    for path in ["/", "/task.json", "/study.journal", "/.outputs/", "/.outputs/current/candidates.rrd",
                 "/.outputs/set-1/task.json", "/../candidates.rrd", "/../../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd",
                 "/candidates.rrd/", "/candidates.rrd/..", "/candidates.rrd?x=1", "/./candidates.rrd",
                 "/%63andidates.rrd", f"/{run}/candidates.rrd"]:
        status, headers, body = get(files, path)
        assert status == 404 and recording[:64] not in body and b"<a href" not in body, path
        assert "Access-Control-Allow-Origin" not in headers, path
    assert get(files, "/candidates.rrd", "POST")[0] == 501
    assert get(files, "/candidates.rrd", "OPTIONS")[0] == 501
    # A name that points at 127.0.0.1 (DNS rebinding) is not ours.
    assert get(files, "/candidates.rrd", headers={"Host": f"evil.example:{view['ports'][2]}"})[0] == 403
    # Rerun's own server has the viewer's page, not the run's files.
    for path in ["/task.json", "/candidates.rrd", "/../../../etc/passwd"]:
        assert get(view["page"], path)[0] == 404, path
    # A link planted after the start that leads out of the run folder is refused at the request.
    outside = tmp_path / "secret.rrd"
    outside.write_bytes(b"not the run's")
    (run / R.RECORDING_NAME).unlink()
    (run / R.RECORDING_NAME).symlink_to(outside)
    status, _, body = get(files, "/candidates.rrd")
    assert status == 404 and b"not the run's" not in body
    stop_view(view, signal.SIGINT)


def test_view_web_refuses_a_recording_linked_out_of_the_run(setup: dict, tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    """``candidates.rrd`` a link to a file outside the run folder: one line, exit 2, nothing started."""
    run = tmp_path / "run"
    run.mkdir()
    outside = tmp_path / "elsewhere" / R.RECORDING_NAME
    outside.parent.mkdir()
    shutil.copy(setup["path"], outside)
    (run / R.RECORDING_NAME).symlink_to(outside)
    port = free_port()
    assert main(["view", str(run), "--web", "--port", str(port)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "leads out of its run folder" in err and str(outside) in err
    assert not listening(port)
    (run / R.RECORDING_NAME).unlink()
    (run / R.RECORDING_NAME).symlink_to("../../../../../../../../etc/passwd")
    assert main(["view", str(run), "--web", "--port", str(port)]) == 2
    assert "leads out of its run folder" in capsys.readouterr().err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name)
def test_view_web_stops_every_server_on_a_signal(setup: dict, another_view: dict, processes: Processes,
                                                 sig: signal.Signals) -> None:
    """Ctrl-C, SIGTERM or SIGHUP: view --web exits 0, the web viewer's process is gone and its
    page, gRPC and file ports are free; the other view --web still serves."""
    view = start_view(processes, setup["run"])
    assert urllib.request.urlopen(view["file_url"], timeout=60).read() == setup["path"].read_bytes()
    stop_view(view, sig)
    assert all(listening(p) for p in another_view["ports"])


def test_view_web_server_dies_with_a_killed_view(setup: dict, processes: Processes) -> None:
    """view --web killed outright (SIGKILL, no clean-up): its web viewer goes too (Linux)."""
    view = start_view(processes, setup["run"])
    os.kill(view["process"].pid, signal.SIGKILL)
    wait_for(lambda: not alive(view["viewer"]), "the web viewer's server gone after view was killed")
    wait_for(lambda: not any(listening(p) for p in view["ports"]), "every port free after view was killed")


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
