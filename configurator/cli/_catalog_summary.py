"""The text ``configurator catalog check`` prints: what a catalog holds and how many robots it makes."""

from __future__ import annotations

import numpy as np

from grammar import Catalog, Grammar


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
    lines += _prices(grammar, max_joints)
    return "\n".join(lines)


def _prices(grammar: Grammar, max_joints: int) -> list[str]:
    """The cheapest and dearest robot per joint count, or which parts lack a price."""
    from ..objectives._registry import price_range

    catalog = grammar.catalog
    unpriced = catalog.unpriced()
    if len(unpriced) == len(catalog.modules) + len(catalog.attachments) + len(catalog.base_mounts):
        return ["prices: none (price and max_price need a price on every part)"]
    if unpriced:
        return [f"prices: {len(unpriced)} parts unpriced, so price cannot be minimised or limited: {', '.join(unpriced)}"]
    lines = [f"prices [{catalog.currency}], cheapest .. dearest robot:"]
    for n in range(1, max_joints + 1):
        low, high = price_range(grammar, n)
        lines.append(f"  {n} {'joint' if n == 1 else 'joints'}: {low:.10g} .. {high:.10g}")
    return lines
