"""URDF of an assembly: a xacro document of part macros (:mod:`._xacro_macros`), and its expansion.

The one path from catalog to URDF (and to the assembly instructions, which read the same
document); the URDF is the tree::

    world -> base -> module_1 -(joint_1)-> module_1_shaft -> attachment_1 -> module_2 -> ...
          ... -(joint_N)-> module_N_shaft -> attachment_N -> end_effector [-> payload]

Every link but ``world`` has an inertial; massless parts (the general catalog's bare joints and
base mounts, the shaft links, the end effector) have mass 0 and zero inertia, which pinocchio
and yourdfpy accept, so masses add up exactly. ``world`` has none: it is the fixed root, and
tools such as KDL reject an inertial there. Gravity is not part of a URDF; the chain's is
(0, 0, -9.81) m/s^2, pinocchio's default. Lengths in m, angles in rad, masses in kg.
"""

from __future__ import annotations

import functools
import re
import threading
import xml.dom.minidom
from dataclasses import dataclass
from typing import Callable, TypeVar
from xml.sax.saxutils import quoteattr

import numpy as np
import xacro

from ._assembly import Assembly
from ._catalog import Catalog, Part
from ._spatial import rpy_from_rotation
from ._xacro_macros import (
    _DOLLARS,
    MATERIALS,
    ZERO_INERTIAL,
    comment_text,
    fmt,
    is_continuous,
    joint_xml,
    link_xml,
    macro_names,
    macro_xml,
    vec,
)

_XACRO_NS = "http://www.ros.org/wiki/xacro"
T_ = TypeVar("T_")
# xacro keeps its file and macro stacks in module globals: one expansion at a time.
_XACRO_LOCK = threading.Lock()


@dataclass(eq=False)
class _Instance:
    """One part instance, where it goes (``T`` in its parent's frame) and its assembly step text."""

    name: str
    kind: str
    part: Part
    length: float | None
    parent: str
    T: np.ndarray
    joint: str
    comment: str


def _origin(T: np.ndarray) -> tuple[str, str]:
    """(xyz, rpy) text of a 4x4 transform."""
    return _origin_text(np.ascontiguousarray(T, dtype=float).tobytes())


@functools.lru_cache(maxsize=4096)
def _origin_text(T: bytes) -> tuple[str, str]:
    """:func:`_origin` of a transform given by its bytes: the same few recur in every document."""
    M = np.frombuffer(T).reshape(4, 4)
    return vec(M[:3, 3]), _rpy_text(M[:3, :3].tobytes())


@functools.lru_cache(maxsize=4096)
def _rpy_text(rotation: bytes) -> str:
    """The rpy text of a 3x3 rotation given by its bytes."""
    return vec(rpy_from_rotation(np.frombuffer(rotation).reshape(3, 3)))


#: quoteattr, kept: the same names and numbers recur in every document.
_quote = functools.lru_cache(maxsize=8192)(quoteattr)


def _instances(assembly: Assembly) -> list[_Instance]:
    """The part instances in assembly order (the graph's topological order), as both writers use them."""
    g = assembly.graph
    out = []
    for step, name in enumerate(assembly.parts, start=1):
        node = g.nodes[name]
        kind, part, length = node["kind"], node["part"], node["length"]
        text = f"{name} ({part.id})"
        if kind == "base_mount":
            parent, T, joint = "world", np.eye(4), ""
            T[:3, 3] = assembly.base_xyz
            text = f"base mount {part.id} at {vec(assembly.base_xyz)} m in the world"
        else:
            ((parent, edge),) = g.pred[name].items()
            T = edge["T"]
            if kind == "module":
                joint = next(f"joint_{d['joint']}" for d in g.succ[name].values() if d["kind"] == "joint")
                where = "on base" if parent == "base" else f"on the face of {parent}, connection {edge['connection']}"
                text += f" {where}, carrying {joint}"
            else:
                joint = ""
                text += f" on {node['mount']} of {parent}"
                if length is not None:
                    text += f", length {length:.6g} m"
        out.append(_Instance(name, kind, part, length, parent, T, joint, f"step {step}: {comment_text(text)}"))
    return out


def _head(assembly: Assembly) -> list[str]:
    d = assembly.derivation
    catalog = assembly.grammar.catalog
    lengths = ", ".join("-" if v is None else f"{v:.6g}" for v in d.lengths)
    robot = re.sub(r"[^\w.-]", "_", f"{catalog.name}_{d.joints}dof")
    return [
        '<?xml version="1.0"?>',
        f"<!-- configurator assembly from catalog {comment_text(catalog.name)}: base {comment_text(d.base)}; "
        f"links {comment_text(', '.join(d.links))}; lengths [m] {lengths} -->",
        f'<robot name="{robot}" xmlns:xacro="{_XACRO_NS}">',
        *(f'  <material name="{k}"><color rgba="{rgba}"/></material>' for k, rgba in MATERIALS.items()),
        '  <link name="world"/>',
    ]


def _tool(assembly: Assembly, payload: float, step: int) -> list[str]:
    """End effector on the last attachment's face, and the payload as a point mass on it."""
    if not payload >= 0.0:
        raise ValueError(f"payload >= 0 kg must hold, got payload={payload}")
    last = f"attachment_{assembly.joints}"
    node = assembly.graph.nodes[last]
    xyz, rpy = _origin(node["part"].face.matrix(node["length"] or 0.0))
    lines = [f"  <!-- step {step}: end effector on the face of {last} -->",
             joint_xml(f"{last}_to_end_effector", "fixed", last, "end_effector", xyz, rpy),
             link_xml("end_effector", ZERO_INERTIAL)]
    if payload > 0.0:
        lines += [f"  <!-- payload: a point mass of {payload:.6g} kg at the end effector -->",
                  joint_xml("end_effector_to_payload", "fixed", "end_effector", "payload", "0 0 0", "0 0 0"),
                  link_xml("payload", (fmt(payload), "0.0 0.0 0.0", ("0.0",) * 6))]
    return lines


def xacro_document(assembly: Assembly, payload: float = 0.0) -> str:
    """A self-contained ``.urdf.xacro`` of ``assembly`` with a ``payload`` [kg] at the end effector.

    One ``<xacro:macro>`` per catalog part the assembly uses (geometry, inertial, and for a
    module its joint, inside), then the robot as one macro call per part instance in assembly
    order, each after a ``<!-- step k: ... -->`` comment. Expand with :func:`expand_xacro`.

    The document also carries what the assembly instructions need and the URDF does not
    (:func:`grammar.assembly_instructions` reads it back): each macro holds its catalog entry's
    id, kind and description as unused xacro properties, and each call passes informative
    arguments the template ignores: ``mass_kg`` (every part), ``mount`` (attachments),
    ``connection``, ``placement`` and ``placement_rpy`` (modules on an attachment).
    """
    names = _macro_names(assembly.grammar.catalog)
    instances = _instances(assembly)
    lines = _head(assembly)
    lines.append("  <!-- parts: one macro per catalog part used -->")
    seen: set[tuple[str, str]] = set()
    for inst in instances:
        key = (inst.kind, inst.part.id)
        if key not in seen:
            seen.add(key)
            lines.append(_macro_text(inst.kind, inst.part, names[key]))
    lines.append("  <!-- assembly: one macro call per part instance, in the order of building -->")
    for inst in instances:
        xyz, rpy = _origin(inst.T)
        attrs = {"name": inst.name}
        if inst.kind == "base_mount":
            attrs["xyz"] = xyz
        else:
            attrs["parent"] = inst.parent
            if inst.kind == "module":
                attrs["joint"] = inst.joint
            attrs |= {"xyz": xyz, "rpy": rpy}
            if is_continuous(inst.part):
                attrs["length"] = fmt(inst.length)
        attrs |= _info(assembly, inst)
        call = " ".join(f'{k}={_quote(v)}' for k, v in attrs.items())
        lines += [f"  <!-- {inst.comment} -->", f"  <xacro:{names[(inst.kind, inst.part.id)]} {call}/>"]
    lines += _tool(assembly, payload, len(instances) + 1)
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


#: Values made from catalog entries, by the entry's identity: hashing a frozen entry hashes all
#: of it, and every document asks for the same few (see _kept).
_KEPT: dict[tuple, tuple[object, object]] = {}


def _kept(entry: object, what: tuple, make: Callable[[], T_]) -> T_:
    """``make()``, kept for ``entry`` (a catalog or a part) and ``what`` while ``entry`` is alive."""
    key = (id(entry),) + what
    kept = _KEPT.get(key)
    if kept is None or kept[0] is not entry:
        if len(_KEPT) >= 16384:
            _KEPT.clear()
        kept = _KEPT[key] = (entry, make())
    return kept[1]  # type: ignore[return-value]


def _macro_names(catalog: Catalog) -> dict[tuple[str, str], str]:
    return _kept(catalog, ("names",), lambda: macro_names(catalog))


def _macro_text(kind: str, part: Part, name: str) -> str:
    return _kept(part, ("macro", kind, name), lambda: macro_xml(kind, part, name))


def _info(assembly: Assembly, inst: _Instance) -> dict[str, str]:
    """The informative macro arguments of one call (see ``INFO_PARAMS``): what the assembly
    instructions read and the URDF does not need."""
    info: dict[str, str] = {}
    g = assembly.graph
    if inst.kind == "attachment":
        info["mount"] = g.nodes[inst.name]["mount"]
    elif inst.kind == "module" and inst.parent != "base":
        cid = g.edges[inst.parent, inst.name]["connection"]
        connection = assembly.grammar.connection(cid)
        info["connection"] = cid
        # A one-way entry (one mount, one placement) has nothing to choose: no placement named.
        info["placement"] = connection.placement_name if connection.id != connection.entry else ""
        info["placement_rpy"] = _kept(assembly.grammar.catalog, ("placement", cid), lambda: _rpy_text(
            np.array(assembly.grammar.connection(cid).placement.rotation, dtype=float).tobytes()))
    length = inst.length or 0.0
    info["mass_kg"] = _kept(inst.part, ("mass", length), lambda: fmt(inst.part.inertial(length).mass))
    # xacro evaluates call arguments: keep a "${" or "$(" in a catalog name literal.
    return {k: _DOLLARS.sub(r"$\1", v) if "$" in v else v for k, v in info.items()}


def urdf_string(assembly: Assembly, payload: float = 0.0) -> str:
    """The URDF of ``assembly`` with a ``payload`` [kg] at the end effector: its xacro document
    expanded. There is one writer: every URDF the project makes comes from the xacro macros."""
    return expand_xacro(xacro_document(assembly, payload))


def expand_xacro(document: str) -> str:
    """Expand a xacro document (text, no includes needed) to URDF text with the xacro package.

    Raises ``xacro.XacroException`` on an undefined macro, property or a bad expression.
    """
    with _XACRO_LOCK:
        xacro.init_stacks(None)
        doc = xacro.parse(document)
        xacro.process_doc(doc)
    root = doc.documentElement
    if root.hasAttribute("xmlns:xacro"):
        root.removeAttribute("xmlns:xacro")
    _strip_blank_text(root)  # the macro bodies leave their indentation behind
    return doc.toprettyxml(indent="  ")


def _strip_blank_text(node: xml.dom.minidom.Node) -> None:
    for child in list(node.childNodes):
        if child.nodeType == child.TEXT_NODE and not child.data.strip():
            node.removeChild(child)
        else:
            _strip_blank_text(child)
