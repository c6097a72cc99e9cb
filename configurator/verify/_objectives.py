"""verify's check of the objective registry: every measure a design of pareto.json reports (E_x,
E_tau, mass, price, joints) against its value re-derived from the URDF and the run's copies
(``Measure.of_urdf`` of :class:`~configurator.objectives._registry.Derived`), and every limit of
the task copy against the re-derived value. verify_design builds the Derived; this module judges.
"""

from __future__ import annotations

import math
from typing import Any

from ..objectives._registry import LIMITS, MEASURES, Derived
from ._copies import parts_price


def objective_problems(design: dict[str, Any], derived: Derived, limits: tuple[tuple[str, float], ...],
                       tolerance: float) -> list[str]:
    """Every measure of the registry pareto.json reports for the design, against its value re-derived
    from the URDF (``Measure.of_urdf``); every limit of the task copy (``limits``: (name, bound)),
    against the re-derived value."""
    out = []
    for m in MEASURES.values():
        if m.key in ("clearance", "joints") or not isinstance(design.get(m.key), (int, float)):
            continue  # the clearance has its own check below, the joint count its own
        value = m.of_urdf(derived)
        if not abs(value - design[m.key]) <= tolerance:
            unit = f" {m.unit}" if m.unit else ""
            out.append(f"{m.key} {design[m.key]:.9g}{unit} reported, {value:.9g}{unit} from the URDF")
    if derived.joints != design.get("joints", derived.joints):
        out.append(f"joints {design['joints']} reported, the URDF has {derived.joints} revolute joints")
    for name, bound in limits:
        limit = LIMITS[name]
        excess = limit.excess(MEASURES[limit.measure].of_urdf(derived), bound)
        if excess > tolerance:
            out.append(f"[limits] {name} = {bound:g}, but the URDF's design is {excess:.6g} beyond it")
    return out


def listed_price(catalog: Any, design: dict[str, Any], problems: list[str]) -> float:
    """The price of the design's parts list from the run's catalog copy (NaN without a list or prices)."""
    parts = design.get("parts")
    if parts is None or catalog is None:
        return math.nan
    return parts_price(catalog, parts, problems)
