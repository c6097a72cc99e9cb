"""Which collision pairs of a written URDF are checked, and how deep each may go, read from the
URDF's own tree (not from the project's assembly graph).

Parts are the URDF's links. A link without collision geometry that hangs off a revolute joint
(a module's shaft) belongs to the module carrying it, so the attachment on that shaft is directly
joined to the module. On the resulting tree of parts the pair rules of the project are:

- joined (adjacent) parts: not checked;
- two parts meeting at one joint (``A - M - C`` where ``C`` hangs off the joint of module ``M``):
  the catalog's ``joint_overlap`` [m];
- all others: 0.

The mounting surface stands in for the base mount's underside: a part may reach into it as deep
as into the base mount.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class PartTree:
    """parent[link]: the part a part hangs from (None for the root); turned[link]: it hangs off
    a revolute joint of its parent; base: the part fixed to ``world``."""

    parent: dict[str, str | None]
    turned: dict[str, bool]
    base: str

    def allowance(self, a: str, b: str, joint_overlap: float) -> float | None:
        """Allowed depth [m] of parts ``a`` and ``b``; None when they are not checked."""
        if a == b or self.parent.get(a) == b or self.parent.get(b) == a:
            return None
        for x, y in ((a, b), (b, a)):
            middle = self.parent.get(y)
            if middle is not None and self.turned.get(y) and self.parent.get(middle) == x:
                return joint_overlap
        return 0.0


def part_tree(urdf: Path) -> PartTree:
    """The part tree of a URDF file (see the module docstring)."""
    root = ET.parse(urdf).getroot()
    with_geometry = {link.get("name") for link in root.findall("link") if link.find("collision") is not None}
    joints = [(j.find("parent").get("link"), j.find("child").get("link"), j.get("type")) for j in root.findall("joint")]
    link_parent = {child: (parent, kind) for parent, child, kind in joints}
    owner: dict[str, str] = {}  # link -> the part it belongs to

    def part_of(link: str) -> str:
        if link not in owner:
            parent, kind = link_parent.get(link, (None, None))
            shaft = kind in ("revolute", "continuous") and link not in with_geometry
            owner[link] = part_of(parent) if shaft and parent is not None else link
        return owner[link]

    parent: dict[str, str | None] = {}
    turned: dict[str, bool] = {}
    base = ""
    for link in link_parent:
        p = part_of(link)
        if p != link:
            continue
        up, kind = link_parent[link]
        if up == "world":
            base = link
            parent[link] = None
            turned[link] = False
            continue
        parent[link] = part_of(up)
        # Hangs off a revolute joint when the link it is fixed to is a shaft (or it is the joint child).
        up_kind = link_parent.get(up, (None, None))[1]
        turned[link] = kind in ("revolute", "continuous") or (owner[up] != up and up_kind in ("revolute", "continuous"))
    return PartTree(parent, turned, base)
