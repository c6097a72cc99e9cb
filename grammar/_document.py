"""A configurator xacro document, read for its assembly instructions (see ``_instructions``).

What is read: each ``<xacro:macro>`` (one catalog part: its ``catalog_id``, ``catalog_kind`` and
``catalog_description`` properties and the joints its template writes), each macro call in
document order (its arguments, and its joints with the ``${...}`` arguments substituted), the
joints written outside the macros and the ``payload`` link's mass; and from the joints, the link
frames in the world at the zero posture, chained from ``world``.

Every document of a search defines the same few macros and makes the same calls again, so what
is read from a text is kept by that text (the macro definitions, the substituted joints, the
origins), and :meth:`AssemblyDocument.at_base` moves a read document to another base position
without writing and reading it again.
"""

from __future__ import annotations

import functools
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import numpy as np

from ._spatial import homogeneous, rotation_from_rpy
from ._xacro_macros import vec

_XACRO = "{http://www.ros.org/wiki/xacro}"
_PLACEHOLDER = re.compile(r"\$\{(\w+)\}")
_ESCAPED = re.compile(r"\$(\$+)(?=[{(])")
#: The placeholder of a cut out macro is <xacro:macro-block cut:i="k"/> in this namespace (see _parse):
#: the xacro prefix must mean xacro's namespace there, as it does in the macro.
_BLOCK = "urn:configurator:macro-block"
_BLOCK_INDEX = "{" + _BLOCK + "}i"


@dataclass(frozen=True)
class _JointText:
    """One joint as a macro's template writes it: its fields as text, ``${param}`` placeholders in."""

    name: str
    type: str
    parent: str | None
    child: str | None
    xyz: str
    rpy: str
    axis: str | None
    limit: tuple[str, str, str] | None

    @classmethod
    def of(cls, j: ET.Element) -> _JointText:
        origin, axis, limit, parent, child = (j.find(k) for k in ("origin", "axis", "limit", "parent", "child"))
        return cls(j.get("name", ""), j.get("type", ""), parent.get("link") if parent is not None else None,
                   child.get("link") if child is not None else None,  # (a call fails on a missing link)
                   origin.get("xyz", "0 0 0") if origin is not None else "0 0 0",
                   origin.get("rpy", "0 0 0") if origin is not None else "0 0 0",
                   axis.get("xyz") if axis is not None else None,
                   tuple(limit.get(k, "0") for k in ("lower", "upper", "effort")) if limit is not None else None)


@dataclass(frozen=True)
class _Joint:
    """One joint with its arguments substituted: ``T`` is its origin (child frame in the parent's)."""

    name: str
    type: str
    parent: str
    child: str
    T: np.ndarray
    axis: np.ndarray | None
    limit: np.ndarray | None  # lower, upper [rad], effort [N m]


@dataclass(frozen=True, eq=False)
class _Macro:
    """One part macro: its catalog entry and the joints its template writes (with placeholders)."""

    name: str
    catalog_id: str
    kind: str
    description: str
    joints: tuple[_JointText, ...]


@dataclass
class _Call:
    """One macro call: one part instance, in the order of building."""

    macro: _Macro
    args: dict[str, str]
    joints: tuple[_Joint, ...] = ()

    @property
    def name(self) -> str:
        return self.args["name"]

    @property
    def mass(self) -> float:
        return float(self.args.get("mass_kg", "0") or 0.0)

    @property
    def length(self) -> float | None:
        text = self.args.get("length")
        return None if text is None else float(text)


class _Memo:
    """What the documents of one assembly at any base position share (the instructions' layout)."""

    def __init__(self) -> None:
        self.layout: list[object] | None = None


@dataclass(frozen=True)
class AssemblyDocument:
    """A xacro document as the instructions read it (see :func:`read_document`).

    ``extra_joints``: the joints written outside the macros (end effector, payload); ``frames``: the
    links in the world at the zero posture; ``memo``: what the instructions keep for the
    documents of one assembly wherever its base stands (shared by :meth:`at_base`).
    """

    robot: str
    catalog: str
    calls: tuple[_Call, ...]
    extra_joints: tuple[_Joint, ...]
    payload: float
    frames: _Frames
    memo: _Memo = field(default_factory=_Memo, compare=False, repr=False)

    def at_base(self, xyz: Sequence[float]) -> AssemblyDocument:
        """The document of the same assembly with its base mount at ``xyz`` [m] in the world.

        Reads as ``xacro_document`` of that assembly would: it writes the base position only
        as the base mount call's ``xyz`` argument (and in a comment, which is not read).
        """
        base = self.calls[0]
        calls = (_instance(base.macro, base.args | {"xyz": vec(xyz)}),) + self.calls[1:]
        return replace(self, calls=calls, frames=_frames(calls, self.extra_joints))


def read_document(document: str) -> AssemblyDocument:
    """Read a configurator xacro ``document`` for its assembly instructions.

    Raises ValueError when ``document`` is not a configurator assembly document.
    """
    try:
        root, macros = _parse(document)
    except ET.ParseError as exc:
        raise ValueError(f"the document is not well-formed XML: {exc}") from None
    if root.tag != "robot":
        raise ValueError(f"the document's root must be <robot>, got <{root.tag}>")
    calls = tuple(_call(el, macros) for el in root if isinstance(el.tag, str) and el.tag.startswith(_XACRO)
                  and el.tag not in (_XACRO + "macro", _XACRO + "property"))
    if not calls or calls[0].macro.kind != "base_mount":
        raise ValueError("the document must build the robot with macro calls, a base mount first")
    # The end effector and the payload, written outside the macros: fixed, nothing to substitute.
    extra = tuple(_joint(replace(_JointText.of(el), axis=None, limit=None), str) for el in root if el.tag == "joint")
    frames = _frames(calls, extra)
    return AssemblyDocument(root.get("name", "robot"), _catalog_name(document), calls, extra, _payload(root), frames)


def _xml(text: str) -> ET.Element:
    return ET.fromstring(text, parser=ET.XMLParser(target=ET.TreeBuilder(insert_comments=True)))


def _parse(document: str) -> tuple[ET.Element, dict[str, _Macro]]:
    """The document's root element and its macros by name (raises ET.ParseError).

    Every document of a catalog defines the same few macros, and they are most of its text:
    each ``<xacro:macro ...>...</xacro:macro>`` text is cut out and read once (see
    :func:`_block`), a placeholder element in its place. Where that might not read as the whole
    document does (a cut that is not one well-formed element, a DTD, a ``payload`` link inside
    a cut, which :func:`_payload` would find), the document is read whole.
    """
    if "<!DOCTYPE" not in document:
        pieces, blocks, start = [], [], 0
        while (begin := document.find("<xacro:macro", start)) >= 0 and \
                (end := document.find("</xacro:macro>", begin)) >= 0:
            end += len("</xacro:macro>")
            pieces += [document[start:begin], f'<xacro:macro-block xmlns:cut="{_BLOCK}" cut:i="{len(blocks)}"/>']
            blocks.append(document[begin:end])
            start = end
        try:
            read = [_block(b) for b in blocks]
            root = _xml("".join(pieces) + document[start:]) if blocks else None
        except ET.ParseError:
            root = None
        if root is not None and not any(has_payload for _, has_payload in read):
            macros, cuts = {}, []
            for el in root:
                if el.tag == _XACRO + "macro-block" and _BLOCK_INDEX in el.attrib:
                    m = _block_macro(blocks[int(el.get(_BLOCK_INDEX))])
                    cuts.append(el)
                elif el.tag == _XACRO + "macro":
                    m = _macro(el)
                else:
                    continue
                macros[m.name] = m
            for el in cuts:  # the placeholders are no calls
                root.remove(el)
            return root, macros
    root = _xml(document)
    return root, {m.name: m for m in (_macro(el) for el in root if el.tag == _XACRO + "macro")}


@functools.lru_cache(maxsize=1024)
def _block(text: str) -> tuple[ET.Element, bool]:
    """One macro's text read alone, and whether a ``payload`` link is in it.

    Raises ET.ParseError unless it is exactly one element, in the xacro namespace only.
    """
    wrapper = _xml(f'<cut xmlns:xacro="{_XACRO[1:-1]}">{text}</cut>')
    if len(wrapper) != 1 or wrapper[0].tag != _XACRO + "macro" or (wrapper[0].tail or "").strip():
        raise ET.ParseError("not one macro element")
    return wrapper[0], any(link.get("name") == "payload" for link in wrapper[0].iter("link"))


@functools.lru_cache(maxsize=1024)
def _block_macro(text: str) -> _Macro:
    return _macro(_block(text)[0])


def _catalog_name(document: str) -> str:
    """The catalog named in the document's head comment (before ``<robot>``), or ""."""
    m = re.search(r"<!--\s*configurator assembly from catalog (.+?): base", document[: document.find("<robot")])
    return m.group(1).strip() if m else ""


def _macro(el: ET.Element) -> _Macro:
    name = el.get("name", "")
    props = {p.get("name"): p.get("value", "") for p in el if p.tag == _XACRO + "property"}
    if "catalog_id" not in props or "catalog_kind" not in props:
        raise ValueError(f"macro {name!r} lacks its catalog_id / catalog_kind properties: "
                         "not a configurator assembly document")
    joints = tuple(_JointText.of(j) for j in el if j.tag == "joint")
    return _Macro(name, props["catalog_id"], props["catalog_kind"], props.get("catalog_description", ""), joints)


def _call(el: ET.Element, macros: dict[str, _Macro]) -> _Call:
    name = el.tag[len(_XACRO):]
    if name not in macros:
        raise ValueError(f"call of an undefined macro {name!r}")
    # xacro's escape: "$${" and "$$(" stand for "${" and "$(" (see xacro_document).
    args = {k: _ESCAPED.sub(r"\1", v) if "$" in v else v for k, v in el.attrib.items()}
    if "name" not in args:
        raise ValueError(f"a call of {name!r} lacks its name")
    return _instance(macros[name], args)


def _instance(macro: _Macro, args: dict[str, str]) -> _Call:
    """The call of ``macro`` with ``args``: its joints with the arguments substituted."""
    return _Call(macro, args, _joints(macro, tuple(args.items())))


@functools.lru_cache(maxsize=8192)  # the same calls recur in many documents (by macro identity)
def _joints(macro: _Macro, args: tuple[tuple[str, str], ...]) -> tuple[_Joint, ...]:
    given = dict(args)

    def sub(text: str) -> str:
        return _substitute(text, given, macro.name)

    return tuple(_joint(j, sub) for j in macro.joints)


def _joint(j: _JointText, sub: Callable[[str], str]) -> _Joint:
    limit = None
    if j.limit is not None:
        limit = np.array([float(sub(v)) for v in j.limit])
        limit.setflags(write=False)
    return _Joint(sub(j.name), j.type, sub(j.parent), sub(j.child), _transform(sub(j.xyz), sub(j.rpy)),
                  _vector(sub(j.axis)) if j.axis is not None else None, limit)


def _substitute(text: str, args: dict[str, str], macro: str) -> str:
    """``${param}`` placeholders of a macro's joint replaced by the call's arguments."""
    pieces = _placeholders(text)
    if len(pieces) == 1:
        return text
    out = list(pieces)
    for k in range(1, len(pieces), 2):
        if pieces[k] not in args:
            raise ValueError(f"macro {macro!r}: a joint uses ${{{pieces[k]}}}, which the call does not give")
        out[k] = args[pieces[k]]
    return "".join(out)


@functools.lru_cache(maxsize=4096)
def _placeholders(text: str) -> list[str]:
    """``text`` split at its ``${param}`` placeholders: text, param, text, ..., text."""
    return _PLACEHOLDER.split(text)


@functools.lru_cache(maxsize=4096)
def _transform(xyz: str, rpy: str) -> np.ndarray:
    """The 4x4 transform of an ``<origin>`` (read-only: it is shared)."""
    T = homogeneous(_rotation(rpy), _floats(xyz))
    T.setflags(write=False)
    return T


@functools.lru_cache(maxsize=1024)  # a base position is new in every document, its rotation is not
def _rotation(rpy: str) -> np.ndarray:
    return rotation_from_rpy(*_floats(rpy))


@functools.lru_cache(maxsize=4096)
def _vector(text: str) -> np.ndarray:
    v = _floats(text)
    v.setflags(write=False)
    return v


def _payload(root: ET.Element) -> float:
    for link in root.iter("link"):
        if link.get("name") == "payload":
            mass = link.find("inertial/mass")
            return float(mass.get("value")) if mass is not None else 0.0
    return 0.0


@dataclass
class _Frames:
    """Link frames in the world at the zero posture, and the revolute joints' axes there."""

    T: dict[str, np.ndarray]
    axes: dict[str, np.ndarray]

    def origin(self, link: str) -> np.ndarray:
        return self.T[link][:3, 3]

    def z_axis(self, link: str) -> np.ndarray:
        return self.T[link][:3, 2]


_WORLD = np.eye(4)
_WORLD.setflags(write=False)


def _frames(calls: Sequence[_Call], extra: Sequence[_Joint]) -> _Frames:
    joints = [j for c in calls for j in c.joints] + list(extra)
    T = {"world": _WORLD}
    axes: dict[str, np.ndarray] = {}
    pending = joints
    while pending:  # document order is already parent first; loop in case it is not
        rest = []
        for j in pending:
            parent = T.get(j.parent)
            if parent is None:
                rest.append(j)
                continue
            T[j.child] = child = parent @ j.T
            if j.type == "revolute" and j.axis is not None:
                a = child[:3, :3] @ j.axis
                axes[j.name] = a / math.sqrt(a.dot(a))  # as np.linalg.norm(a)
        if len(rest) == len(pending):
            raise ValueError(f"link {rest[0].parent!r} is not connected to world")
        pending = rest
    return _Frames(T, axes)


def _floats(text: str) -> np.ndarray:
    return np.array([float(v) for v in text.split()]) if text.strip() else np.zeros(3)
