"""The run recording: written from a real study of real evaluations, read back from the .rrd.

The study is an in-memory Optuna study whose trials carry what the search stores (the design and
``evaluate_design``'s result): feasible designs of 2 and 3 joints, an overlapping 4-joint design,
a design that does not derive (a failed trial) and a failed trial without attributes.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import pytest
from rerun.chunk import RrdReader

from configurator.recording import _recording as R
from configurator.evaluation._candidate import build, evaluate_design
from configurator.cli._cli import main
from configurator.evaluation._design import Design
from configurator._errors import ConfiguratorError
from configurator.search._search import ATTR_DESIGN, ATTR_RESULT
from configurator.task._task import load_task
from configurator.recording._view import recording_path, viewer_command, viewer_env
from grammar import Derivation, Grammar, check_overlaps, derive, load_catalog

TASK = """
name = "rec"
catalog = "actuator_module"
[base]
x = [-0.3, 0.0]
y = [-0.2, 0.2]
z = [0.0, 0.0]
[search]
joints = [2, 3]
trials = 10
[payload]
mass = 0.2
[[targets]]
position = [0.25, 0.0, 0.30]
[[targets]]
position = [0.20, 0.10, 0.25]
[[targets]]
position = [0.15, -0.10, 0.35]
"""

RED = int(R._OVERLAP_PACKED)


@pytest.fixture(scope="module")
def setup(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    folder = tmp_path_factory.mktemp("task")
    (folder / "rec.toml").write_text(TASK)
    task = load_task(folder / "rec.toml")
    grammar = Grammar(load_catalog(task.catalog_path))
    rng = np.random.default_rng(7)
    base = (-0.2, 0.05, 0.0)

    def overlapping(joints: int) -> Derivation:
        for _ in range(5000):
            d = grammar.random(rng, joints)
            if check_overlaps(derive(grammar, d, base)).violation > 0.0:
                return d
        raise AssertionError("no overlapping design found")

    designs: list[Design | None] = [
        Design(grammar.random(rng, 3), base),
        Design(overlapping(4), base),  # many parts ...
        Design(grammar.random(rng, 2), (-0.1, -0.1, 0.0)),  # ... then fewer
        Design(Derivation(grammar.bases[0], ("no_such_link",), (None,)), base),  # does not derive
        None,  # failed before the design was recorded
        Design(grammar.random(rng, 3), (-0.25, 0.1, 0.0)),
    ]
    study = optuna.create_study(directions=["minimize", "minimize"])
    results = {}
    for number, design in enumerate(designs):
        if design is None:
            study.add_trial(optuna.trial.create_trial(state=optuna.trial.TrialState.FAIL))
            continue
        result = evaluate_design(grammar, task, design)
        results[number] = result
        attrs = {ATTR_DESIGN: design.to_json(), ATTR_RESULT: result.to_json()}
        if result.ok:
            trial = optuna.trial.create_trial(values=[result.e_x, result.e_tau], user_attrs=attrs)
        else:
            trial = optuna.trial.create_trial(state=optuna.trial.TrialState.FAIL, user_attrs=attrs)
        study.add_trial(trial)
    assert results[1].violation > 0.0 and not results[1].targets
    assert not results[3].ok and results[3].reason
    assert all(results[k].feasible and results[k].targets for k in (0, 2, 5))
    run = tmp_path_factory.mktemp("run")
    path = R.record_run(run, task, grammar, study)
    return {"task": task, "grammar": grammar, "study": study, "designs": designs, "results": results,
            "run": run, "path": path, "rows": read_rows(path)}


def read_rows(path: Path) -> dict[str, dict[int | None, list[dict[str, Any]]]]:
    """entity -> trial (None for static) -> its rows, each {component: value} as Python lists."""
    store = RrdReader(path).stream().collect()
    out: dict[str, dict[int | None, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for chunk in store.stream().to_chunks():
        table = chunk.to_record_batch().to_pydict()
        names = [n for n in table if n != "rerun.controls.RowId" and n != R.TIMELINE]
        for i in range(chunk.num_rows):
            time = None if chunk.is_static else table[R.TIMELINE][i]
            out[chunk.entity_path.lstrip("/")][time].append({n: table[n][i] for n in names if table[n][i] is not None})
    return out


def one(rows: dict, entity: str, trial: int) -> dict[str, Any]:
    found = rows[entity].get(trial, [])
    assert len(found) == 1, f"{entity} at trial {trial}: {len(found)} rows"
    return found[0]


def box_count(setup: dict, number: int) -> int:
    """One box per catalog box of each part instance (bare joints and the payload have none)."""
    chain = build(setup["grammar"], setup["designs"][number]).chain().with_payload(setup["task"].payload)
    return sum(len(b.boxes) for b in chain.bodies)


def test_file_replaced_atomically(setup: dict) -> None:
    assert setup["path"] == setup["run"] / R.RECORDING_NAME
    assert [p.name for p in setup["run"].iterdir()] == [R.RECORDING_NAME]


def test_one_instruction_document_per_trial(setup: dict) -> None:
    rows, task = setup["rows"], setup["task"]
    docs = rows[R.INSTRUCTIONS]
    assert sorted(docs) == list(range(len(setup["designs"])))
    for number in range(len(setup["designs"])):
        doc = one(rows, R.INSTRUCTIONS, number)
        assert doc["TextDocument:media_type"] == ["text/markdown"]
        text = doc["TextDocument:text"][0]
        assert f"Trial {number}" in text
        assembled = number in (0, 1, 2, 5)  # the trials whose design derives
        assert (f"# {task.name}: trial {number}" in text) == assembled, text[:200]
    assert "overlap" in one(rows, R.INSTRUCTIONS, 1)["TextDocument:text"][0]
    assert "failed" in one(rows, R.INSTRUCTIONS, 3)["TextDocument:text"][0]
    assert "No design recorded" in one(rows, R.INSTRUCTIONS, 4)["TextDocument:text"][0]


def test_boxes_per_pose_are_the_parts(setup: dict) -> None:
    rows, task = setup["rows"], setup["task"]
    for number in (0, 2, 5):
        result = setup["results"][number]
        chain = build(setup["grammar"], setup["designs"][number]).chain().with_payload(task.payload)
        for k, target in enumerate(result.targets, start=1):
            boxes = one(rows, R.POSE.format(k=k), number)
            assert len(boxes["Boxes3D:centers"]) == box_count(setup, number)
            # The centres are the chain's box poses at that target's joint angles.
            q = np.array(target.q)
            expected = [(T @ T_box)[:3, 3] for T, b in zip(chain.body_poses(q), chain.bodies) for _, T_box in b.boxes]
            assert np.allclose(boxes["Boxes3D:centers"], expected, atol=1e-5)
        assert number not in rows[R.POSE_ZERO]
        errors = one(rows, R.ERRORS, number)
        assert len(errors["LineStrips3D:strips"]) == len(task.targets)
        assert np.allclose([s[0] for s in errors["LineStrips3D:strips"]], [t.position for t in task.targets], atol=1e-6)
        assert np.allclose([s[1] for s in errors["LineStrips3D:strips"]], [t.reached for t in result.targets], atol=1e-6)


def test_overlapping_parts_in_red_at_zero_posture(setup: dict) -> None:
    rows, result = setup["rows"], setup["results"][1]
    boxes = one(rows, R.POSE_ZERO, 1)
    assert len(boxes["Boxes3D:centers"]) == box_count(setup, 1)
    assert not any(1 in rows[R.POSE.format(k=k)] for k in range(1, 4))
    chain = build(setup["grammar"], setup["designs"][1]).chain()
    overlapping = {name for a, b, _ in result.overlaps for name in (a, b)}
    red = sum(len(b.boxes) for b in chain.bodies if b.name in overlapping)
    assert 0 < red == sum(1 for c in boxes["Boxes3D:colors"] if c == RED)


def test_clear_first_so_fewer_parts_leave_nothing(setup: dict) -> None:
    rows = setup["rows"]
    for number in range(len(setup["designs"])):
        assert one(rows, R.CANDIDATE, number)["Clear:is_recursive"] == [True]
    # Trial 2 (2 joints, feasible) follows trial 1 (4 joints, overlapping): under the cleared
    # root, trial 2 has rows of its own for everything it shows, and pose_zero has none.
    assert box_count(setup, 2) < box_count(setup, 1)
    under = {e for e in rows if e.startswith(R.CANDIDATE + "/") and 2 in rows[e]}
    assert R.POSE_ZERO not in under and R.POSE.format(k=1) in under
    # Nothing at all for the trials that have no assembly, besides the base point.
    assert {e for e in rows if e.startswith(R.CANDIDATE + "/") and 3 in rows[e]} == {R.BASE}
    assert not {e for e in rows if e.startswith(R.CANDIDATE + "/") and 4 in rows[e]}


def test_one_front_point_per_feasible_trial(setup: dict) -> None:
    rows, results = setup["rows"], setup["results"]
    feasible = sorted(n for n, r in results.items() if r.feasible)
    assert sorted(rows[R.FRONT_CANDIDATES]) == feasible == [0, 2, 5]
    worst = np.array([max(results[n].e_x for n in feasible), max(results[n].e_tau for n in feasible)]) * 1.1
    worst[worst == 0.0] = 1.0
    for n in feasible:
        (xy,) = one(rows, R.FRONT_CANDIDATES, n)["Points2D:positions"]
        assert np.allclose(xy, [results[n].e_x / worst[0], -results[n].e_tau / worst[1]], atol=1e-6)
    # The front is re-logged at every trial with the current non-dominated set.
    assert sorted(rows[R.FRONT_PARETO]) == list(range(len(setup["designs"])))
    last = one(rows, R.FRONT_PARETO, 5)["Points2D:labels"]
    from configurator.results._pareto import non_dominated

    expected = [feasible[i] for i in non_dominated([(results[n].e_x, results[n].e_tau) for n in feasible])]
    assert sorted(last) == sorted(f"trial {n}" for n in expected)
    assert sorted(t for t in rows[R.HISTORY_HYPERVOLUME] if t is not None) == list(range(len(setup["designs"])))
    assert sorted(t for t in rows[R.HISTORY_E_X] if t is not None) == feasible


def test_static_scene_and_blueprint(setup: dict) -> None:
    rows = setup["rows"]
    targets = one(rows, R.TARGETS, None)["Points3D:positions"]
    assert np.allclose(targets, [t.position for t in setup["task"].targets], atol=1e-6)
    region = one(rows, R.BASE_REGION, None)
    assert np.allclose(region["Boxes3D:half_sizes"], [[0.15, 0.2, 0.0]], atol=1e-6)
    assert RrdReader(setup["path"]).blueprints(), "the default blueprint is in the file"
    assert not any("log_time" in str(c.timeline_names) for c in RrdReader(setup["path"]).stream().to_chunks())


def test_same_study_same_recording_and_resume_appends(setup: dict, tmp_path: Path) -> None:
    again = R.record_run(tmp_path, setup["task"], setup["grammar"], setup["study"])
    assert _content(read_rows(again)) == _content(setup["rows"])
    # A resumed study: the new recording holds the old trials and the new one.
    study = setup["study"]
    resumed = optuna.create_study(directions=["minimize", "minimize"])
    for t in study.get_trials():
        resumed.add_trial(t)
    design = Design(setup["grammar"].random(np.random.default_rng(3), 2), (-0.2, 0.0, 0.0))
    result = evaluate_design(setup["grammar"], setup["task"], design)
    resumed.add_trial(optuna.trial.create_trial(
        values=[result.e_x, result.e_tau] if result.ok else None,
        state=optuna.trial.TrialState.COMPLETE if result.ok else optuna.trial.TrialState.FAIL,
        user_attrs={ATTR_DESIGN: design.to_json(), ATTR_RESULT: result.to_json()}))
    rows = read_rows(R.record_run(tmp_path, setup["task"], setup["grammar"], resumed))
    assert sorted(rows[R.INSTRUCTIONS]) == list(range(len(setup["designs"]) + 1))


def _content(rows: dict) -> dict:
    return {e: {t: sorted(map(repr, r)) for t, r in by_time.items()} for e, by_time in rows.items()}


def test_quaternions_match_rotations() -> None:
    rng = np.random.default_rng(0)
    A = rng.normal(size=(200, 3, 3))
    R_, _ = np.linalg.qr(A)
    R_ *= np.sign(np.linalg.det(R_))[:, None, None]
    quarter = np.array([[[0, -1, 0], [1, 0, 0], [0, 0, 1]], [[1, 0, 0], [0, -1, 0], [0, 0, -1]], np.eye(3)], dtype=float)
    rotations = np.concatenate([R_, quarter])
    x, y, z, w = R.quaternions_xyzw(rotations).T
    back = np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], 1)
    assert np.allclose(back, rotations, atol=1e-12)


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
    command = viewer_command(recording_path(tmp_path), web=True, port=9123)
    assert Path(command[0]).name == "rerun" and command[-1] == str(tmp_path / R.RECORDING_NAME)
    assert command[1:-1] == ["--serve-web", "--web-viewer-port", "9123", "--bind", "127.0.0.1"]
    assert viewer_command(tmp_path / R.RECORDING_NAME)[1:] == ["--bind", "127.0.0.1", str(tmp_path / R.RECORDING_NAME)]
    assert "CI" in viewer_env() or "FORCE_RERUN_ANALYTICS" in viewer_env()


def test_spawn_streams_every_trial_live(tmp_path: Path) -> None:
    """--spawn's callback streams each finished trial; a headless Rerun server saves what it gets."""
    import os
    import signal
    import socket
    import subprocess
    import time

    from configurator.recording._recording import LiveRecording
    import configurator as cf
    from configurator.recording._view import rerun_executable, viewer_env
    from configurator.task._task import load_task, with_overrides
    from grammar import Grammar, load_catalog

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    saved = tmp_path / "live.rrd"
    server = subprocess.Popen(
        [rerun_executable(), "--port", str(port), "--bind", "127.0.0.1", "--save", str(saved)],
        env=viewer_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 20
        while socket.socket().connect_ex(("127.0.0.1", port)) != 0:
            assert time.monotonic() < deadline, "the Rerun server did not start"
            time.sleep(0.1)
        root = Path(__file__).resolve().parents[2]
        task = with_overrides(load_task(root / "examples" / "lighting.toml"), trials=12)
        live = LiveRecording(f"rerun+http://127.0.0.1:{port}/proxy", task, Grammar(load_catalog(task.catalog_path)))
        (tmp_path / "run").mkdir()
        cf.solve(task, out=tmp_path / "run", on_trial=live, write=False)
        live.close()
        time.sleep(1.0)
    finally:
        os.killpg(server.pid, signal.SIGINT)  # the rerun wrapper and the viewer binary: the whole group
        server.wait(timeout=20)
    rows = read_rows(saved)
    assert sorted(t for t in rows["instructions"] if t is not None) == list(range(12))


def test_view_without_a_display_is_one_line(setup: dict, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from configurator.cli._cli import main

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", str(setup["run"])]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no display" in err and "--web" in err
