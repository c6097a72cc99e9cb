"""Assembly instructions, made from the xacro document alone, against the assembly they describe."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections import Counter

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from grammar import (
    Assembly,
    Derivation,
    Grammar,
    assembly_instructions,
    derive,
    expand_xacro,
    load_catalog,
    resolve_catalog_path,
    urdf_string,
    xacro_document,
)
from testkit import assembly, design_strategies, grammar_of

STEP = re.compile(r"^(\d+)\. \*\*(Base mount|Module|Attachment|Payload)\*\* (.*)$", re.M)
PART_ROW = re.compile(r"^\| (\d+) \| `([^`]+)` \| (base mount|module|attachment) \| .* \| ([\d.]+) \|$", re.M)
JOINT_ROW = re.compile(r"^\| `(joint_\d+)` \| `(module_\d+)` \| \(([^)]*)\) \|", re.M)
KINDS = {"base_mount": "base mount", "module": "module", "attachment": "attachment"}


def section(text: str, heading: str) -> str:
    """The body of one ``## heading`` section."""
    return text.split(f"## {heading}\n", 1)[1].split("\n## ", 1)[0]


def steps(text: str) -> list[tuple[str, str]]:
    """(kind, text) of every numbered step, checking that they are numbered 1, 2, ..."""
    found = STEP.findall(section(text, "Steps"))
    assert [int(k) for k, _, _ in found] == list(range(1, len(found) + 1))
    return [(kind, body) for _, kind, body in found]


def urdf_joint_names(a: Assembly) -> dict[str, str]:
    """Revolute joint name per module instance, read from the URDF."""
    root = ET.fromstring(urdf_string(a))
    return {j.find("parent").get("link"): j.get("name") for j in root.findall("joint") if j.get("type") == "revolute"}


def expected_link(a: Assembly, i: int) -> tuple[str, str]:
    """(mount, placement name) of joint ``i``'s link: the connection's, or the end's (no placement)."""
    link = a.derivation.links[i - 1]
    if i == a.joints:
        return a.grammar.end(link).mount, ""
    c = a.grammar.connection(link)
    return c.mount, c.id.rsplit("/", 1)[1] if "/" in c.id else ""


def check_instructions(a: Assembly, payload: float, title: str = "") -> str:
    text = assembly_instructions(xacro_document(a, payload), title=title)
    n = a.joints
    g = a.graph
    # Title.
    assert text.startswith(f"# {title}\n" if title else "# Assembly instructions: ")
    # Every part instance's catalog id is named.
    for name in a.parts:
        assert f"`{a.part(name).id}`" in text
    # The joints exactly as in the URDF: joint_1 .. joint_N and nothing else.
    names = urdf_joint_names(a)
    assert sorted(names.values()) == sorted(f"joint_{i}" for i in range(1, n + 1))
    assert set(re.findall(r"\bjoint_\d+\b", text)) == set(names.values())
    # Parts list: the assembly's counts per (kind, catalog id), and the total mass to 1 g.
    parts = section(text, "Parts list")
    rows = PART_ROW.findall(parts)
    counts = Counter((g.nodes[p]["kind"], g.nodes[p]["part"].id) for p in g.nodes)
    assert Counter({(kind, ident): int(k) for k, ident, kind, _ in rows}) == Counter(
        {(KINDS[kind], ident): k for (kind, ident), k in counts.items()})
    assert len(rows) == len(counts)
    total = float(re.search(r"\*\*Total mass: ([\d.]+) kg\*\*", parts).group(1))
    chain = a.chain().with_payload(payload)
    assert abs(total - chain.total_mass) <= 1e-3
    assert abs(sum(float(m) for *_, m in rows) + payload - chain.total_mass) <= 1e-3 * (len(rows) + 1)
    # Steps: one base, N modules, N attachments, and the payload when there is one, in order.
    found = steps(text)
    kinds = [k for k, _ in found]
    assert kinds.count("Base mount") == 1 and kinds.count("Module") == n and kinds.count("Attachment") == n
    assert kinds.count("Payload") == (1 if payload > 0.0 else 0)
    assert len(found) == 2 * n + 1 + (payload > 0.0)
    order = [re.match(r"`(\w+)`", body).group(1) if kind != "Base mount" else "base" for kind, body in found
             if kind != "Payload"]
    assert order == a.parts
    by_name = dict(zip(order, (body for kind, body in found if kind != "Payload")))
    # Base: which mount, where.
    base = by_name["base"]
    assert base.startswith(f"`{a.derivation.base}`")
    where = re.search(r"origin at \(([^)]*)\) m in the world", base).group(1)
    np.testing.assert_allclose([float(v) for v in where.split(",")], a.base_xyz, atol=1e-4)
    for i in range(1, n + 1):
        module, attachment = by_name[f"module_{i}"], by_name[f"attachment_{i}"]
        # Each module names its catalog part and the joint it carries, as in the URDF.
        assert module.startswith(f"`module_{i}` (`{a.part(f'module_{i}').id}`), joint `{names[f'module_{i}']}`:")
        # Each attachment: which part, on which mount of which module, which length.
        mount, placement = expected_link(a, i)
        assert attachment.startswith(f"`attachment_{i}` (`{a.part(f'attachment_{i}').id}`): "
                                     f"fix it on mount `{mount}` of `module_{i}`")
        length = a.derivation.lengths[i - 1]
        if length is None:
            assert "Link length" not in attachment
        else:
            assert f"Link length {length * 1000:.1f} mm." in attachment
        assert ("Its face is the end effector" in attachment) == (i == n)
        # The next module: on that attachment's face, which placement, which connection.
        if i < n:
            nxt = by_name[f"module_{i + 1}"]
            cid = a.derivation.links[i - 1]
            named = f"placement `{placement}`" if placement else "its only placement"
            assert f"on the face of `attachment_{i}` with {named} (connection `{cid}`)" in nxt
    assert "on the base mount" in by_name["module_1"]
    if payload > 0.0:
        kind, body = found[-1]
        assert kind == "Payload" and body.startswith(f"{payload:.3f} kg: fix it on the end effector")
        assert f"the face of `attachment_{n}`" in body
    # Joint table: every joint, its module, its axis in the world at the zero posture.
    table = JOINT_ROW.findall(section(text, "Joints"))
    assert [(j, m) for j, m, _ in table] == [(f"joint_{i}", f"module_{i}") for i in range(1, n + 1)]
    frames = chain.joint_frames(np.zeros(n))
    for (_, _, axis), frame, joint in zip(table, frames[1:], chain.joints):
        np.testing.assert_allclose([float(v) for v in axis.split(",")], frame[:3, :3] @ joint.axis, atol=1e-3)
    return text


design = design_strategies(0.001, 3.0)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**design)
def test_instructions_describe_the_assembly(catalog: str, seed: int, joints: int,
                                            base: tuple[float, float, float], payload: float) -> None:
    check_instructions(assembly(catalog, seed, joints, base), payload)


@pytest.mark.parametrize("catalog", ["actuator_module", "general"])
@pytest.mark.parametrize("seed", range(8))
def test_instructions_of_seeded_derivations(catalog: str, seed: int) -> None:
    check_instructions(assembly(catalog, seed, 1 + seed % 6, (0.1, -0.2, 0.3)), 0.5 * (seed % 2), title=f"run {seed}")


def test_placement_and_mount_wording() -> None:
    g = grammar_of("actuator_module")
    d = Derivation("upright", ("attachment_1/shaft_a/r90", "attachment_2_straight_60/both_ends/r180",
                               "attachment_1@shaft_b"), (None, None, None))
    text = check_instructions(derive(g, d, (0.2, 0.0, 0.5)), 1.25, title="Lamp arm")
    body = dict((b.split("`")[1], b) for k, b in steps(text) if k in ("Module", "Attachment"))
    assert "placement `r90` (connection `attachment_1/shaft_a/r90`): turned 90 deg about the face normal" in body["module_2"]
    assert "placement `r180` (connection `attachment_2_straight_60/both_ends/r180`): turned 180 deg about the face normal" \
        in body["module_3"]
    assert "along the joint axis" in body["attachment_1"]  # shaft_a: the end the axis points to
    assert "against the joint axis" in body["attachment_3"]  # shaft_b: the other end
    assert "across the axis" in body["attachment_2"]  # both_ends: the U bracket straddles the module
    assert "pitch: horizontal axis" in body["module_1"]  # the upright base mount
    assert "| 1 | payload | payload | point mass on the end effector | 1.250 |" in text
    assert re.search(r"^\*\*Total mass: [\d.]+ kg\*\* \(parts [\d.]+ kg, payload 1.250 kg\)$", text, re.M)


def test_side_base_makes_a_yaw_root() -> None:
    g = grammar_of("actuator_module")
    d = Derivation("side", ("attachment_1@shaft_a",), (None,))
    text = check_instructions(derive(g, d), 0.0)
    assert "`joint_1` turns about world +z (yaw: vertical axis)" in text
    assert "Payload" not in text and "no payload" in text


def test_general_lengths_are_in_mm() -> None:
    g = grammar_of("general")
    d = Derivation("axis_z0", ("link_px/origin/axis_y0", "link_nz@origin"), (0.25, 0.4))
    text = check_instructions(derive(g, d), 0.0)
    assert "Link length 250.0 mm" in text and "Link length 400.0 mm" in text
    assert "(link lengths: 250.0 mm)" in text and "(link lengths: 400.0 mm)" in text


def test_made_from_the_document_alone() -> None:
    """The instructions read only the document: a document edited by hand changes them."""
    a = assembly("actuator_module", 5, 2)
    document = xacro_document(a, 0.0)
    edited = document.replace('name="joint_2"', 'name="wrist"').replace('joint="joint_2"', 'joint="wrist"')
    text = assembly_instructions(edited)
    assert "joint `wrist`" in text and "joint_2" not in text
    with pytest.raises(ValueError, match="macro calls"):
        assembly_instructions(urdf_string(a))  # a plain URDF has no macros to read
    with pytest.raises(ValueError, match="well-formed"):
        assembly_instructions("<robot")


def test_catalog_names_with_dollar_signs_survive_xacro(tmp_path) -> None:
    """Mount names reach the document as macro arguments, which xacro evaluates: they are escaped."""
    text = (resolve_catalog_path("actuator_module")).read_text()
    text = text.replace("shaft_a = {", '"shaft_${a}" = {').replace('"shaft_a"', '"shaft_$(a)$$(b)"')
    text = text.replace('"shaft_$(a)$$(b)"', '"shaft_${a}", "shaft_$(a)$$(b)"', 1)
    text = text.replace("[modules.mounts]\n", '[modules.mounts]\n"shaft_$(a)$$(b)" = { xyz = [0, 0.035, 0], rpy_deg = [-90, 0, 0] }\n')
    path = tmp_path / "dollars.toml"
    path.write_text(text)
    g = Grammar(load_catalog(path))
    for mount in ("shaft_${a}", "shaft_$(a)$$(b)"):
        d = Derivation("upright", (f"attachment_1/{mount}/r0", f"attachment_1@{mount}"), (None, None))
        a = derive(g, d)
        document = xacro_document(a, 0.0)
        expand_xacro(document)  # no evaluation of the names
        instructions = check_instructions(a, 0.0)
        assert f"fix it on mount `{mount}` of `module_1`" in instructions


def test_a_macro_without_its_catalog_entry_is_refused() -> None:
    document = xacro_document(assembly("actuator_module", 2, 2), 0.0)
    broken = re.sub(r'<xacro:property name="catalog_id" value="[^"]*"/>', "", document, count=1)
    with pytest.raises(ValueError, match="catalog_id"):
        assembly_instructions(broken)
