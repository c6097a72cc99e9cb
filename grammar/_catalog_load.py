"""Loading and validating catalog TOML into the entries of :mod:`grammar._catalog`.

Every rule names the file, the entry and the key it found broken, and what is allowed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ._catalog import (
    CATALOG_DIR,
    Attachment,
    BaseMount,
    Box,
    Catalog,
    Connection,
    JointSpec,
    Module,
    Pose,
)
from ._spatial import is_proper_rotation, rotation_from_rpy
from ._toml import Table, check_name, load_toml, unique_ids

_POSE_KEYS = ("xyz", "xyz_per_length", "rpy_deg", "quarter_turns", "matrix", "name")
_PART_KEYS = ("id", "description", "boxes", "mass", "density", "com", "inertia", "price")


def resolve_catalog_path(name_or_path: str | Path, relative_to: Path | None = None) -> Path:
    """A catalog named ``name`` under ``catalogs/``, or a path (relative to ``relative_to``)."""
    text = str(name_or_path)
    candidate = Path(text)
    if candidate.suffix != ".toml" and "/" not in text:
        return CATALOG_DIR / f"{text}.toml"
    if not candidate.is_absolute() and relative_to is not None:
        local = relative_to / candidate
        if local.exists() or not candidate.exists():
            return local
    return candidate


def load_catalog(path: str | Path) -> Catalog:
    """Read and validate a catalog file; raises :class:`CatalogError` naming file, entry and key."""
    path = Path(path)
    root = Table(load_toml(path), str(path), "")
    root.allow_only(("catalog", "placement_sets", "modules", "attachments", "base_mounts", "connections"))
    header = root.table("catalog", default={})
    header.allow_only(("name", "description", "joint_overlap", "currency"))
    sets = _placement_sets(root)

    module_tables = root.tables("modules")
    attachment_tables = root.tables("attachments")
    base_tables = root.tables("base_mounts")
    for tables, what in ((module_tables, "module"), (attachment_tables, "attachment"), (base_tables, "base mount")):
        unique_ids(tables, what)
    if not module_tables:
        raise root.fail("modules", "a catalog needs at least one [[modules]] entry")
    if not base_tables:
        raise root.fail("base_mounts", "a catalog needs at least one [[base_mounts]] entry")

    modules = tuple(_module(t) for t in module_tables)
    attachments = tuple(_attachment(t) for t in attachment_tables)
    module_ids = [m.id for m in modules]
    base_mounts = tuple(_base_mount(t, module_ids) for t in base_tables)
    connections = _connections(root, modules, attachments, sets)
    if not connections:
        raise root.fail("connections", "a catalog needs at least one [[connections]] entry")
    currency = _currency(header, modules + attachments + base_mounts)
    return Catalog(
        name=header.string("name", default=path.stem),
        path=str(path),
        description=str(header.data.get("description", "")),
        modules=modules,
        attachments=attachments,
        base_mounts=base_mounts,
        connections=connections,
        joint_overlap=header.number("joint_overlap", default=0.0, low=0.0),
        currency=currency,
    )


def _currency(header: Table, parts: tuple[Any, ...]) -> str:
    """``[catalog] currency``: required once any part has a ``price`` (what the numbers are in)."""
    currency = header.string("currency") if header.has("currency") else ""
    if any(p.price is not None for p in parts) and not currency:
        raise header.fail("currency", "is required when a part has a price (e.g. currency = \"EUR\")")
    return currency


def _pose(t: Table, *, growing: bool = False) -> Pose:
    t.allow_only(_POSE_KEYS if growing else tuple(k for k in _POSE_KEYS if k != "xyz_per_length"))
    given = [k for k in ("rpy_deg", "quarter_turns", "matrix") if t.has(k)]
    if len(given) > 1:
        raise t.fail(given[1], f"give one rotation, rpy_deg, quarter_turns or matrix; got {', '.join(given)}")
    if t.has("rpy_deg"):
        R = rotation_from_rpy(*np.radians(t.vector("rpy_deg")))
    elif t.has("quarter_turns"):
        turns = t.data["quarter_turns"]
        if not isinstance(turns, list) or len(turns) != 3 or not all(isinstance(n, int) and not isinstance(n, bool) for n in turns):
            raise t.fail("quarter_turns", f"must be 3 whole numbers [about x, about y, about z], got {turns!r}")
        R = rotation_from_rpy(*(np.pi / 2 * np.array(turns)))
    elif t.has("matrix"):
        rows = t.data["matrix"]
        if not isinstance(rows, list) or len(rows) != 3:
            raise t.fail("matrix", f"must be 3 rows of 3 numbers, got {rows!r}")
        R = np.array([Table({"row": r}, t.path, t.entry, t.error).vector("row") for r in rows])
        if not is_proper_rotation(R):
            raise t.fail(
                "matrix",
                f"must be a proper rotation (orthonormal, det = +1), got det={np.linalg.det(R):.6g}",
            )
    else:
        R = np.eye(3)
    return Pose(
        xyz=t.vector("xyz", (0.0, 0.0, 0.0)),
        rotation=tuple(map(tuple, R)),
        xyz_per_length=t.vector("xyz_per_length", (0.0, 0.0, 0.0)),
    )


def _placement_sets(root: Table) -> dict[str, list[Table]]:
    sets = root.table("placement_sets", default={})
    out = {}
    for name, items in sets.data.items():
        if not isinstance(items, list) or not items or not all(isinstance(i, dict) for i in items):
            raise sets.fail(name, "must be a non-empty list of poses ({xyz = ..., rpy_deg = ...})")
        out[name] = [Table(item, root.path, f"placement_sets.{name}[{k}]") for k, item in enumerate(items)]
    return out


def _boxes(t: Table) -> tuple[Box, ...]:
    raw = t.data.get("boxes", [])
    if not isinstance(raw, list):
        raise t.fail("boxes", f"must be a list of boxes, got {raw!r}")
    boxes = []
    for index, item in enumerate(raw):
        b = Table(item, t.path, f"{t.entry}.boxes[{index}]", t.error)
        b.allow_only(("size", "xyz", "size_per_length", "xyz_per_length"))
        size = b.vector("size")
        growth = b.vector("size_per_length", (0.0, 0.0, 0.0))
        if min(size) < 0.0 or min(growth) < 0.0:
            raise b.fail("size", f"edge lengths must be >= 0, got size {list(size)}, size_per_length {list(growth)}")
        # A box with no volume weighs nothing and collides with nothing: surely a typo.
        flat = [axis for axis, (edge, grows) in zip("xyz", zip(size, growth)) if edge <= 0.0 and grows <= 0.0]
        if flat:
            raise b.fail("size", f"every edge must be > 0 m or grow with size_per_length; edge {', '.join(flat)} "
                                 f"is 0 in size {list(size)}")
        boxes.append(Box(size, b.vector("xyz", (0.0, 0.0, 0.0)), growth, b.vector("xyz_per_length", (0.0, 0.0, 0.0))))
    return tuple(boxes)


def _part_fields(t: Table) -> dict[str, Any]:
    boxes = _boxes(t)
    if t.has("mass") and t.has("density"):
        raise t.fail("density", "give mass or density, not both")
    mass = t.number("mass", low=0.0, low_open=True) if t.has("mass") else None
    density = t.number("density", low=0.0, low_open=True) if t.has("density") else None
    if boxes and mass is None and density is None:
        raise t.fail("mass", "is required for a part with boxes (or give density [kg/m^3])")
    if density is not None and not boxes:
        raise t.fail("density", "needs boxes to give a volume")
    inertia = None
    if t.has("inertia"):
        inertia = t.vector("inertia", n=6)
        ixx, iyy, izz, ixy, ixz, iyz = inertia
        matrix = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        if np.linalg.eigvalsh(matrix).min() < 0.0:
            raise t.fail("inertia", f"must be positive semi-definite [ixx, iyy, izz, ixy, ixz, iyz], got {list(inertia)}")
    return dict(
        id=t.string("id"),
        description=str(t.data.get("description", "")),
        boxes=boxes,
        mass=mass,
        density=density,
        com=t.vector("com") if t.has("com") else None,
        inertia=inertia,
        price=t.number("price", low=0.0) if t.has("price") else None,
    )


def _module(t: Table) -> Module:
    t.allow_only(_PART_KEYS + ("joint", "mounts"))
    j = t.table("joint")
    j.allow_only(_POSE_KEYS[:-1] + ("axis", "lower_deg", "upper_deg", "rated_torque"))
    axis = np.array(j.vector("axis"))
    if np.linalg.norm(axis) < 1e-9:
        raise j.fail("axis", f"must be a non-zero vector, got {axis.tolist()}")
    lower, upper = j.number("lower_deg"), j.number("upper_deg")
    if lower >= upper:
        raise j.fail("lower_deg", f"lower_deg < upper_deg must hold, got lower_deg={lower:g}, upper_deg={upper:g}")
    origin = _pose(Table({k: v for k, v in j.data.items() if k in _POSE_KEYS}, t.path, j.entry))
    spec = JointSpec(
        origin=origin,
        axis=tuple(axis / np.linalg.norm(axis)),
        lower=float(np.radians(lower)),
        upper=float(np.radians(upper)),
        rated_torque=j.number("rated_torque", low=0.0, low_open=True),
    )
    mounts_table = t.table("mounts")
    if not mounts_table.data:
        raise t.fail("mounts", "a module needs at least one mount for attachments")
    mounts = tuple(
        (check_name(mounts_table, name, name), _pose(mounts_table.table(name, entry=f"{t.entry}.mounts.{name}")))
        for name in mounts_table.data
    )
    return Module(**_part_fields(t), joint=spec, mounts=mounts)


def _attachment(t: Table) -> Attachment:
    t.allow_only(_PART_KEYS + ("face", "length"))
    length = None
    if t.has("length"):
        lt = t.table("length")
        lt.allow_only(("min", "max"))
        low, high = lt.number("min", low=0.0, low_open=True), lt.number("max")
        if low >= high:
            raise lt.fail("min", f"min < max must hold, got min={low:g}, max={high:g}")
        length = (low, high)
    return Attachment(**_part_fields(t), face=_pose(t.table("face"), growing=True), length=length)


def _base_mount(t: Table, module_ids: list[str]) -> BaseMount:
    t.allow_only(_PART_KEYS + ("module", "module_pose"))
    default = module_ids[0] if len(module_ids) == 1 else None
    module = t.data.get("module", default)
    if module not in module_ids:
        raise t.fail("module", f"must name a module, one of {', '.join(module_ids)}; got {module!r}")
    return BaseMount(**_part_fields(t), module=module, module_pose=_pose(t.table("module_pose", default={})))


def _connections(
    root: Table, modules: tuple[Module, ...], attachments: tuple[Attachment, ...], sets: dict[str, list[Table]]
) -> tuple[Connection, ...]:
    attachment_ids = [a.id for a in attachments]
    module_ids = [m.id for m in modules]
    mount_names = sorted({name for m in modules for name, _ in m.mounts})
    out: list[Connection] = []
    seen: set[str] = set()
    for t in root.tables("connections"):
        t.allow_only(("id", "attachment", "mounts", "next", "next_module", "description"))
        ident = check_name(t, "id", t.string("id"))
        attachment = t.string("attachment")
        if attachment not in attachment_ids:
            raise t.fail("attachment", f"must name an attachment, one of {', '.join(attachment_ids)}; got {attachment!r}")
        mounts = t.require("mounts")
        if not isinstance(mounts, list) or not mounts or not all(isinstance(m, str) for m in mounts):
            raise t.fail("mounts", f"must be a non-empty list of mount names, got {mounts!r}")
        for m in mounts:
            if m not in mount_names:
                raise t.fail("mounts", f"must name module mounts, each one of {', '.join(mount_names)}; got {m!r}")
        default_module = module_ids[0] if len(module_ids) == 1 else None
        next_module = t.data.get("next_module", default_module)
        if next_module not in module_ids:
            raise t.fail("next_module", f"must name a module, one of {', '.join(module_ids)}; got {next_module!r}")
        placements = _placements(t, sets)
        for mount in mounts:
            for name, pose in placements:
                cid = ident if len(mounts) == 1 and len(placements) == 1 else f"{ident}/{mount}/{name}"
                if cid in seen:
                    raise t.fail("id", f"duplicate connection id {cid!r}; ids must be unique")
                seen.add(cid)
                out.append(Connection(cid, attachment, mount, next_module, pose, name, ident))
    return tuple(out)


def _placements(t: Table, sets: dict[str, list[Table]]) -> list[tuple[str, Pose]]:
    raw = t.require("next")
    if isinstance(raw, str):
        if raw not in sets:
            known = ", ".join(sets) or "(none defined)"
            raise t.fail("next", f"must name a placement set, one of {known}; got {raw!r}")
        items = sets[raw]
    elif isinstance(raw, list) and raw and all(isinstance(i, dict) for i in raw):
        items = [Table(i, t.path, f"{t.entry}.next[{k}]") for k, i in enumerate(raw)]
    else:
        raise t.fail("next", f"must be a list of poses or the name of a placement set, got {raw!r}")
    out = []
    for k, item in enumerate(items):
        name = item.data.get("name", f"p{k}")
        if not isinstance(name, str):
            raise item.fail("name", f"must be a non-empty string, got {name!r}")
        check_name(item, "name", name)
        out.append((name, _pose(item)))
    if len({n for n, _ in out}) != len(out):
        raise t.fail("next", "placement names must be unique")
    return out
