"""Task files: where the end effector must go, where the base may stand, and the search budget.

The format is documented in ``examples/README.md``. Positions are metres in the world frame
(z up); orientations are written in degrees (``rpy_deg``) or as a tool axis direction.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grammar import Table, load_toml, resolve_catalog_path, rotation_from_rpy

from .._errors import TaskError
from ._target import Target


#: Samplers a task may choose: the project's TPE, the plain multivariate TPE before it, NSGA-II, random.
SAMPLERS = ("tpe", "tpe-plain", "nsga2", "random")


@dataclass(frozen=True, eq=False)
class Task:
    """A validated task.

    Attributes:
        name: run name (the default run folder is ``runs/<name>``).
        path: the task file.
        catalog_path: the catalog file it names.
        base_ranges: ((x_lo, x_hi), (y_lo, y_hi), (z_lo, z_hi)) of the base position [m].
        joints: joint counts to explore, all in one study.
        trials: trial budget of one run; seed: the run's random seed.
        payload: mass at the end effector [kg].
        within_rating: whether exceeding a module's rated torque makes a design infeasible.
        sampler: "tpe" (the paper's method, default), "nsga2" or "random".
        targets: the end-effector targets.
    """

    name: str
    path: Path
    catalog_path: Path
    base_ranges: tuple[tuple[float, float], ...]
    joints: tuple[int, ...]
    trials: int
    seed: int
    payload: float
    within_rating: bool
    targets: tuple[Target, ...]
    sampler: str = "tpe"


def load_task(path: str | Path) -> Task:
    """Read and validate a task file; raises :class:`TaskError` naming file, key and the rule."""
    path = Path(path)
    root = Table(load_toml(path, TaskError), str(path), "", TaskError)
    root.allow_only(("name", "catalog", "description", "base", "search", "payload", "targets"))
    name = root.string("name")
    if "/" in name or name.startswith("."):
        raise root.fail("name", f"must be a plain folder name (no '/', not starting with '.'), got {name!r}")
    catalog_path = resolve_catalog_path(root.string("catalog"), relative_to=path.parent)
    if not catalog_path.is_file():
        raise root.fail(
            "catalog",
            f"must name a catalog under catalogs/ or a catalog file; {catalog_path} does not exist",
        )

    base = root.table("base")
    base.allow_only(("x", "y", "z"))
    base_ranges = tuple(base.range(axis) for axis in ("x", "y", "z"))

    search = root.table("search")
    search.allow_only(("joints", "trials", "seed", "within_rating", "sampler"))
    joints = search.require("joints")
    if not isinstance(joints, list) or not joints:
        raise search.fail("joints", f"must be a non-empty list of joint counts, e.g. [2, 3], got {joints!r}")
    joint_counts = tuple(sorted({search.check_integer("joints", n, low=1) for n in joints}))
    trials = search.integer("trials", low=1)
    seed = search.integer("seed", default=0, low=0)
    within_rating = search.data.get("within_rating", False)
    if not isinstance(within_rating, bool):
        raise search.fail("within_rating", f"must be true or false, got {within_rating!r}")
    sampler = search.choice("sampler", SAMPLERS, default="tpe")

    payload = 0.0
    if root.has("payload"):
        p = root.table("payload")
        p.allow_only(("mass",))
        payload = p.number("mass", low=0.0)

    targets = tuple(_target(t) for t in root.tables("targets", id_key="name"))
    if not targets:
        raise root.fail("targets", "at least one [[targets]] entry with a position is required")
    return Task(name, path, catalog_path, base_ranges, joint_counts, trials, seed, payload, within_rating, targets,
                sampler)


def _target(t: Table) -> Target:
    t.allow_only(("name", "position", "rpy_deg", "axis"))
    position = np.array(t.vector("position"))
    if t.has("rpy_deg") and t.has("axis"):
        raise t.fail("axis", "give rpy_deg (a full orientation) or axis (a tool direction), not both")
    rotation = rotation_from_rpy(*np.radians(t.vector("rpy_deg"))) if t.has("rpy_deg") else None
    axis = None
    if t.has("axis"):
        axis = np.array(t.vector("axis"))
        norm = float(np.linalg.norm(axis))
        if norm < 1e-9:
            raise t.fail("axis", f"must be a non-zero direction, got {axis.tolist()}")
        axis = axis / norm
    return Target(position, rotation, axis)


def with_overrides(
    task: Task,
    *,
    trials: int | None = None,
    seed: int | None = None,
    joints: str | None = None,
    sampler: str | None = None,
) -> Task:
    """The task with command-line overrides applied (``joints`` as written: ``"2,3"``)."""
    from dataclasses import replace

    where = "command line"
    if trials is not None:
        if trials < 1:
            raise TaskError(where, "", "--trials", f"must be >= 1, got {trials}")
        task = replace(task, trials=trials)
    if seed is not None:
        if seed < 0:
            raise TaskError(where, "", "--seed", f"must be >= 0, got {seed}")
        task = replace(task, seed=seed)
    if sampler is not None:
        if sampler not in SAMPLERS:
            raise TaskError(where, "", "--sampler", f"must be one of {', '.join(SAMPLERS)}, got {sampler!r}")
        task = replace(task, sampler=sampler)
    if joints is not None:
        try:
            counts = tuple(sorted({int(n) for n in joints.split(",")}))
        except ValueError:
            raise TaskError(where, "", "--joints", f"must be joint counts separated by commas, e.g. 2,3; got {joints!r}") from None
        if not counts or min(counts) < 1:
            raise TaskError(where, "", "--joints", f"joint counts must be >= 1, got {joints!r}")
        task = replace(task, joints=counts)
    return task

