"""Visual meshes of catalog parts: the reader against trimesh, the URDF's visuals read by
yourdfpy, the collision and mass untouched, a catalog without meshes writing the same bytes as
before meshes existed (golden files written by the code before this change), and bad mesh
entries refused in one line."""

from __future__ import annotations

import copy
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yourdfpy

from grammar import CATALOG_DIR, Grammar, catalog_from_dict, derive, load_catalog, urdf_string, xacro_document
from grammar._mesh import MeshFileError, read_mesh
from testkit import assert_bad_catalog_refused, grammar_of

GOLDEN = Path(__file__).parent / "golden"
MESHES = sorted((CATALOG_DIR / "meshes").glob("*.stl"))


def tables(name: str) -> dict:
    return tomllib.loads((CATALOG_DIR / f"{name}.toml").read_text())


def without_meshes(data: dict) -> dict:
    out = copy.deepcopy(data)
    for key in ("modules", "attachments", "base_mounts"):
        for entry in out.get(key, []):
            entry.pop("mesh", None)
    return out


@pytest.mark.parametrize("path", MESHES, ids=lambda p: p.name)
def test_shipped_meshes_read_as_trimesh_reads_them(path: Path) -> None:
    vertices, triangles = read_mesh(path)
    other = trimesh.load(path, process=False)
    assert len(triangles) == len(other.faces)
    np.testing.assert_allclose(vertices[triangles], other.vertices[other.faces], atol=1e-5)
    assert path.stat().st_size < 50_000  # small files: shipped in the wheel
    # Closed shells with outward faces: a positive volume (each plate is one shell).
    assert other.volume > 0.0 and other.is_winding_consistent


def test_obj_and_ascii_stl(tmp_path: Path) -> None:
    box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    for suffix in ("obj", "stl"):
        path = tmp_path / f"box.{suffix}"
        box.export(path, file_type="stl_ascii" if suffix == "stl" else "obj")
        vertices, triangles = read_mesh(path)
        assert len(triangles) == 12
        back = trimesh.Trimesh(vertices, triangles)
        assert back.volume == pytest.approx(6.0, rel=1e-6)
    # Quads are split into two triangles, negative indices count from the end.
    path = tmp_path / "quad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf -4 -3 -2 -1\n")
    _, triangles = read_mesh(path)
    assert triangles.tolist() == [[0, 1, 2], [0, 2, 3]]


@pytest.mark.parametrize("content, why", [
    (b"\x00" * 84, "no triangles"),  # a binary STL of 0 triangles
    (b"", "neither a binary STL"),
    (b"\x00" * 80 + (3).to_bytes(4, "little") + b"\x00" * 20, "neither a binary STL"),
    (b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 zero\n", "3 numbers"),
])
def test_broken_stl_refused(tmp_path: Path, content: bytes, why: str) -> None:
    path = tmp_path / "bad.stl"
    path.write_bytes(content)
    with pytest.raises(MeshFileError, match=why):
        read_mesh(path)


@pytest.mark.parametrize("seed, joints", [(1, 2), (2, 3), (3, 4)])
def test_urdf_visual_names_the_mesh_and_yourdfpy_loads_it(tmp_path: Path, seed: int, joints: int) -> None:
    g = grammar_of("actuator_module")
    a = derive(g, g.random(np.random.default_rng(seed), joints), (0.1, 0.0, 0.0))
    path = tmp_path / "robot.urdf"
    path.write_text(urdf_string(a, 0.2))
    links = {link.get("name"): link for link in ET.parse(path).getroot().findall("link")}
    robot = yourdfpy.URDF.load(str(path))
    q = np.random.default_rng(seed).uniform(-1.0, 1.0, joints)
    robot.update_cfg(q)
    chain = a.chain()
    for body, T_world_body in zip(chain.bodies, chain.body_poses(q)):
        part = a.graph.nodes[body.name]["part"]
        (visual,) = links[body.name].findall("visual")
        mesh = visual.find("geometry/mesh")
        assert mesh.get("filename") == "file://" + part.mesh.file and Path(part.mesh.file).is_file()
        assert [float(v) for v in mesh.get("scale").split()] == [0.001] * 3
        # Collision stays the boxes.
        assert len(links[body.name].findall("collision/geometry/box")) == len(part.boxes)
        # What yourdfpy loaded, where it placed it: the file's vertices (mm), scaled, on the link.
        graph = robot.scene.graph
        (node,) = [n for n in graph.nodes_geometry if graph.transforms.parents.get(n) == body.name]
        T_world_node, name = graph.get(node)
        loaded = robot.scene.geometry[name].vertices @ T_world_node[:3, :3].T + T_world_node[:3, 3]
        vertices, _ = read_mesh(part.mesh.file)
        expected = (0.001 * vertices) @ T_world_body[:3, :3].T + T_world_body[:3, 3]
        assert len(loaded) > 8
        np.testing.assert_allclose(np.unique(loaded.round(7), axis=0), np.unique(expected.round(7), axis=0), atol=2e-7)


@pytest.mark.parametrize("stem", sorted(p.name.removesuffix(".urdf") for p in GOLDEN.glob("*.urdf")))
def test_catalog_without_meshes_writes_the_same_bytes(stem: str) -> None:
    """The golden files were written by the code before meshes (same derivation and base)."""
    name, seed, joints = stem.rsplit("_", 2)
    catalog = catalog_from_dict(without_meshes(tables(name)), default_name=name)
    assert not any(p.mesh for p in catalog.modules + catalog.attachments + catalog.base_mounts)
    g = Grammar(catalog)
    a = derive(g, g.random(np.random.default_rng(int(seed)), int(joints)), (0.1, -0.2, 0.05))
    payload = {"actuator_module_11_3": 0.3, "actuator_module_12_4": 0.0, "general_13_3": 0.5}[stem]
    assert urdf_string(a, payload) == (GOLDEN / f"{stem}.urdf").read_text()
    assert xacro_document(a, payload) == (GOLDEN / f"{stem}.urdf.xacro").read_text()


def test_meshes_change_only_the_visuals() -> None:
    meshed = grammar_of("actuator_module")
    plain = Grammar(catalog_from_dict(without_meshes(tables("actuator_module")), default_name="actuator_module"))
    for seed in range(5):
        d = meshed.random(np.random.default_rng(seed), 3)
        with_mesh = ET.fromstring(urdf_string(derive(meshed, d), 0.3))
        without = ET.fromstring(urdf_string(derive(plain, d), 0.3))
        for root in (with_mesh, without):
            for link in root.findall("link"):
                for visual in link.findall("visual"):
                    link.remove(visual)
        assert ET.tostring(with_mesh) == ET.tostring(without)


def test_copy_of_a_catalog_names_the_meshes_absolutely() -> None:
    catalog = load_catalog(CATALOG_DIR / "actuator_module.toml")
    files = [e["mesh"]["file"] for e in catalog.document["modules"] + catalog.document["attachments"]]
    assert all(Path(f).is_absolute() and Path(f).is_file() for f in files)
    assert tables("actuator_module")["modules"][0]["mesh"]["file"] == "meshes/actuator_module.stl"  # the file as written


def test_a_copy_of_a_shipped_catalog_keeps_its_meshes(tmp_path: Path) -> None:
    copy_path = tmp_path / "mine.toml"
    copy_path.write_text((CATALOG_DIR / "actuator_module.toml").read_text())
    (module,) = load_catalog(copy_path).modules
    assert module.mesh.file == str((CATALOG_DIR / "meshes" / "actuator_module.stl").resolve())
    # A mesh next to the copy comes first.
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "actuator_module.stl").write_bytes((CATALOG_DIR / "meshes" / "attachment_1.stl").read_bytes())
    (module,) = load_catalog(copy_path).modules
    assert module.mesh.file == str((tmp_path / "meshes" / "actuator_module.stl").resolve())


def test_meshes_are_not_in_the_run_fingerprint(tmp_path: Path) -> None:
    """A mesh is drawn only: another mesh file, or the same catalog checked out elsewhere (its
    meshes then have other absolute paths), searches the same problem, and its studies resume."""
    from configurator.search._fingerprint import _digest, catalog_content

    shipped = load_catalog(CATALOG_DIR / "actuator_module.toml")
    copy_path = tmp_path / "mine.toml"
    copy_path.write_text((CATALOG_DIR / "actuator_module.toml").read_text())
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "actuator_module.stl").write_bytes((CATALOG_DIR / "meshes" / "attachment_1.stl").read_bytes())
    moved = load_catalog(copy_path)
    assert moved.modules[0].mesh.file != shipped.modules[0].mesh.file
    assert _digest(catalog_content(moved)) == _digest(catalog_content(shipped))
    heavier = copy_path.read_text().replace("mass = ", "mass = 1", 1)
    copy_path.write_text(heavier)
    assert _digest(catalog_content(load_catalog(copy_path))) != _digest(catalog_content(shipped))


def _good_catalog() -> str:
    return (CATALOG_DIR / "actuator_module.toml").read_text().replace('file = "meshes/', f'file = "{CATALOG_DIR}/meshes/')


MODULE_MESH = 'actuator_module.stl", scale = 0.001 }'


@pytest.mark.parametrize("new, where, rule", [
    ('missing.stl", scale = 0.001 }', "modules[actuator_module].mesh: file", "no such file"),
    ('actuator_module.ply", scale = 0.001 }', "mesh: file", "must be an STL or OBJ file"),
    ('actuator_module.stl", scale = 0.0 }', "modules[actuator_module].mesh: scale", "must be > 0"),
    ('actuator_module.stl", scale = -1 }', "mesh: scale", "must be > 0"),
    ('actuator_module.stl", scale = nan }', "mesh: scale", "must be finite"),
    ('actuator_module.stl", scale = inf }', "mesh: scale", "must be finite"),
    ('actuator_module.stl", scale = [1, 1] }', "mesh: scale", "a number or a list of 3 numbers"),
    ('actuator_module.stl", scale = "1" }', "mesh: scale", "a number or a list of 3 numbers"),
    ('actuator_module.stl", size = 1 }', "mesh: size", "unknown key"),
])
def test_bad_mesh_refused(tmp_path: Path, capsys: pytest.CaptureFixture, new: str, where: str, rule: str) -> None:
    assert_bad_catalog_refused(tmp_path, capsys, _good_catalog(), ((MODULE_MESH, new), where, rule))


@pytest.mark.parametrize("content, rule", [
    (b"this is not a mesh at all", "neither a binary STL"),
    (b"solid empty\nendsolid empty\n", "no triangles"),
])
def test_mesh_that_does_not_load_refused(tmp_path: Path, capsys: pytest.CaptureFixture, content: bytes, rule: str) -> None:
    bad = tmp_path / "broken.stl"
    bad.write_bytes(content)
    case = ((f'{CATALOG_DIR}/meshes/{MODULE_MESH}', f'{bad}", scale = 0.001 }}'),
            "modules[actuator_module].mesh: file", rule)
    assert_bad_catalog_refused(tmp_path, capsys, _good_catalog(), case)


def test_mesh_on_a_continuous_link_refused(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    good = (CATALOG_DIR / "general.toml").read_text()
    mesh = f'mesh = {{ file = "{CATALOG_DIR}/meshes/attachment_1.stl" }}\n'
    start = good.index("[[attachments]]")
    line_end = good.index("\n", good.index("id =", start)) + 1
    text = good[:line_end] + mesh + good[line_end:]
    anchor = good[start:line_end]
    assert_bad_catalog_refused(tmp_path, capsys, good, ((anchor, text[start:line_end + len(mesh)]), "mesh",
                                                        "continuous length cannot have a mesh"))
