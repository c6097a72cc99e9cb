"""The MJCF export: written by solve and by `configurator export`, read by a plain
`mujoco.MjModel.from_xml_path`, and every number against the URDF in pinocchio."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import mujoco
import networkx as nx
import numpy as np
import pinocchio as pin
import pytest

from configurator.cli._cli import main
from configurator.export._check import TOLERANCE, cross_check
from configurator.export._mjcf import build_spec, contact_rule
from configurator.task._task import task_from_dict
from testkit import assembly

ROOT = Path(__file__).resolve().parents[2]
TASK = ROOT / "examples" / "lighting.toml"


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("mjcf") / "run"
    assert main(["solve", str(TASK), "--trials", "40", "--sampler", "random", "--out", str(out), "--no-recording",
                 "--quiet"]) == 0
    assert json.loads((out / "pareto.json").read_text())["designs"]
    return out


def _close(a, b) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return bool(np.all(np.abs(a - b) <= TOLERANCE * np.maximum(1.0, np.maximum(np.abs(a), np.abs(b)))))


def _body_names(model: mujoco.MjModel) -> list[str]:
    return [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(model.nbody)]


def test_solve_writes_an_mjcf_that_matches_the_urdf_in_pinocchio(run: Path) -> None:
    front = json.loads((run / "pareto.json").read_text())
    rng = np.random.default_rng(3)
    for design in front["designs"]:
        model = mujoco.MjModel.from_xml_path(str(run / "designs" / f"trial-{design['trial']}.xml"))
        data = mujoco.MjData(model)
        urdf = pin.buildModelFromUrdf(str(run / design["urdf"]))
        pdata = urdf.createData()
        assert model.nq == urdf.nq == design["joints"] and model.nu == design["joints"]
        # Joint order, limits, rated torque as the actuator's force range, position actuators.
        names = [f"joint_{i}" for i in range(1, design["joints"] + 1)]
        assert [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)] == names
        assert np.array_equal(model.jnt_range[:, 0], urdf.lowerPositionLimit)
        assert np.array_equal(model.jnt_range[:, 1], urdf.upperPositionLimit)
        assert np.array_equal(model.actuator_forcerange[:, 1], urdf.effortLimit)
        assert np.array_equal(model.actuator_forcerange[:, 0], -urdf.effortLimit)
        assert np.all(model.actuator_biastype == mujoco.mjtBias.mjBIAS_AFFINE)
        assert np.allclose(model.actuator_biasprm[:, 1], -model.actuator_gainprm[:, 0])
        # Mass, with the payload (0.3 kg at the end effector) and the parts fixed to the world.
        assert _close(model.body_mass.sum(), sum(I.mass for I in urdf.inertias))
        payload = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "payload")
        assert model.body_mass[payload] == 0.3
        # Keyframes are the reported target postures; a site per target at its position.
        assert model.nkey == len(design["targets"])
        for k, target in enumerate(design["targets"]):
            assert np.array_equal(model.key_qpos[k], [target["q"][n] for n in names])
            site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"target_{k}")
            assert np.array_equal(model.site_pos[site], target["position"])
        # Forward kinematics of every body and of the end effector; gravity torque.
        postures = [rng.uniform(model.jnt_range[:, 0], model.jnt_range[:, 1]) for _ in range(10)]
        postures += [np.array([t["q"][n] for n in names]) for t in design["targets"]]
        for q in postures:
            data.qpos[:] = q
            data.qvel[:] = 0.0
            mujoco.mj_forward(model, data)
            pin.framesForwardKinematics(urdf, pdata, q)
            for b, name in enumerate(_body_names(model)):
                if name in ("world", "root", "surface"):
                    continue
                M = pdata.oMf[urdf.getFrameId(name)]
                assert _close(data.xpos[b], M.translation), name
                assert _close(data.xmat[b].reshape(3, 3), M.rotation), name
            ee = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "end_effector")
            assert _close(data.site_xpos[ee], pdata.oMf[urdf.getFrameId("end_effector")].translation)
            data.qacc[:] = 0.0  # static: qvel = qacc = 0, contacts and constraints off
            model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
            mujoco.mj_inverse(model, data)
            model.opt.disableflags &= ~(mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
            assert _close(data.qfrc_inverse, pin.computeGeneralizedGravity(urdf, pdata, q))
        # At a target posture the torque is the one pareto.json reports.
        assert _close(data.qfrc_inverse, [design["targets"][-1]["torque"][n] for n in names])


def test_pinocchio_reads_the_mjcf_as_the_robot_of_the_urdf(run: Path) -> None:
    """pinocchio's own MJCF reader against its URDF reader: the same masses, limits, efforts,
    body frames and gravity torques."""
    rng = np.random.default_rng(5)
    for design in json.loads((run / "pareto.json").read_text())["designs"]:
        from_mjcf = pin.buildModelFromMJCF(str(run / "designs" / f"trial-{design['trial']}.xml"))
        from_urdf = pin.buildModelFromUrdf(str(run / design["urdf"]))
        assert [n for n in from_mjcf.names] == [n for n in from_urdf.names]
        assert _close(sum(I.mass for I in from_mjcf.inertias), sum(I.mass for I in from_urdf.inertias))
        for field in ("lowerPositionLimit", "upperPositionLimit", "effortLimit"):
            assert np.array_equal(getattr(from_mjcf, field), getattr(from_urdf, field)), field
        bodies = [f.name for f in from_urdf.frames if f.type == pin.FrameType.BODY and f.name != "world"]
        dm, du = from_mjcf.createData(), from_urdf.createData()
        for _ in range(5):
            q = rng.uniform(from_urdf.lowerPositionLimit, from_urdf.upperPositionLimit)
            pin.framesForwardKinematics(from_mjcf, dm, q)
            pin.framesForwardKinematics(from_urdf, du, q)
            for name in bodies:
                assert _close(dm.oMf[from_mjcf.getFrameId(name, pin.FrameType.BODY)].homogeneous,
                              du.oMf[from_urdf.getFrameId(name, pin.FrameType.BODY)].homogeneous), name
            assert _close(pin.computeGeneralizedGravity(from_mjcf, dm, q), pin.computeGeneralizedGravity(from_urdf, du, q))


def test_the_file_holds_every_number_exactly(run: Path) -> None:
    """Read back from its text, the model is the one the spec compiles, to the last bit."""
    from configurator.export._export import _from_front, mjcf_text
    from configurator.evaluation._candidate import build
    from configurator.results._task_copy import read_task_copy
    from grammar import Grammar, load_catalog

    task, _ = read_task_copy(run)
    grammar = Grammar(load_catalog(task.catalog_path))
    design = json.loads((run / "pareto.json").read_text())["designs"][0]
    selected = _from_front(run, design)
    compiled = build_spec(build(grammar, selected.design), task, selected.postures).compile()
    read = mujoco.MjModel.from_xml_string(mjcf_text(grammar, task, selected))
    for field in ("body_pos", "body_quat", "body_mass", "body_ipos", "body_iquat", "body_inertia", "jnt_range",
                  "jnt_axis", "geom_size", "geom_pos", "actuator_gainprm", "actuator_biasprm", "key_qpos"):
        assert np.array_equal(getattr(compiled, field), getattr(read, field)), field


def test_cross_check_passes_and_catches_a_doctored_file(run: Path, tmp_path: Path) -> None:
    design = json.loads((run / "pareto.json").read_text())["designs"][0]
    xml = run / "designs" / f"trial-{design['trial']}.xml"
    check = cross_check(xml, run / design["urdf"])
    assert check.problems == []
    assert set(check.deviation) >= {"total mass [kg]", "body position [m]", "group inertia [kg m^2]",
                                    "gravity torque [N m]", "lower limit [rad]", "actuator force range [N m]"}
    assert max(check.deviation.values()) < 1e-13
    text = xml.read_text()
    for old, new, what in (('mass="0.3"', 'mass="0.3001"', "total mass"),
                           ('range="-1.5707963267948966 1.5707963267948966"', 'range="-1.5 1.5707963267948966"',
                            "lower limit"),
                           ('forcerange="-22 22"', 'forcerange="-20 20"', "actuator force range")):
        assert old in text, old
        doctored = tmp_path / f"{what}.xml"
        doctored.write_text(text.replace(old, new, 1))
        problems = cross_check(doctored, run / design["urdf"]).problems
        assert any(p.startswith(what) for p in problems), (what, problems)


def test_verify_runs_the_mjcf_cross_check(run: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    copy = Path(shutil.copytree(run, tmp_path / "run", symlinks=True))
    assert main(["verify", str(copy)]) == 0
    design = json.loads((copy / "pareto.json").read_text())["designs"][0]
    xml = copy / "designs" / f"trial-{design['trial']}.xml"
    xml.write_text(xml.read_text().replace('mass="0.3"', 'mass="0.35"', 1))
    capsys.readouterr()
    assert main(["verify", str(copy)]) == 1
    assert f"trial {design['trial']}: MJCF total mass" in capsys.readouterr().out


def test_export_writes_the_front_or_one_trial(run: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    copy = Path(shutil.copytree(run, tmp_path / "run", symlinks=True))
    front = json.loads((copy / "pareto.json").read_text())["designs"]
    before = {t: (copy / "designs" / f"trial-{t}.xml").read_text() for t in (d["trial"] for d in front)}
    for t in before:
        (copy / "designs" / f"trial-{t}.xml").unlink()
    assert main(["export", str(copy), "--format", "mjcf"]) == 0
    assert {t: (copy / "designs" / f"trial-{t}.xml").read_text() for t in before} == before
    urdf = (copy / front[0]["urdf"]).read_text()
    (copy / front[0]["urdf"]).unlink()
    assert main(["export", str(copy), "--trial", str(front[0]["trial"]), "--format", "urdf"]) == 0
    assert (copy / front[0]["urdf"]).read_text() == urdf
    # A trial off the front that the IK evaluated comes from the study.
    import csv

    with open(copy / "trials.csv") as f:
        rows = [r for r in csv.DictReader(f) if r["feasible"] == "True" and int(r["number"]) not in before]
    assert rows
    assert main(["export", str(copy), "--trial", rows[0]["number"]]) == 0
    model = mujoco.MjModel.from_xml_path(str(copy / "designs" / f"trial-{rows[0]['number']}.xml"))
    assert model.nu == int(rows[0]["joints"])


@pytest.mark.parametrize("case", ["no run", "no trial", "no urdf"])
def test_bad_input_is_one_line_and_exit_2(run: Path, tmp_path: Path, capsys: pytest.CaptureFixture, case: str) -> None:
    copy = Path(shutil.copytree(run, tmp_path / "run", symlinks=True))
    front = json.loads((copy / "pareto.json").read_text())["designs"]
    args = ["export", str(copy)]
    if case == "no run":
        args = ["export", str(tmp_path / "nothing")]
    elif case == "no trial":
        args += ["--trial", "100000"]
    else:
        (copy / front[0]["urdf"]).unlink()
    written = sorted(p.name for p in (copy / "designs").iterdir())
    for command in ("export", "simulate"):
        capsys.readouterr()
        assert main([command, *args[1:]]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("configurator: "), err
        assert {"no run": "task.json", "no trial": "--trial 100000", "no urdf": front[0]["urdf"]}[case] in err
    assert sorted(p.name for p in (copy / "designs").iterdir()) == written
    assert not (copy / "simulation.json").exists()


def _joint_overlap_pairs(a) -> tuple[set, set]:
    """Brute force from the assembly graph: joined pairs, and pairs through a module whose joint
    turns one of them (the joint_overlap allowance)."""
    g = a.graph
    undirected = g.to_undirected()
    joined = {frozenset(e) for e in g.edges}
    at_joint = set()
    for m, child, kind in g.edges(data="kind"):
        if kind == "joint":
            for before in g.predecessors(m):
                at_joint.add(frozenset((before, child)))
    assert all(nx.shortest_path_length(undirected, *p) == 2 for p in at_joint)
    return joined, at_joint


@pytest.mark.parametrize("catalog,seed", [("general", 1), ("general", 2), ("actuator_module", 3)])
def test_contacts_exclude_what_the_rule_never_checks(catalog: str, seed: int) -> None:
    a = assembly(catalog, seed, 4, (0.0, 0.0, 0.5))
    task = task_from_dict({"name": "t", "catalog": catalog, "base": {"x": [0, 0], "y": [0, 0], "z": [0.5, 0.5]},
                           "search": {"joints": [4], "trials": 1}, "targets": [{"position": [0.3, 0.0, 0.8]}]})
    model = build_spec(a, task).compile()
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT
    names = _body_names(model)
    excluded = {frozenset((names[s >> 16], names[s & 0xFFFF])) for s in model.exclude_signature}
    joined, at_joint = _joint_overlap_pairs(a)
    chain = a.chain()
    joint_of = {b.name: b.joint for b in chain.bodies}
    across = {p for p in joined if len({joint_of[n] for n in p}) == 2}  # one rigid group: MuJoCo skips it anyway
    overlap = a.grammar.catalog.joint_overlap
    expected = across | ({p for p in at_joint if len({joint_of[n] for n in p}) == 2} if overlap > 0 else set())
    robot = excluded - {p for p in excluded if "surface" in p}
    assert robot == expected
    rule = contact_rule(a, chain, surface=True)
    assert {frozenset(p) for p in rule.joined} == across
