"""What a catalog holds and how many robots it makes: the text ``configurator catalog check`` prints."""

from __future__ import annotations

import numpy as np

from ._catalog import Catalog
from ._grammar import Grammar


def catalog_summary(catalog: Catalog, max_joints: int = 4) -> str:
    """A few lines per part kind and the number of derivations for 1 .. ``max_joints`` joints."""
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
