"""Adding a part is a catalog edit: the README's step-by-step example, appended to a copy of the
actuator catalog, grows the connections and the derivations, and the new bracket appears in the
URDF, the xacro document, pinocchio and the assembly instructions, with no code change."""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from grammar import (
    CATALOG_DIR,
    Derivation,
    Grammar,
    assembly_instructions,
    derive,
    expand_xacro,
    load_catalog,
    urdf_string,
    xacro_document,
)

REPO = Path(__file__).resolve().parents[2]
README = CATALOG_DIR / "README.md"
NEW = "attachment_2_straight_200"
# The shipped catalog: 2 base mounts, 26 connections, 8 ends (attachment-and-mount pairs).
BASES, CONNECTIONS, ENDS = 2, 26, 8


def readme_example() -> list[str]:
    """The TOML blocks of the README's "Adding an attachment, step by step" section, as written."""
    section = README.read_text().split("## Adding an attachment, step by step", 1)[1].split("\n## ", 1)[0]
    return [textwrap.dedent(block) for block in re.findall(r"```toml\n(.*?)```", section, re.S)]


@pytest.fixture
def extended(tmp_path: Path) -> Path:
    attachment, connection = readme_example()
    path = tmp_path / "my_catalog.toml"
    path.write_text((CATALOG_DIR / "actuator_module.toml").read_text() + "\n" + attachment + "\n" + connection)
    return path


def test_the_readme_example_is_one_attachment_and_one_connection() -> None:
    blocks = readme_example()
    assert len(blocks) == 2
    assert blocks[0].startswith("[[attachments]]\n") and f'id = "{NEW}"' in blocks[0]
    assert blocks[1].startswith("[[connections]]\n") and f'attachment = "{NEW}"' in blocks[1]
    assert 'mounts = ["both_ends"]' in blocks[1] and 'next = "three_ways"' in blocks[1]


def test_connections_and_derivations_grow(extended: Path) -> None:
    shipped = Grammar(load_catalog(CATALOG_DIR / "actuator_module.toml"))
    catalog = load_catalog(extended)
    grammar = Grammar(catalog)
    # One entry on one mount with three placements: 3 connections, and 1 new end (the bracket
    # on both_ends as the last link).
    assert len(shipped.catalog.connections) == CONNECTIONS
    assert len(catalog.connections) == CONNECTIONS + 3 == 29
    assert len(grammar.ends) == ENDS + 1
    assert [c.id for c in catalog.connections if c.attachment == NEW] == [
        f"{NEW}/both_ends/r0", f"{NEW}/both_ends/r90", f"{NEW}/both_ends/r180"]
    for n, before, after in [(1, 16, 18), (2, 416, 522), (3, 10816, 15138), (4, 281216, 439002)]:
        assert shipped.count(n) == BASES * CONNECTIONS ** (n - 1) * ENDS == before
        assert grammar.count(n) == BASES * (CONNECTIONS + 3) ** (n - 1) * (ENDS + 1) == after
    assert len(list(grammar.enumerate(2))) == 522


def test_the_new_bracket_is_in_the_urdf(extended: Path) -> None:
    grammar = Grammar(load_catalog(extended))
    part = grammar.catalog.attachment(NEW)
    d = Derivation("upright", (f"{NEW}/both_ends/r90", f"{NEW}@both_ends"), (None, None))
    a = derive(grammar, d, (0.0, 0.0, 0.2))
    payload = 0.3
    document = xacro_document(a, payload)
    # One macro for the new part, called for both links.
    root = ET.fromstring(document)
    xacro = "{http://www.ros.org/wiki/xacro}"
    assert [m.get("name") for m in root.iter(xacro + "macro")].count(NEW) == 1
    assert [c.get("name") for c in root if c.tag == xacro + NEW] == ["attachment_1", "attachment_2"]
    expanded = expand_xacro(document)
    assert expanded == urdf_string(a, payload)  # one writer
    assert NEW in document.split("<!-- assembly:")[1]  # the step comments name the part
    assert "Attachment 2, straight, 200 mm" in expanded  # the macro's description comment
    chain = a.chain().with_payload(payload)
    q = np.array([0.3, -0.5])
    text = expanded
    links = {link.get("name"): link for link in ET.fromstring(text).findall("link")}
    # Its three plates, and its mass from the catalog's density.
    sizes = [b.get("size") for b in links["attachment_1"].findall("visual/geometry/box")]
    assert sizes == ["0.07 0.005 0.23"] * 2 + ["0.07 0.08 0.005"]
    assert float(links["attachment_1"].find("inertial/mass").get("value")) == pytest.approx(
        1350.0 * (2 * 0.07 * 0.005 * 0.23 + 0.07 * 0.08 * 0.005), abs=1e-12)
    model = pin.buildModelFromXML(text)
    data = model.createData()
    assert list(model.names)[1:] == ["joint_1", "joint_2"]
    pin.framesForwardKinematics(model, data, q)
    np.testing.assert_allclose(data.oMf[model.getFrameId("end_effector")].homogeneous, chain.T_world_ee(q),
                               atol=1e-9)
    assert sum(i.mass for i in model.inertias) == pytest.approx(chain.total_mass, abs=1e-9)
    np.testing.assert_allclose(pin.computeGeneralizedGravity(model, data, q), chain.gravity_torque(q), atol=1e-9)
    # The end effector sits 200 mm out on the second bracket's face, as its `face` says.
    T = chain.T_world_ee(np.zeros(2)) @ np.linalg.inv(chain.joint_frames(np.zeros(2))[2])
    assert np.linalg.norm(T[:3, 3]) == pytest.approx(0.2)
    assert part.inertial().mass == pytest.approx(0.25515)
    text = assembly_instructions(document)
    assert f"| 2 | `{NEW}` | attachment | Attachment 2, straight, 200 mm |" in text
    assert f"placement `r90` (connection `{NEW}/both_ends/r90`)" in text


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "configurator", *args], capture_output=True, text=True,
                          cwd=REPO, timeout=120)


def test_catalog_check_counts_the_new_connections(extended: Path) -> None:
    run = cli("catalog", "check", str(extended))
    assert run.returncode == 0, run.stderr
    assert "connections: 29" in run.stdout.splitlines()
    assert f"  {NEW}: mass 0.255 kg" in run.stdout.splitlines()
    assert "  2 joints: 522" in run.stdout.splitlines()


def test_a_broken_catalog_is_one_line_naming_file_entry_and_key(tmp_path: Path) -> None:
    attachment, connection = readme_example()
    path = tmp_path / "broken.toml"
    typo = connection.replace(f'attachment = "{NEW}"', 'attachment = "attachment_2_straight_250"')
    assert typo != connection
    path.write_text((CATALOG_DIR / "actuator_module.toml").read_text() + "\n" + attachment + "\n" + typo)
    run = cli("catalog", "check", str(path))
    assert run.returncode == 2
    assert run.stdout == ""
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1, run.stderr
    assert "Traceback" not in run.stderr
    (line,) = lines
    assert str(path) in line  # the file
    assert f"connections[{NEW}]" in line  # the entry
    assert ": attachment: " in line and "'attachment_2_straight_250'" in line  # the key and the value
