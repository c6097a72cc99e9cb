"""What a run's task says, read from the run folder's own copies (``task.json``, ``catalog.toml``),
and the checks of ``pareto.json`` against it.

``pareto.json`` repeats the world a design was judged in (the environment, each design's surface
height, the targets' positions); none of that is believed. The surface rule, the obstacles, the
targets, the payload, the base box, the joint limits and rated torques come from the task and
catalog copies, and every repetition in ``pareto.json`` (or in a URDF) must agree with them.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from grammar import AT_BASE, Catalog, Environment

from ..task._task import Task

TOLERANCE = 1e-6  #: [m], [N m], [rad], [kg]: the largest disagreement that passes


@dataclass(frozen=True)
class Reference:
    """The run's task and catalog, as their copies in the run folder say."""

    task: Task
    catalog: Catalog

    @property
    def environment(self) -> Environment:
        return self.task.environment


def read_reference(run_dir: Path) -> Reference:
    """The task and catalog copies of a run folder (:class:`ConfiguratorError` when missing)."""
    import json

    from .._errors import ConfiguratorError
    from ..results._task_copy import read_task_copy

    try:
        task, _ = read_task_copy(run_dir)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ConfiguratorError(f"{run_dir}: task.json or run.json does not parse ({exc}); the run folder's "
                                "task copy is damaged: run configurator solve TASK --out again") from None
    return Reference(task, task.catalog)


def _near(a: Any, b: Any) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= TOLERANCE))


def _rounded(values: Any) -> Any:
    try:
        return np.round(np.asarray(values, float), 6).tolist()
    except (TypeError, ValueError):
        return values


def front_problems(front: dict[str, Any], ref: Reference) -> list[str]:
    """What ``pareto.json`` says about the whole run that the task or catalog copy contradicts."""
    problems = []
    if front.get("task") != ref.task.name:
        problems.append(f"task {front.get('task')!r} in pareto.json, {ref.task.name!r} in task.json")
    overlap = front.get("joint_overlap", 0.0)
    if not isinstance(overlap, (int, float)) or abs(overlap - ref.catalog.joint_overlap) > TOLERANCE:
        problems.append(f"joint_overlap {overlap!r} m in pareto.json, {ref.catalog.joint_overlap:g} m in catalog.toml")
    env = front.get("environment")
    env = env if isinstance(env, dict) else {}
    surface = ref.environment.surface
    written = env.get("surface")
    same = written == surface if isinstance(surface, (str, type(None))) else (
        isinstance(written, (int, float)) and not isinstance(written, bool) and abs(written - surface) <= TOLERANCE)
    if not same:
        problems.append(f"environment surface {written!r} in pareto.json, {surface!r} in task.json")
    written_obstacles = env.get("obstacles")
    obstacles = {str(o.get("name")): o for o in (written_obstacles if isinstance(written_obstacles, list) else [])
                 if isinstance(o, dict)}
    for o in ref.environment.obstacles:
        w = obstacles.pop(o.name, None)
        if w is None:
            problems.append(f"obstacle {o.name!r} of task.json is missing from pareto.json")
        elif not (_near(w.get("size"), o.size) and _near(w.get("position"), o.T_world_box[:3, 3])
                  and _near(w.get("rotation"), o.T_world_box[:3, :3])):
            problems.append(f"obstacle {o.name!r}: size {_rounded(w.get('size'))}, position {_rounded(w.get('position'))} "
                            f"in pareto.json, size {_rounded(o.size)}, position {_rounded(o.T_world_box[:3, 3])} m in task.json")
    for name in obstacles:
        problems.append(f"obstacle {name!r} of pareto.json is not in task.json")
    return problems


def design_problems(design: dict[str, Any], urdf: Path, ref: Reference, T_world_base: np.ndarray,
                    limits: dict[str, tuple[float, float, float]]) -> list[str]:
    """What one design of ``pareto.json`` and its URDF say that the task or catalog copy contradicts:
    the targets, the payload, the base inside the task's box, the joints' limits and ratings
    (``limits[joint] = (lower [rad], upper [rad], effort [N m])`` as the URDF has them)."""
    problems = []
    targets = design["targets"]
    if len(targets) != len(ref.task.targets):
        problems.append(f"{len(targets)} targets in pareto.json, {len(ref.task.targets)} in task.json")
    for k, (written, target) in enumerate(zip(targets, ref.task.targets)):
        if not _near(written["position"], target.position):
            problems.append(f"target {k}: position {_rounded(written['position'])} in pareto.json, "
                            f"{_rounded(target.position)} m in task.json")
    payload = urdf_payload(urdf)
    if abs(payload - ref.task.payload) > TOLERANCE:
        problems.append(f"payload {payload:g} kg in the URDF, {ref.task.payload:g} kg in task.json")
    p = T_world_base[:3, 3]
    for axis, value, (low, high) in zip("xyz", p, ref.task.base_ranges):
        if not low - TOLERANCE <= value <= high + TOLERANCE:
            problems.append(f"base {axis} = {value:.6g} m, outside task.json's [base] {axis} = [{low:g}, {high:g}]")
    modules = design_modules(design, ref.catalog)
    for i, module in enumerate(modules, start=1):
        got = limits.get(f"joint_{i}")
        j = module.joint if module is not None else None
        if got is None or j is None:
            problems.append(f"joint_{i}: no such joint in the URDF or no such module in catalog.toml")
        elif not _near(got, (j.lower, j.upper, j.rated_torque)):
            problems.append(f"joint_{i}: limits {np.round(got, 6).tolist()} in the URDF, module {module.id!r} of "
                            f"catalog.toml says [{j.lower:.6g}, {j.upper:.6g}] rad, {j.rated_torque:g} N m")
    if ref.task.within_rating and not design.get("within_rating", True):
        problems.append("beyond its rated torque, but task.json makes the rating a constraint")
    return problems


def design_modules(design: dict[str, Any], catalog: Catalog) -> list[Any]:
    """The module carrying each joint of a design, from its base mount and connections in the catalog
    (None where the catalog has no such entry)."""
    spec = design["design"]
    try:
        out = [catalog.module(catalog.base_mount(spec["base"]).module)]
    except KeyError:
        return [None] * int(design["joints"])
    for link in spec["links"][: int(design["joints"]) - 1]:
        try:
            out.append(catalog.module(catalog.connection(link).next_module))
        except KeyError:
            out.append(None)
    return out


def urdf_payload(urdf: Path) -> float:
    """The mass [kg] of the URDF's ``payload`` link (0 without one)."""
    for link in ET.parse(urdf).getroot().findall("link"):
        if link.get("name") == "payload":
            mass = link.find("inertial/mass")
            return float(mass.get("value")) if mass is not None else 0.0
    return 0.0


def surface_height(ref: Reference, base_boxes: list[tuple[np.ndarray, np.ndarray]], T_world_base: np.ndarray) -> float | None:
    """World z [m] of the mounting surface by the task's rule: none, a fixed height, or the lowest
    point of the base mount's boxes (``(half extents [m], T_world_box)`` from the URDF), or the base
    origin when the base mount has no geometry."""
    surface = ref.environment.surface
    if surface is None:
        return None
    if surface != AT_BASE:
        return float(surface)
    lows = [T[2, 3] - float(np.abs(T[2, :3]) @ half) for half, T in base_boxes]
    return float(min(lows)) if lows else float(T_world_base[2, 3])


def surface_problem(reported: Any, expected: float | None) -> str | None:
    """A line when ``pareto.json``'s ``surface_z`` differs from the task's rule."""
    if expected is None and reported is None:
        return None
    if expected is not None and isinstance(reported, (int, float)) and math.isfinite(reported) \
            and abs(reported - expected) <= TOLERANCE:
        return None
    said = "none" if expected is None else f"{expected:.6g} m"
    return f"surface_z {reported!r} in pareto.json, the task's surface rule gives {said}"
