"""The run recording: written from a real study of real evaluations, read back from the .rrd.

The study (``conftest.setup``) is an in-memory Optuna study whose trials carry what the search stores (the design and
``evaluate_design``'s result): feasible designs of 2 and 3 joints, an overlapping 4-joint design,
a design that does not derive (a failed trial) and a failed trial without attributes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import optuna
import pytest
from rerun.chunk import RrdReader

from configurator.evaluation._candidate import build, evaluate_design
from configurator.evaluation._design import Design
from configurator.recording import _layout as L
from configurator.recording import _recording as R
from configurator.recording._scene import quaternions_xyzw
from configurator.search._search import ATTR_DESIGN, ATTR_RESULT
from rrdkit import brute_front, one, read_rows

RED = int(R._OVERLAP_PACKED)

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
        assembly = build(setup["grammar"], setup["designs"][number])
        chain = assembly.chain().with_payload(task.payload)
        meshed = {n for n in assembly.graph if assembly.graph.nodes[n]["part"].mesh is not None}
        for k, target in enumerate(result.targets, start=1):
            boxes = one(rows, L.PARTS.format(k=k), number)
            # The centres are the chain's box poses at that target's joint angles; a part drawn
            # as a mesh (tests/configurator/test_meshes.py) shows its boxes only when it collides.
            q = np.array(target.q)
            red = {name for a, b, _ in target.collisions for name in (a, b)}
            expected = [(T @ T_box)[:3, 3] for T, b in zip(chain.body_poses(q), chain.bodies) for _, T_box in b.boxes
                        if b.name not in meshed or b.name in red]
            assert len(boxes["Boxes3D:centers"]) == len(expected) <= box_count(setup, number)
            assert np.allclose(np.reshape(boxes["Boxes3D:centers"], (-1, 3)), np.reshape(expected, (-1, 3)), atol=1e-5)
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
    # Nothing at all for the trials that have no assembly, besides the base point; the catalog's
    # meshes (outside the cleared root) get one instance scaled to nothing (no poses would draw
    # each once at the origin).
    assert {e for e in rows if e.startswith(L.CANDIDATE + "/") and 3 in rows[e]} == {L.BASE}
    assert not {e for e in rows if e.startswith(L.CANDIDATE + "/") and 4 in rows[e]}
    meshes = {e for e in rows if e.startswith("world/meshes/")}
    assert len(meshes) == len(setup["task"].targets) * 10  # the actuator-module catalog's 10 meshes
    for e in meshes:
        assert one(rows, e, 3)["InstancePoses3D:scales"] == one(rows, e, 4)["InstancePoses3D:scales"]
        (scale,) = one(rows, e, 3)["InstancePoses3D:scales"]
        assert max(scale) < 1e-5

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
    x, y, z, w = quaternions_xyzw(rotations).T
    back = np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], 1)
    assert np.allclose(back, rotations, atol=1e-12)

def test_spawn_streams_every_trial_live(tmp_path: Path, processes) -> None:
    """--spawn's callback streams each finished trial; a headless Rerun server saves what it gets."""
    import os
    import signal
    import subprocess
    import warnings

    import configurator as cf
    from configurator.recording._live import LiveRecording
    from configurator.recording._view import rerun_executable, viewer_env
    from configurator.task._task import load_task, with_overrides
    from grammar import Grammar, load_catalog
    from prockit import free_port, listening, wait_for

    port = free_port()
    saved = tmp_path / "live.rrd"
    server = processes.start([rerun_executable(), "--port", str(port), "--bind", "127.0.0.1", "--save", str(saved)],
                             env=viewer_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wait_for(lambda: listening(port), "the Rerun server listens", server)
    root = Path(__file__).resolve().parents[2]
    task = with_overrides(load_task(root / "examples" / "lighting.toml"), trials=12)
    live = LiveRecording(f"rerun+http://127.0.0.1:{port}/proxy", task, Grammar(load_catalog(task.catalog_path)))
    (tmp_path / "run").mkdir()
    cf.solve(task, out=tmp_path / "run", on_trial=live, write=False)
    live.close()

    def trials_saved() -> list[int]:
        try:
            with warnings.catch_warnings():  # no footer yet: the server writes it at the end
                warnings.simplefilter("ignore")
                rows = read_rows(saved)
        except Exception:  # not written yet, or cut mid-chunk while the server writes
            return []
        return sorted(t for t in rows["instructions"] if t is not None)

    # The server writes what it receives as it comes: wait until every trial is in the file.
    wait_for(lambda: len(trials_saved()) >= 12, "12 trials saved", server)
    os.killpg(server.pid, signal.SIGINT)  # the rerun wrapper and the viewer binary: the whole group
    wait_for(lambda: server.poll() is not None, "the Rerun server gone after Ctrl-C")
    rows = read_rows(saved)
    assert sorted(t for t in rows["instructions"] if t is not None) == list(range(12))
