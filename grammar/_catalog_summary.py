"""What a catalog holds and how many robots it makes: the text ``configurator catalog check`` prints."""

from __future__ import annotations

import numpy as np

from ._catalog import Catalog
from ._errors import GrammarError
from ._grammar import Grammar
from ._limits import MAX_JOINTS


def catalog_summary(catalog: Catalog, max_joints: int = 4) -> str:
    """A few lines per part kind and the number of derivations for 1 .. ``max_joints`` joints
    (at most :data:`MAX_JOINTS`, the most a task may ask for)."""
    if isinstance(max_joints, bool) or not isinstance(max_joints, int) or not 1 <= max_joints <= MAX_JOINTS:
        raise GrammarError(f"joints to count (catalog check --joints): must be >= 1 and <= {MAX_JOINTS}, "
                           f"got {max_joints!r}")
    grammar = Grammar(catalog)
    lines = [f"catalog: {catalog.name} ({catalog.path})"]
    if catalog.description:
        lines.append(f"  {catalog.description}")
    lines.append(f"modules: {len(catalog.modules)}")
    for m in catalog.modules:
        j = m.joint
        lines.append(
            f"  {m.id}: mass {m.inertial().mass:.3f} kg, limits {np.degrees(j.lower):.0f}..{np.degrees(j.upper):.0f} deg,"
            f" rated {j.rated_torque:g} N m, mounts {', '.join(n for n, _ in m.mounts)}"
        )
    lines.append(f"attachments: {len(catalog.attachments)}")
    for a in catalog.attachments:
        if a.length is None:
            lines.append(f"  {a.id}: mass {a.inertial().mass:.3f} kg")
        else:
            low, high = a.length
            lines.append(
                f"  {a.id}: length {low:g}..{high:g} m, mass {a.inertial(low).mass:.3f}..{a.inertial(high).mass:.3f} kg"
            )
    lines.append(f"base mounts: {len(catalog.base_mounts)}")
    for b in catalog.base_mounts:
        lines.append(f"  {b.id}: holds {b.module}, root joint {catalog.root_joint_kind(b.id)}")
    lines.append(f"connections: {len(catalog.connections)}")
    lines.append(f"ends: {len(grammar.ends)}")
    lines.append("derivations:")
    for n in range(1, max_joints + 1):
        count = grammar.count(n)
        label = "joint" if n == 1 else "joints"
        if grammar.continuous:
            lines.append(f"  {n} {label}: continuous ({count} discrete skeletons, each with continuous link lengths)")
        else:
            lines.append(f"  {n} {label}: {count}")
    return "\n".join(lines)
