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

from configurator.recording import _layout as L
from configurator.recording import _recording as R
from configurator.evaluation._candidate import build, evaluate_design
from configurator.cli._cli import main
from configurator.evaluation._design import Design
from configurator._errors import ConfiguratorError
from configurator.search._search import ATTR_DESIGN, ATTR_RESULT
from configurator.task._task import load_task
from configurator.recording._view import recording_path, viewer_command, viewer_env, web_url, web_viewer_command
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


def read_rows(path: Path, timeline: str = R.TIMELINE) -> dict[str, dict[int | None, list[dict[str, Any]]]]:
    """entity -> time on ``timeline`` (None for static) -> its rows, each {component: value} as
    Python lists; rows of chunks without that timeline are left out."""
    store = RrdReader(path).stream().collect()
    out: dict[str, dict[int | None, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for chunk in store.stream().to_chunks():
        if not chunk.is_static and timeline not in chunk.timeline_names:
            continue
        table = chunk.to_record_batch().to_pydict()
        names = [n for n in table if n != "rerun.controls.RowId" and n not in chunk.timeline_names]
        for i in range(chunk.num_rows):
            time = None if chunk.is_static else table[timeline][i]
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
    docs = rows[L.INSTRUCTIONS]
    assert sorted(docs) == list(range(len(setup["designs"])))
    for number in range(len(setup["designs"])):
        doc = one(rows, L.INSTRUCTIONS, number)
        assert doc["TextDocument:media_type"] == ["text/markdown"]
        text = doc["TextDocument:text"][0]
        assert f"Trial {number}" in text
        assembled = number in (0, 1, 2, 5)  # the trials whose design derives
        assert (f"# {task.name}: trial {number}" in text) == assembled, text[:200]
    assert "overlap" in one(rows, L.INSTRUCTIONS, 1)["TextDocument:text"][0]
    assert "failed" in one(rows, L.INSTRUCTIONS, 3)["TextDocument:text"][0]
    assert "No design recorded" in one(rows, L.INSTRUCTIONS, 4)["TextDocument:text"][0]


def test_boxes_per_pose_are_the_parts(setup: dict) -> None:
    rows, task = setup["rows"], setup["task"]
    for number in (0, 2, 5):
        result = setup["results"][number]
        chain = build(setup["grammar"], setup["designs"][number]).chain().with_payload(task.payload)
        for k, target in enumerate(result.targets, start=1):
            boxes = one(rows, L.PARTS.format(k=k), number)
            assert len(boxes["Boxes3D:centers"]) == box_count(setup, number)
            # The centres are the chain's box poses at that target's joint angles.
            q = np.array(target.q)
            expected = [(T @ T_box)[:3, 3] for T, b in zip(chain.body_poses(q), chain.bodies) for _, T_box in b.boxes]
            assert np.allclose(boxes["Boxes3D:centers"], expected, atol=1e-5)
            assert boxes["Boxes3D:show_labels"] == [False]  # names on hover, not on screen
            # One posture per entity: the error line from target k to the point reached, and that point.
            (strip,) = one(rows, L.ERROR.format(k=k), number)["LineStrips3D:strips"]
            assert np.allclose(strip, [task.targets[k - 1].position, target.reached], atol=1e-6)
            (reached,) = one(rows, L.REACHED.format(k=k), number)["Points3D:positions"]
            assert np.allclose(reached, target.reached, atol=1e-6)
            (goal,) = one(rows, L.GOAL.format(k=k), number)["Points3D:positions"]
            assert np.allclose(goal, task.targets[k - 1].position, atol=1e-6)
        assert number not in rows[L.ZERO_PARTS]
        assert L.PARTS.format(k=len(task.targets) + 1) not in rows


def test_overlapping_parts_in_red_at_zero_posture(setup: dict) -> None:
    rows, result = setup["rows"], setup["results"][1]
    boxes = one(rows, L.ZERO_PARTS, 1)
    assert len(boxes["Boxes3D:centers"]) == box_count(setup, 1)
    assert not any(1 in rows[L.PARTS.format(k=k)] for k in range(1, 4))
    chain = build(setup["grammar"], setup["designs"][1]).chain()
    overlapping = {name for a, b, _ in result.overlaps for name in (a, b)}
    red = sum(len(b.boxes) for b in chain.bodies if b.name in overlapping)
    assert 0 < red == sum(1 for c in boxes["Boxes3D:colors"] if c == RED)


def test_clear_first_so_fewer_parts_leave_nothing(setup: dict) -> None:
    rows = setup["rows"]
    for number in range(len(setup["designs"])):
        assert one(rows, L.CANDIDATE, number)["Clear:is_recursive"] == [True]
    # Trial 2 (2 joints, feasible) follows trial 1 (4 joints, overlapping): under the cleared
    # root, trial 2 has rows of its own for everything it shows, and pose_zero has none.
    assert box_count(setup, 2) < box_count(setup, 1)
    under = {e for e in rows if e.startswith(L.CANDIDATE + "/") and 2 in rows[e]}
    assert L.ZERO_PARTS not in under and L.PARTS.format(k=1) in under
    # Nothing at all for the trials that have no assembly, besides the base point.
    assert {e for e in rows if e.startswith(L.CANDIDATE + "/") and 3 in rows[e]} == {L.BASE}
    assert not {e for e in rows if e.startswith(L.CANDIDATE + "/") and 4 in rows[e]}


def brute_front(points: dict[int, tuple[float, float]]) -> list[int]:
    """Trials no other point dominates, by comparing every pair; in (E_x, E_tau, trial) order."""
    def dominated(a: tuple[float, float]) -> bool:
        return any(b[0] <= a[0] and b[1] <= a[1] and b != a for b in points.values())
    return sorted((n for n, p in points.items() if not dominated(p)), key=lambda n: (*points[n], n))


def test_one_front_point_per_feasible_trial(setup: dict) -> None:
    rows, results = setup["rows"], setup["results"]
    feasible = sorted(n for n, r in results.items() if r.feasible)
    assert sorted(rows[L.FRONT_CANDIDATES]) == feasible == [0, 2, 5]
    points = {n: (results[n].e_x, results[n].e_tau) for n in feasible}
    front = brute_front(points)
    # The plot's unit square is the final front's extent: its corners at (0, 0) and (1, -1).
    lo = np.min([points[n] for n in front], axis=0)
    span = np.ptp([points[n] for n in front], axis=0)
    span = np.where(span > 0, span, np.maximum(0.1 * np.abs(lo), 1e-3))
    for n in feasible:
        (xy,) = one(rows, L.FRONT_CANDIDATES, n)["Points2D:positions"]
        assert np.allclose(xy, [(points[n][0] - lo[0]) / span[0], -(points[n][1] - lo[1]) / span[1]], atol=1e-6)
    # The front is re-logged at every trial with the current non-dominated set.
    assert sorted(rows[L.FRONT_PARETO]) == list(range(len(setup["designs"])))
    last = one(rows, L.FRONT_PARETO, 5)["Points2D:labels"]
    assert last == [f"trial {n}" for n in front]
    assert sorted(t for t in rows[L.HISTORY_HYPERVOLUME] if t is not None) == list(range(len(setup["designs"])))
    assert sorted(t for t in rows[L.HISTORY_E_X] if t is not None) == feasible
    # The hypervolume after the last trial, as a fraction of the reference box (1.1 x the worst
    # feasible point): the union of the front's boxes, summed over the strips between their E_x.
    ref = np.array([max(p[0] for p in points.values()), max(p[1] for p in points.values())]) * 1.1
    xs = sorted({points[n][0] for n in front} | {ref[0]})
    area = sum((b - a) * (ref[1] - min(points[n][1] for n in front if points[n][0] <= a)) for a, b in zip(xs, xs[1:]))
    (value,) = one(rows, L.HISTORY_HYPERVOLUME, 5)["Scalars:scalars"]
    assert value == pytest.approx(area / (ref[0] * ref[1]), rel=1e-9)


def test_static_scene_and_blueprint(setup: dict) -> None:
    rows = setup["rows"]
    targets = one(rows, L.TARGETS, None)["Points3D:positions"]
    assert np.allclose(targets, [t.position for t in setup["task"].targets], atol=1e-6)
    region = one(rows, L.BASE_REGION, None)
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
    assert sorted(rows[L.INSTRUCTIONS]) == list(range(len(setup["designs"]) + 1))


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
    command = web_viewer_command(9123, 9124)
    assert Path(command[0]).name == "rerun"
    assert command[1:] == ["--serve-web", "--web-viewer-port", "9123", "--port", "9124", "--bind", "127.0.0.1"]
    assert viewer_command(tmp_path / R.RECORDING_NAME)[1:] == ["--bind", "127.0.0.1", str(tmp_path / R.RECORDING_NAME)]
    url = web_url(9123, "http://127.0.0.1:5/candidates.rrd")
    assert url == "http://127.0.0.1:9123/?url=http%3A%2F%2F127.0.0.1%3A5%2Fcandidates.rrd"
    assert "CI" in viewer_env() or "FORCE_RERUN_ANALYTICS" in viewer_env()


def test_spawn_streams_every_trial_live(tmp_path: Path) -> None:
    """--spawn's callback streams each finished trial; a headless Rerun server saves what it gets."""
    import os
    import signal
    import socket
    import subprocess
    import time

    import configurator as cf
    from configurator.recording._live import LiveRecording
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


def blueprint_rows(path: Path, entity: str) -> list[tuple[bool, dict[str, Any]]]:
    reader = RrdReader(path)
    (store,) = reader.blueprints()
    out = []
    for chunk in reader.stream(store=store).to_chunks():
        if chunk.entity_path == entity:
            batch = chunk.to_record_batch()
            names = [n for n in batch.schema.names if not n.startswith("rerun.controls") and n not in chunk.timeline_names]
            out.append((chunk.is_static, {n: batch.column(n).to_pylist()[-1] for n in names}))
    return out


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
