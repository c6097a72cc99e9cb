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
``${...}`` arguments substituted), chained from ``world``: no xacro run is needed (the reading is
:mod:`._document`). Lengths in the text are m for positions and mm for link lengths, masses kg,
angles degrees.

The text is laid out once per assembly: the documents of one assembly at other base positions
(:meth:`AssemblyDocument.at_base`) only fill in the title and the world positions again.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ._document import AssemblyDocument, _Call, _floats, read_document
from ._spatial import joint_kind, rotation_from_rpy

_KIND_NAMES = {"base_mount": "base mount", "module": "module", "attachment": "attachment"}
_TOL = 1e-6


def assembly_instructions(document: str | AssemblyDocument, title: str = "",
                          postures: Mapping[str, Mapping[str, float]] | None = None) -> str:
    """Markdown assembly instructions of the robot a xacro ``document`` describes (its text, or
    the document read by :func:`read_document`).

    A title, the parts list (count per catalog part with its description, the total mass with
    the payload), numbered steps (the base mount and where it goes, each module with the joint it
    carries, each attachment with its mount and link length, each module's placement on the
    attachment below it, the payload), and a table of the joints at the zero posture.
    ``postures`` (a posture's name -> joint name -> angle [rad], e.g. the posture that reaches
    each target) adds a table of their joint angles in degrees, one row per posture.

    Raises ValueError when ``document`` is not a configurator assembly document, or when a
    posture misses one of its joints.
    """
    doc = read_document(document) if isinstance(document, str) else document
    text = _render(doc, title)
    return text + _postures(doc, postures) if postures else text


def _postures(doc: AssemblyDocument, postures: Mapping[str, Mapping[str, float]]) -> str:
    joints = [c.args["joint"] for c in doc.calls if c.macro.kind == "module"]
    lines = ["", "## Postures", "",
             "The joint angles [deg] of each posture, from the zero posture (every joint at 0 deg; positive "
             "turns right-handed about the joint's axis in the table above).", "",
             "| posture | " + " | ".join(f"`{j}`" for j in joints) + " |", "|---|" + "---:|" * len(joints)]
    for name, angles in postures.items():
        missing = [j for j in joints if j not in angles]
        if missing:
            raise ValueError(f"posture {name!r} must give an angle of every joint ({', '.join(joints)}); "
                             f"it misses {', '.join(missing)}")
        lines.append(f"| {_md(name)} | " + " | ".join(f"{_clean(np.degrees(angles[j])):.2f}" for j in joints) + " |")
    return "\n".join(lines) + "\n"


#: Pieces of a layout: the title, the base position (see _layout).
_TITLE, _BASE = object(), object()


@dataclass(frozen=True)
class _Origin:
    """A piece of a layout: the world position of ``link`` at the zero posture."""

    link: str


def _render(doc: AssemblyDocument, title: str) -> str:
    if doc.memo.layout is None:
        doc.memo.layout = _layout(doc)
    heading = title or f"Assembly instructions: {doc.robot}"
    out = []
    for piece in doc.memo.layout:
        if isinstance(piece, str):
            out.append(piece)
        elif piece is _TITLE:
            out.append(_md(heading))
        elif piece is _BASE:
            out.append(_xyz(_floats(doc.calls[0].args.get("xyz", "0 0 0"))))
        else:
            out.append(_xyz(doc.frames.origin(piece.link)))
    return "".join(out)


def _layout(doc: AssemblyDocument) -> list[str | object]:
    """The text of :func:`_render` as pieces: text, and in place of what the title and the base
    position change, :data:`_TITLE`, :data:`_BASE` or an :class:`_Origin`: the world position of
    a link. Joint axes at the zero posture do not depend on the base position."""
    robot, catalog, calls, payload, frames = doc.robot, doc.catalog, doc.calls, doc.payload, doc.frames
    by_name = {c.name: c for c in calls}
    modules = [c for c in calls if c.macro.kind == "module"]
    attachments = [c for c in calls if c.macro.kind == "attachment"]
    joint_of = {c.name: c.args["joint"] for c in modules}
    # The attachment whose face is the end effector.
    tool = attachments[-1].name if attachments else ""

    parts_mass = sum(c.mass for c in calls)
    total = parts_mass + payload
    lines: list[str | tuple] = [("# ", _TITLE), ""]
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
            lines.append((f"{step}. **Base mount** `{ident}` ({_md(c.macro.description)}): fix it with its origin at ",
                          _BASE, f" m in the world, level and square to the world axes. Mass {c.mass:.3f} kg."))
        elif kind == "module":
            joint = c.args["joint"]
            parent = c.args["parent"]
            axis = frames.axes[joint]
            text = f"{step}. **Module** `{c.name}` (`{ident}`), joint `{joint}`: "
            if by_name[parent].macro.kind == "base_mount":
                text += f"mount it on the base mount `{by_name[parent].macro.catalog_id}` as the base mount holds it"
            else:
                placement = c.args.get("placement", "")
                meaning = _placement_text(c.args.get("placement_rpy", "") or "0 0 0")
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
        text = f"{step}. **Payload** {payload:.3f} kg: fix it on the end effector, the face of `{tool}`"
        lines.append((text, " (at ", _Origin("end_effector"), " m at the zero posture).") if "end_effector" in frames.T
                     else text + ".")

    lines += ["", "## Joints", "",
              "| joint | module | axis in world at zero posture | kind | position [m] | limits [deg] | rated torque [N m] |",
              "|---|---|---|---|---|---|---:|"]
    for c in modules:
        joint = c.args["joint"]
        spec = next((j for j in c.joints if j.type == "revolute"), None)
        limits, effort = "-", "-"
        if spec is not None and spec.limit is not None:
            lower, upper, eff = spec.limit
            limits, effort = f"{np.degrees(lower):.0f} .. {np.degrees(upper):.0f}", f"{eff:g}"
        axis = frames.axes[joint]
        lines.append((f"| `{joint}` | `{c.name}` | {_vec(axis)} | {_joint_kind(axis)} | ", _Origin(c.name + "_shaft"),
                      f" | {limits} | {effort} |"))
    pieces: list[str | object] = []
    for line in lines:
        pieces += line if isinstance(line, tuple) else [line]
        pieces.append("\n")
    return pieces


# --------------------------------------------------------------------------- wording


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


_KIND_TEXT = {"yaw": "yaw: vertical axis", "pitch": "pitch: horizontal axis", "tilted": "tilted axis"}


def _joint_kind(axis_world: np.ndarray) -> str:
    """The joint's kind (:func:`joint_kind`) as the instructions word it."""
    return _KIND_TEXT[joint_kind(axis_world, _TOL)]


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


@functools.lru_cache(maxsize=1024)
def _placement_text(rpy_text: str) -> str:
    """What a placement (the module's frame in the face frame, its rpy as text) means for the hands."""
    R = rotation_from_rpy(*_floats(rpy_text))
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
