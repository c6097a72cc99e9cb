"""Assembly instructions for the person who builds a robot, read from its xacro document.

The instructions are made from the ``.urdf.xacro`` text alone (see :func:`grammar.xacro_document`),
so that what is built is what the URDF describes:

- each ``<xacro:macro>`` is one catalog part: its ``catalog_id``, ``catalog_kind`` and
  ``catalog_description`` properties, and the joints its template writes;
- each macro call, in document order, is one assembly step: ``name``, ``parent``, ``joint``,
  ``xyz``/``rpy``, ``length`` and the informative ``mass_kg``, ``mount``, ``connection``,
  ``placement`` and ``placement_rpy`` arguments;
- the ``payload`` link's mass is the payload, on the ``end_effector`` frame.

Joint axes and positions at the zero posture come from the joints the macros write (their
``${...}`` arguments substituted), chained from ``world``: no xacro run is needed. Lengths in the
text are m for positions and mm for link lengths, masses kg, angles degrees.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

from ._spatial import homogeneous, rotation_from_rpy

_XACRO = "{http://www.ros.org/wiki/xacro}"
_KIND_NAMES = {"base_mount": "base mount", "module": "module", "attachment": "attachment"}
_TOL = 1e-6


@dataclass
class _Macro:
    """One part macro: its catalog entry and the joints its template writes (with placeholders)."""

    name: str
    catalog_id: str
    kind: str
    description: str
    joints: list[ET.Element]


@dataclass
class _Call:
    """One macro call: one part instance, in the order of building."""

    macro: _Macro
    args: dict[str, str]
    joints: list[dict[str, str | np.ndarray]] = field(default_factory=list)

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


def assembly_instructions(document: str, title: str = "") -> str:
    """Markdown assembly instructions of the robot a xacro ``document`` describes.

    A title, the parts list (count per catalog part with its description, the total mass with
    the payload), numbered steps (the base mount and where it goes, each module with the joint it
    carries, each attachment with its mount and link length, each module's placement on the
    attachment below it, the payload), and a table of the joints at the zero posture.

    Raises ValueError when ``document`` is not a configurator assembly document.
    """
    try:
        root = ET.fromstring(document, parser=ET.XMLParser(target=ET.TreeBuilder(insert_comments=True)))
    except ET.ParseError as exc:
        raise ValueError(f"the document is not well-formed XML: {exc}") from None
    if root.tag != "robot":
        raise ValueError(f"the document's root must be <robot>, got <{root.tag}>")
    robot = root.get("name", "robot")
    catalog = _catalog_name(document)
    macros = {m.name: m for m in (_macro(el) for el in root if el.tag == _XACRO + "macro")}
    calls = [_call(el, macros) for el in root if isinstance(el.tag, str) and el.tag.startswith(_XACRO)
             and el.tag not in (_XACRO + "macro", _XACRO + "property")]
    if not calls or calls[0].macro.kind != "base_mount":
        raise ValueError("the document must build the robot with macro calls, a base mount first")
    frames = _frames(root, calls)
    payload = _payload(root)
    by_name = {c.name: c for c in calls}
    modules = [c for c in calls if c.macro.kind == "module"]
    attachments = [c for c in calls if c.macro.kind == "attachment"]
    joint_of = {c.name: c.args["joint"] for c in modules}
    # The attachment whose face is the end effector.
    tool = attachments[-1].name if attachments else ""

    heading = title or f"Assembly instructions: {robot}"
    parts_mass = sum(c.mass for c in calls)
    total = parts_mass + payload
    lines = [f"# {_md(heading)}", ""]
    source = f" from catalog `{catalog}`" if catalog else ""
    lines += [
        f"Robot `{robot}`{source}: {len(modules)} joints, {len(calls)} parts, total mass {total:.3f} kg"
        + (f" with a {payload:.3f} kg payload." if payload > 0.0 else "."),
        "Build in the order of the steps. Every step names the part instance as in the URDF and its "
        "catalog part. Positions are in the world frame (z up) in m, at the zero posture: every joint "
        "at 0 deg, the posture in which to fasten the parts.",
        "",
        "## Parts list",
        "",
        "| count | part | kind | description | mass [kg] |",
        "|---:|---|---|---|---:|",
    ]
    groups: dict[tuple[str, str], list[_Call]] = {}
    for c in calls:
        groups.setdefault((c.macro.kind, c.macro.catalog_id), []).append(c)
    for (kind, ident), members in groups.items():
        description = members[0].macro.description
        lengths = [c.length for c in members if c.length is not None]
        if lengths:
            description += f" (link lengths: {', '.join(_mm(v) for v in lengths)})"
        lines.append(f"| {len(members)} | `{ident}` | {_KIND_NAMES.get(kind, kind)} | {_md(description)} | "
                     f"{sum(c.mass for c in members):.3f} |")
    if payload > 0.0:
        lines.append(f"| 1 | payload | payload | point mass on the end effector | {payload:.3f} |")
    lines += ["", f"**Total mass: {total:.3f} kg** (parts {parts_mass:.3f} kg"
              + (f", payload {payload:.3f} kg)" if payload > 0.0 else ", no payload)"), "", "## Steps", ""]

    step = 0
    for c in calls:
        step += 1
        kind, ident = c.macro.kind, c.macro.catalog_id
        if kind == "base_mount":
            xyz = _floats(c.args.get("xyz", "0 0 0"))
            lines.append(f"{step}. **Base mount** `{ident}` ({_md(c.macro.description)}): fix it with its origin at "
                         f"{_xyz(xyz)} m in the world, level and square to the world axes. Mass {c.mass:.3f} kg.")
        elif kind == "module":
            joint = c.args["joint"]
            parent = c.args["parent"]
            axis = frames.axes[joint]
            text = f"{step}. **Module** `{c.name}` (`{ident}`), joint `{joint}`: "
            if by_name[parent].macro.kind == "base_mount":
                text += f"mount it on the base mount `{by_name[parent].macro.catalog_id}` as the base mount holds it"
            else:
                placement = c.args.get("placement", "")
                meaning = _placement_text(_floats(c.args.get("placement_rpy", "") or "0 0 0"))
                named = f"placement `{placement}`" if placement else "its only placement"
                text += (f"mount it on the face of `{parent}` with {named} "
                         f"(connection `{c.args.get('connection', '')}`): {meaning}")
            text += (f". At the zero posture `{joint}` turns about world {_direction(axis, '')} "
                     f"({_joint_kind(axis)}). Mass {c.mass:.3f} kg.")
            lines.append(text)
        else:
            module = c.args["parent"]
            joint = joint_of.get(module, "")
            mount = c.args.get("mount", "")
            where = _mount_text(frames.z_axis(c.name), frames.axes.get(joint))
            text = (f"{step}. **Attachment** `{c.name}` (`{ident}`): fix it on mount `{mount}` of `{module}` "
                    f"({where}); it turns with `{joint}`.")
            if c.length is not None:
                text += f" Link length {_mm(c.length)}."
            if c.name == tool:
                text += " Its face is the end effector."
            text += f" Mass {c.mass:.3f} kg."
            lines.append(text)
    if payload > 0.0:
        step += 1
        where = f" (at {_xyz(frames.origin('end_effector'))} m at the zero posture)" if "end_effector" in frames.T else ""
        lines.append(f"{step}. **Payload** {payload:.3f} kg: fix it on the end effector, the face of `{tool}`{where}.")

    lines += ["", "## Joints", "",
              "| joint | module | axis in world at zero posture | kind | position [m] | limits [deg] | rated torque [N m] |",
              "|---|---|---|---|---|---|---:|"]
    for c in modules:
        joint = c.args["joint"]
        spec = next((j for j in c.joints if j["type"] == "revolute"), None)
        limits, effort = "-", "-"
        if spec is not None and spec["limit"] is not None:
            lower, upper, eff = spec["limit"]
            limits, effort = f"{np.degrees(lower):.0f} .. {np.degrees(upper):.0f}", f"{eff:g}"
        axis = frames.axes[joint]
        lines.append(f"| `{joint}` | `{c.name}` | {_vec(axis)} | {_joint_kind(axis)} | "
                     f"{_xyz(frames.origin(c.name + '_shaft'))} | {limits} | {effort} |")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- reading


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
    joints = [j for j in el if j.tag == "joint"]
    return _Macro(name, props["catalog_id"], props["catalog_kind"], props.get("catalog_description", ""), joints)


def _call(el: ET.Element, macros: dict[str, _Macro]) -> _Call:
    name = el.tag[len(_XACRO):]
    if name not in macros:
        raise ValueError(f"call of an undefined macro {name!r}")
    # xacro's escape: "$${" and "$$(" stand for "${" and "$(" (see xacro_document).
    args = {k: re.sub(r"\$(\$+)(?=[{(])", r"\1", v) for k, v in el.attrib.items()}
    call = _Call(macros[name], args)
    if "name" not in call.args:
        raise ValueError(f"a call of {name!r} lacks its name")
    for j in call.macro.joints:
        sub = lambda text: _substitute(text, call.args, name)  # noqa: E731
        origin, axis, limit = j.find("origin"), j.find("axis"), j.find("limit")
        call.joints.append({
            "name": sub(j.get("name", "")),
            "type": j.get("type", ""),
            "parent": sub(j.find("parent").get("link")),
            "child": sub(j.find("child").get("link")),
            "xyz": _floats(sub(origin.get("xyz", "0 0 0"))) if origin is not None else np.zeros(3),
            "rpy": _floats(sub(origin.get("rpy", "0 0 0"))) if origin is not None else np.zeros(3),
            "axis": _floats(sub(axis.get("xyz"))) if axis is not None else None,
            "limit": (np.array([float(sub(limit.get(k, "0"))) for k in ("lower", "upper", "effort")])
                      if limit is not None else None),
        })
    return call


def _substitute(text: str, args: dict[str, str], macro: str) -> str:
    """``${param}`` placeholders of a macro's joint replaced by the call's arguments."""
    def one(m: re.Match) -> str:
        key = m.group(1)
        if key not in args:
            raise ValueError(f"macro {macro!r}: a joint uses ${{{key}}}, which the call does not give")
        return args[key]

    return re.sub(r"\$\{(\w+)\}", one, text)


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


def _frames(root: ET.Element, calls: list[_Call]) -> _Frames:
    joints = [j for c in calls for j in c.joints]
    for el in root:  # the end effector and the payload, written outside the macros
        if el.tag == "joint":
            origin = el.find("origin")
            joints.append({"name": el.get("name"), "type": el.get("type"), "parent": el.find("parent").get("link"),
                           "child": el.find("child").get("link"), "xyz": _floats(origin.get("xyz", "0 0 0")),
                           "rpy": _floats(origin.get("rpy", "0 0 0")), "axis": None, "limit": None})
    T = {"world": np.eye(4)}
    axes: dict[str, np.ndarray] = {}
    pending = joints
    while pending:  # document order is already parent first; loop in case it is not
        rest = [j for j in pending if j["parent"] not in T]
        if len(rest) == len(pending):
            raise ValueError(f"link {rest[0]['parent']!r} is not connected to world")
        for j in pending:
            if j["parent"] in T:
                T[j["child"]] = T[j["parent"]] @ homogeneous(rotation_from_rpy(*j["rpy"]), j["xyz"])
                if j["type"] == "revolute" and j["axis"] is not None:
                    a = T[j["child"]][:3, :3] @ j["axis"]
                    axes[j["name"]] = a / np.linalg.norm(a)
        pending = rest
    return _Frames(T, axes)


# --------------------------------------------------------------------------- wording


def _floats(text: str) -> np.ndarray:
    return np.array([float(v) for v in text.split()]) if text.strip() else np.zeros(3)


def _clean(x: float) -> float:
    return 0.0 if abs(x) < 5e-10 else float(x)


def _xyz(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{_clean(x):.4g}" for x in v) + ")"


def _vec(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{_clean(x):.3g}" for x in v) + ")"


def _mm(length: float) -> str:
    return f"{length * 1000.0:.1f} mm"


def _md(text: str) -> str:
    """Text safe in a markdown table cell."""
    return " ".join(text.split()).replace("|", "\\|")


def _direction(v: np.ndarray, frame: str = "") -> str:
    """``+x`` etc. for an axis-aligned unit vector, else the vector; ``of the <frame>`` if named."""
    of = f" of the {frame}" if frame else ""
    for k, a in enumerate("xyz"):
        if abs(abs(v[k]) - 1.0) < _TOL:
            return f"{'+' if v[k] > 0 else '-'}{a}{of}"
    return f"{_vec(v)}{of}"


def _joint_kind(axis_world: np.ndarray) -> str:
    """yaw (vertical axis), pitch (horizontal) or tilted, at the zero posture."""
    vertical = abs(float(axis_world[2]))
    if vertical > 1.0 - _TOL:
        return "yaw: vertical axis"
    if vertical < _TOL:
        return "pitch: horizontal axis"
    return "tilted axis"


def _mount_text(z: np.ndarray, axis: np.ndarray | None) -> str:
    """Which way the attachment sits on the module's output, from its frame and the joint axis."""
    if axis is None:
        return "on the module's output"
    c = float(np.dot(z, axis))
    if c > 1.0 - _TOL:
        return "on the output's +axis side: the attachment points along the joint axis"
    if c < -1.0 + _TOL:
        return "on the output's -axis side: the attachment points against the joint axis"
    if abs(c) < _TOL:
        return "centred on the joint axis: the attachment points across the axis"
    return f"the attachment at {np.degrees(np.arccos(np.clip(c, -1, 1))):.0f} deg to the joint axis"


def _placement_text(rpy: np.ndarray) -> str:
    """What a placement (the module's frame in the face frame) means for the hands."""
    R = rotation_from_rpy(*rpy)
    if np.allclose(R, np.eye(3), atol=_TOL):
        return "as it comes, not turned (0 deg)"
    if abs(R[2, 2] - 1.0) < _TOL:
        angle = np.degrees(np.arctan2(R[1, 0], R[0, 0])) % 360.0
        return f"turned {angle:.0f} deg about the face normal, counter-clockwise seen from the module's side"
    angle = np.degrees(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if np.linalg.norm(w) < _TOL:  # a half turn: the axis is the column of (R + I) / 2 that is not 0
        B = (R + np.eye(3)) / 2.0
        w = B[:, int(np.argmax(np.linalg.norm(B, axis=0)))]
    about = _vec(w / np.linalg.norm(w))
    axes = ", ".join(f"its {a} along {_direction(R[:, k])}" for k, a in enumerate("xyz"))
    return f"turned {angle:.0f} deg about {about} of the face frame: {axes} of the face"
