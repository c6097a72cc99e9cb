"""What the objective checks of ``configurator verify`` take from the run's catalog copy
(:mod:`._reference` reads it): a parts list's price, and the check of a design's parts list
against its URDF.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path
from typing import Any

#: The generator's first comment in a URDF: the catalog, the base mount and the connections.
_HEADER = re.compile(r"configurator assembly from catalog (\S+): base (\S+); links ([^;]*); lengths")


def parts_price(catalog: Any, parts: list[dict[str, Any]], problems: list[str]) -> float:
    """The parts list priced from the catalog copy; NaN (and a problem) for a part it lacks, NaN
    for a part without a price."""
    lookup = {"module": catalog.module, "attachment": catalog.attachment, "base_mount": catalog.base_mount}
    total = 0.0
    for entry in parts:
        try:
            price = lookup[entry["kind"]](entry["part"]).price
        except (KeyError, ValueError):
            problems.append(f"parts: {entry.get('kind')} {entry.get('part')!r} is not in the catalog copy")
            return math.nan
        if price is None:
            return math.nan
        total += int(entry["count"]) * price
    return total


def parts_problems(urdf: Path, parts: list[dict[str, Any]], catalog: Any) -> list[str]:
    """The parts list against the URDF: its header names the base mount and each connection, the
    catalog copy says which attachment and module each brings; the revolute joints count the
    modules and the ``attachment_<k>`` links the attachments."""
    text = urdf.read_text()
    root = ET.fromstring(text)
    listed = Counter({(p["kind"], p["part"]): int(p["count"]) for p in parts})
    problems = []
    revolute = sum(1 for j in root.findall("joint") if j.get("type") in ("revolute", "continuous"))
    attachments = sum(1 for link in root.findall("link") if re.fullmatch(r"attachment_\d+", link.get("name", "")))
    for kind, found in (("module", revolute), ("attachment", attachments), ("base_mount", 1)):
        count = sum(n for (k, _), n in listed.items() if k == kind)
        if count != found:
            problems.append(f"parts: {count} {kind} entries listed, the URDF has {found}")
    header = _HEADER.search(text)
    if catalog is None or header is None:
        return problems
    base = catalog.base_mount(header.group(2))
    expected = Counter({("base_mount", base.id): 1, ("module", base.module): 1})
    for link in header.group(3).split(", "):
        if "@" in link:  # the last link: "<attachment>@<mount>", the tool on its face
            expected[("attachment", link.split("@")[0])] += 1
            continue
        try:
            connection = catalog.connection(link)
        except (KeyError, ValueError):
            problems.append(f"parts: the URDF's connection {link!r} is not in the catalog copy")
            return problems
        expected[("attachment", connection.attachment)] += 1
        expected[("module", connection.next_module)] += 1
    if expected != listed:
        problems.append(f"parts: listed {dict(listed)}, the URDF is built of {dict(expected)}")
    return problems

