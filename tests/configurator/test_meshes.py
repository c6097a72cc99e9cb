"""Visual meshes in the MJCF and the recording: the MJCF compiles with them and still matches the
URDF in pinocchio (meshes are visual only: masses and inertias as without them), its mesh geoms
sit where the URDF's visuals do; the recording holds each catalog mesh once per posture and
poses its instances where pinocchio puts their links."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest
import trimesh

from configurator.evaluation._candidate import build
from configurator.export._check import cross_check
from configurator.export._mjcf import COLLISION_GROUP, VISUAL_GROUP, build_spec
from configurator.recording import _layout as L
from configurator.recording._scene import mesh_key
from configurator.task._task import task_from_dict
from grammar import CATALOG_DIR, Grammar, catalog_from_dict, derive, urdf_string
from rrdkit import one
from testkit import grammar_of


def _plain_grammar() -> Grammar:
    data = tomllib.loads((CATALOG_DIR / "actuator_module.toml").read_text())
    for key in ("modules", "attachments", "base_mounts"):
        for entry in data[key]:
            entry.pop("mesh")
    return Grammar(catalog_from_dict(copy.deepcopy(data), default_name="actuator_module"))


def _task():
    return task_from_dict({"name": "m", "catalog": "actuator_module", "base": {"x": [0, 0], "y": [0, 0], "z": [0, 0]},
                           "search": {"joints": [3], "trials": 1}, "payload": {"mass": 0.3},
                           "targets": [{"position": [0.2, 0.0, 0.3]}]})


def _world_vertices(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> np.ndarray:
    mesh = model.geom_dataid[geom]
    start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
    local = model.mesh_vert[start:start + count]
    return local @ data.geom_xmat[geom].reshape(3, 3).T + data.geom_xpos[geom]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_mjcf_meshes_are_visual_only_and_placed_as_the_urdf(tmp_path: Path, seed: int) -> None:
    meshed, plain, task = grammar_of("actuator_module"), _plain_grammar(), _task()
    d = meshed.random(np.random.default_rng(seed), 3)
    a = derive(meshed, d, (0.05, -0.1, 0.0))
    spec = build_spec(a, task)
    model = spec.compile()
    reference = build_spec(derive(plain, d, (0.05, -0.1, 0.0)), task).compile()
    # Visual only: every body's mass, centre of mass and principal inertia exactly as without meshes.
    assert model.nbody == reference.nbody
    for field in ("body_mass", "body_ipos", "body_inertia", "body_iquat"):
        assert np.array_equal(getattr(model, field), getattr(reference, field)), field
    assert reference.nmesh == 0 and model.nmesh == len({(a.graph.nodes[n]["kind"], a.graph.nodes[n]["part"].id)
                                                         for n in a.graph})
    data = mujoco.MjData(model)
    q = np.random.default_rng(seed).uniform(-1.0, 1.0, 3)
    data.qpos[:] = q
    mujoco.mj_forward(model, data)
    chain = a.chain()
    for body, T_world_body in zip(chain.bodies, chain.body_poses(q)):
        b = model.body(body.name).id
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == b]
        (mesh,) = [g for g in geoms if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
        boxes = [g for g in geoms if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
        assert model.geom_contype[mesh] == model.geom_conaffinity[mesh] == 0 and model.geom_group[mesh] == VISUAL_GROUP
        assert len(boxes) == len(body.boxes) and all(model.geom_group[g] == COLLISION_GROUP for g in boxes)
        assert all(model.geom_contype[g] == 1 for g in boxes)
        # Where MuJoCo draws the mesh: the file's vertices (trimesh), scaled to m, on the body.
        part = a.graph.nodes[body.name]["part"]
        file = trimesh.load(part.mesh.file, process=False)
        expected = (0.001 * file.vertices) @ T_world_body[:3, :3].T + T_world_body[:3, 3]
        got = _world_vertices(model, data, mesh)
        assert np.allclose(np.unique(got.round(6), axis=0), np.unique(expected.round(6), axis=0), atol=2e-6)
    # The written file stands alone (the vertices inline) and matches the URDF in pinocchio.
    (tmp_path / "d.xml").write_text(spec.to_xml())
    (tmp_path / "d.urdf").write_text(urdf_string(a, task.payload))
    assert mujoco.MjModel.from_xml_path(str(tmp_path / "d.xml")).nmesh == model.nmesh
    check = cross_check(tmp_path / "d.xml", tmp_path / "d.urdf")
    assert not check.problems and check.deviation


def test_recording_holds_the_meshes_posed_as_pinocchio_places_the_links(setup: dict) -> None:
    rows, task, grammar = setup["rows"], setup["task"], setup["grammar"]
    catalog = grammar.catalog
    parts = [("module", p) for p in catalog.modules] + [("attachment", p) for p in catalog.attachments] + \
            [("base_mount", p) for p in catalog.base_mounts]
    for k in range(1, len(task.targets) + 1):
        for kind, part in parts:
            static = one(rows, f"{L.MESHES.format(k=k)}/{mesh_key(kind, part.id)}", None)
            file = trimesh.load(part.mesh.file, process=False)
            positions = np.array(static["Mesh3D:vertex_positions"])
            assert np.allclose(np.unique(positions.round(6), axis=0), np.unique((0.001 * file.vertices).round(6), axis=0),
                               atol=2e-6)
            assert len(static["Mesh3D:triangle_indices"]) == len(file.faces)
    for number in (0, 2, 5):
        a = build(grammar, setup["designs"][number])
        model = pin.buildModelFromXML(urdf_string(a, task.payload))
        data = model.createData()
        for k, target in enumerate(setup["results"][number].targets, start=1):
            pin.framesForwardKinematics(model, data, np.array(target.q))
            for kind, part in parts:
                names = [n for n in a.graph if a.graph.nodes[n]["kind"] == kind and a.graph.nodes[n]["part"].id == part.id]
                poses = one(rows, f"{L.MESHES.format(k=k)}/{mesh_key(kind, part.id)}", number)
                scales = np.array(poses["InstancePoses3D:scales"])
                if not names:  # unused: one instance scaled to nothing
                    assert len(scales) == 1 and scales.max() < 1e-5
                    continue
                assert np.allclose(scales, 1.0) and len(scales) == len(names)
                expected = [data.oMf[model.getFrameId(n)] for n in names]
                got_t = np.array(poses["InstancePoses3D:translations"])
                got_q = np.array(poses["InstancePoses3D:quaternions"])  # x, y, z, w
                for M, t, quat in zip(expected, got_t, got_q):
                    assert np.allclose(t, M.translation, atol=1e-6)
                    R = pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).toRotationMatrix()
                    assert np.allclose(R, M.rotation, atol=1e-6)
