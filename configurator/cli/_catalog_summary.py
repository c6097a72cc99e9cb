"""The text ``configurator catalog check`` prints: what a catalog holds and how many robots it makes."""

from __future__ import annotations

import numpy as np

from grammar import Catalog, Grammar


def root_joint_kind(catalog: Catalog, base_id: str) -> str:
    """``yaw`` when a base mount puts the root joint's axis vertical, ``pitch`` when horizontal."""
    base = catalog.base_mount(base_id)
    module = catalog.module(base.module)
    R_base_joint = np.array(base.module_pose.rotation) @ np.array(module.joint.origin.rotation)
    axis_world = R_base_joint @ np.array(module.joint.axis)
    return joint_kind(axis_world)


def joint_kind(axis_world: np.ndarray) -> str:
    """Name a joint by its axis in the world at the zero posture: yaw, pitch or tilted."""
    vertical = abs(float(axis_world[2]))
    if vertical > 1.0 - 1e-6:
        return "yaw"
    if vertical < 1e-6:
        return "pitch"
    return "tilted"


def catalog_summary(catalog: Catalog, max_joints: int = 4) -> str:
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
        lines.append(f"  {b.id}: holds {b.module}, root joint {root_joint_kind(catalog, b.id)}")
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
