"""`configurator verify`: passes on a run as written, fails on every kind of doctored run.

The run is the shelf task (a surface at the base and an obstacle), so the world verify takes from
the task copy has every kind of thing in it."""

from __future__ import annotations

import csv
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from configurator.cli._cli import main
from configurator.evaluation._candidate import build, posture_check
from configurator.evaluation._design import Design
from configurator.task._task import load_task
from grammar import Environment, Grammar, load_catalog

ROOT = Path(__file__).resolve().parents[2]
TASK = ROOT / "examples" / "shelf.toml"


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("verify") / "run"
    assert main(["solve", str(TASK), "--trials", "25", "--out", str(out), "--no-recording", "--quiet"]) == 0
    assert json.loads((out / "pareto.json").read_text())["designs"]
    return out


@pytest.fixture
def copy(run: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(run, tmp_path / "run"))


def _verify(run_dir: Path, capsys: pytest.CaptureFixture) -> tuple[int, str]:
    code = main(["verify", str(run_dir)])
    return code, capsys.readouterr().out


def _edit(run_dir: Path, change, name: str = "pareto.json", whole: bool = False) -> None:
    """Apply ``change`` to design 0 of pareto.json (or to the whole of the JSON file ``name``)."""
    path = run_dir / name
    document = json.loads(path.read_text())
    change(document if whole else document["designs"][0])
    path.write_text(json.dumps(document))


def test_verify_passes_on_a_run_as_written(run: Path, capsys: pytest.CaptureFixture) -> None:
    code, out = _verify(run, capsys)
    assert code == 0, out
    assert out.count("\n") == 1 and "all agree" in out
    # Every design and every trial whose IK ran carries a clearance [m]: room left, >= 0 here.
    front = json.loads((run / "pareto.json").read_text())
    assert all(d["clearance"] >= -1e-6 for d in front["designs"])
    assert front["environment"]["surface"] == "base" and front["joint_overlap"] == 0.0
    assert [o["name"] for o in front["environment"]["obstacles"]] == ["shelf_board"]
    with open(run / "trials.csv") as f:
        rows = list(csv.DictReader(f))
    assert all(float(r["clearance"]) >= -1e-6 for r in rows if r["feasible"] == "True")


def test_verify_fails_on_a_moved_target(copy: Path, capsys: pytest.CaptureFixture) -> None:
    _edit(copy, lambda d: d["targets"][0]["position"].__setitem__(0, d["targets"][0]["position"][0] + 0.01))
    code, out = _verify(copy, capsys)
    # The error is taken against the task's target, so only the position itself disagrees.
    assert code == 1 and re.search(r"trial \d+: target 0: position \[0.21, -0.12, 0.4\] in pareto.json", out), out
    assert "error" not in out, out


def test_verify_fails_on_a_changed_torque(copy: Path, capsys: pytest.CaptureFixture) -> None:
    _edit(copy, lambda d: d["targets"][1]["torque"].__setitem__("joint_1", d["targets"][1]["torque"]["joint_1"] + 1e-3))
    code, out = _verify(copy, capsys)
    assert code == 1 and "target 1: torque" in out, out


def test_verify_fails_on_a_posture_that_collides(copy: Path, capsys: pytest.CaptureFixture) -> None:
    # A posture that collides (found with the project's check), with reached, error, torque and
    # the sums made consistent with it: only the collision is left to find.
    # Of the front's designs, the first that some posture makes collide (not every design can).
    front = json.loads((copy / "pareto.json").read_text())
    task = load_task(TASK)
    grammar = Grammar(load_catalog(task.catalog_path))
    for d in front["designs"]:
        assembly = build(grammar, Design.from_json(d["design"]))
        chain = assembly.chain().with_payload(task.payload)
        check = posture_check(assembly, chain, task.environment)
        Q = np.random.default_rng(0).uniform(chain.lower, chain.upper, size=(400, chain.dof))
        q = Q[np.argmax(check.excess(Q) > 1e-3)]
        if check.excess(q[None])[0] > 1e-3:
            break
    else:
        pytest.fail("no design of the front collides at any of 400 random postures")
    model = pin.buildModelFromUrdf(str(copy / d["urdf"]))
    data = model.createData()
    t = d["targets"][0]
    names = list(t["q"])
    pin.framesForwardKinematics(model, data, q)
    reached = data.oMf[model.getFrameId("end_effector")].translation
    tau = pin.computeGeneralizedGravity(model, data, q)
    old_error, old_tau = t["error"], float(np.linalg.norm(list(t["torque"].values())))
    t.update(q=dict(zip(names, q.tolist())), reached=reached.tolist(), torque=dict(zip(names, tau.tolist())),
             error=float(np.linalg.norm(reached - np.array(t["position"]))))
    d["e_x"] += t["error"] - old_error
    d["e_tau"] += float(np.linalg.norm(tau)) - old_tau
    d["within_rating"] = d["within_rating"] and bool(np.all(np.abs(tau) <= model.effortLimit))
    (copy / "pareto.json").write_text(json.dumps(front))
    code, out = _verify(copy, capsys)
    assert code == 1 and "target 0:" in out and "collide" in out, out
    assert "reached" not in out and "torque" not in out and "e_x" not in out, out


def test_verify_fails_on_a_urdf_with_a_longer_link(copy: Path, capsys: pytest.CaptureFixture) -> None:
    d = json.loads((copy / "pareto.json").read_text())["designs"][0]
    urdf = copy / d["urdf"]
    text = urdf.read_text()
    # The joint that carries module 2 on attachment 1: 5 cm further out along its origin.
    pattern = r'(<joint name="attachment_1_to_module_2" type="fixed">.*?<origin rpy="[^"]*" xyz=")([^"]*)(")'
    match = re.search(pattern, text, re.S)
    assert match, "a 3-joint design has attachment_1_to_module_2"
    xyz = np.array([float(v) for v in match.group(2).split()]) + np.array([0.0, 0.0, 0.05])
    urdf.write_text(text[:match.start(2)] + " ".join(map(repr, xyz.tolist())) + text[match.end(2):])
    code, out = _verify(copy, capsys)
    assert code == 1 and "reached" in out, out


def test_verify_of_a_folder_without_a_run_is_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["verify", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pareto.json" in err


def test_verify_fails_on_a_raised_surface_with_a_consistent_clearance(copy: Path, capsys: pytest.CaptureFixture) -> None:
    # surface_z 10 mm higher and the clearance that surface gives (the project's own check, which
    # agrees with coal on the run as written): only the task's surface rule can tell.
    front = json.loads((copy / "pareto.json").read_text())
    d = front["designs"][0]
    task = load_task(TASK)
    assembly = build(Grammar(task.catalog), Design.from_json(d["design"]))
    chain = assembly.chain().with_payload(task.payload)
    raised = Environment(d["surface_z"] + 0.01, task.environment.obstacles)
    Q = np.array([[t["q"][f"joint_{i}"] for i in range(1, chain.dof + 1)] for t in d["targets"]])
    clearance = float(np.min(posture_check(assembly, chain, raised).clearance(Q)))
    assert clearance < d["clearance"] - 1e-3, "the raised surface is the nearest thing at some posture"
    d.update(surface_z=d["surface_z"] + 0.01, clearance=clearance)
    (copy / "pareto.json").write_text(json.dumps(front))
    code, out = _verify(copy, capsys)
    assert code == 1 and f"trial {d['trial']}: surface_z" in out and "the task's surface rule gives" in out, out
    assert out.count("\n") == 2, out  # that design's line and the summary


def test_verify_fails_on_a_moved_obstacle(copy: Path, capsys: pytest.CaptureFixture) -> None:
    _edit(copy, lambda f: f["environment"]["obstacles"][0]["position"].__setitem__(2, 0.26), whole=True)
    code, out = _verify(copy, capsys)
    assert code == 1 and "the run: obstacle 'shelf_board'" in out and "0.26" in out, out


def test_verify_fails_on_a_surface_rule_changed_in_pareto_json(copy: Path, capsys: pytest.CaptureFixture) -> None:
    _edit(copy, lambda f: f["environment"].update(surface=None), whole=True)
    code, out = _verify(copy, capsys)
    assert code == 1 and "the run: environment surface None in pareto.json, 'base' in task.json" in out, out


@pytest.mark.parametrize("change, line", [
    (lambda t: t["targets"][0]["position"].__setitem__(2, 0.41), "target 0: position [0.2, -0.12, 0.4] in pareto.json, "
                                                               "[0.2, -0.12, 0.41] m in task.json"),
    (lambda t: t["payload"].update(mass=0.4), "payload 0.3 kg in the URDF, 0.4 kg in task.json"),
    (lambda t: t["environment"]["obstacles"][0].update(position=[-0.46, 0.0, 0.3]), "the run: obstacle 'shelf_board'"),
    (lambda t: t["environment"].update(surface=False), "the run: environment surface 'base' in pareto.json, None in task.json"),
    (lambda t: t["base"].update(x=[-1.0, -0.9]), "outside task.json's [base] x = [-1, -0.9]"),
], ids=["target", "payload", "obstacle", "surface", "base box"])
def test_verify_fails_on_a_task_copy_that_differs(copy: Path, capsys: pytest.CaptureFixture, change, line: str) -> None:
    _edit(copy, change, name="task.json", whole=True)
    code, out = _verify(copy, capsys)
    assert code == 1 and line in out, out


def test_verify_fails_on_a_catalog_copy_with_another_rating(copy: Path, capsys: pytest.CaptureFixture) -> None:
    path = copy / "catalog.toml"
    text = path.read_text()
    assert text.count("rated_torque = 22.0") == 1
    path.write_text(text.replace("rated_torque = 22.0", "rated_torque = 11.0"))
    code, out = _verify(copy, capsys)
    assert code == 1 and "joint_1: limits" in out and "11 N m" in out, out


def test_verify_of_a_run_without_its_task_copy_is_exit_2(copy: Path, capsys: pytest.CaptureFixture) -> None:
    (copy / "task.json").unlink()
    assert main(["verify", str(copy)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "task.json" in err


@pytest.mark.parametrize("name, text", [("task.json", "{not json"), ("pareto.json", '{"designs": 3}')])
def test_verify_of_a_damaged_run_folder_is_one_line_and_exit_2(copy: Path, capsys: pytest.CaptureFixture, name: str,
                                                                text: str) -> None:
    (copy / name).write_text(text)
    assert main(["verify", str(copy)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and name in err, err


def test_verify_reports_a_pareto_json_of_the_wrong_shape_without_a_traceback(copy: Path, capsys) -> None:
    _edit(copy, lambda f: f.update(environment=[1, 2]), whole=True)
    _edit(copy, lambda d: d.update(design="broken"))
    code, out = _verify(copy, capsys)
    assert code == 1 and "the run: environment surface None in pareto.json" in out and "cannot be checked" in out, out
