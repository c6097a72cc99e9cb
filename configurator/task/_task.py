"""Task files: where the end effector must go, where the base may stand, and the search budget.

The format is documented in ``examples/README.md``. Positions are metres in the world frame
(z up); orientations are written in degrees (``rpy_deg``) or as a tool axis direction.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from grammar import AT_BASE, SURFACE, Environment, Obstacle, Table, load_toml, resolve_catalog_path, rotation_from_rpy
from grammar._spatial import homogeneous

from .._errors import TaskError
from ._samplers import SAMPLERS  # the one tuple (cf.SAMPLERS); the command line's help reads it too
from ._target import Target


#: Largest trial budget of one run: TPE's cost per trial grows with the trials (177 ms at 1000
#: here), and every trial is a few kB of study.
MAX_TRIALS = 100_000
#: Most targets a task may have: each costs about 1 ms of IK and 20 kB a trial (120,000 took
#: 105 s and 2.6 GB for one trial).
MAX_TARGETS = 1000
#: Seeds the samplers take (numpy's RandomState): 0 .. 2**32 - 1.
MAX_SEED = 2**32 - 1


@dataclass(frozen=True)
class Motion:
    """``[motion]``: the targets are an ordered sequence, visited in file order.

    Attributes:
        return_to_start: ``return = true``: after the last target, back to the first.
        hold: per target the pause there [s] (``hold`` in its ``[[targets]]`` entry, 0 by
            default); the timing of the motion is not planned yet, the value is kept for it.
    """

    return_to_start: bool
    hold: tuple[float, ...]

    def stops(self, targets: int) -> tuple[int, ...]:
        """Target indices in visiting order: 0 .. targets - 1, and 0 again when returning."""
        return tuple(range(targets)) + ((0,) if self.return_to_start and targets > 1 else ())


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
        sampler: one of :data:`SAMPLERS`; "tpe" (the paper's method) by default.
        targets: the end-effector targets.
        document: the task's tables as read or given (before validation turned them into fields).
        environment: the mounting surface and the obstacles around the robot.
        motion: None (the targets are a set of points) or the ``[motion]`` table: the targets
            are visited in file order and the robot must move between them collision-free.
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
    document: dict[str, Any] | None = None  #: the tables as read (for a copy of the task)
    environment: Environment = Environment()
    motion: "Motion | None" = None  #: None leaves the run fingerprint as before (search/_fingerprint.py)

    def with_overrides(self, **overrides: Any) -> "Task":
        """This task with ``trials``, ``seed``, ``joints`` or ``sampler`` replaced, validated."""
        return with_overrides(self, **overrides)

    @staticmethod
    def from_dict(data: dict[str, Any], **kwargs: Any) -> "Task":
        """A task built in code from a task file's tables; see :func:`task_from_dict`."""
        return task_from_dict(data, **kwargs)


def load_task(path: str | Path) -> Task:
    """Read and validate a task file; raises :class:`TaskError` naming file, key and the rule."""
    path = Path(path)
    return task_from_dict(load_toml(path, TaskError), source=path)


def task_from_dict(data: dict[str, Any], *, source: str | Path = "<task>", relative_to: Path | None = None) -> Task:
    """A task from the same tables a task file holds (``examples/README.md``), validated alike.

    Args:
        data: the task as nested dicts and lists, e.g. ``{"name": ..., "catalog": ..., "base": {...},
            "search": {...}, "targets": [{"position": [x, y, z]}]}``.
        source: what error messages name (a file path, or a label for a task built in code).
        relative_to: the folder a catalog path is relative to (default: the source file's
            folder, or the working directory for a task built in code).
    """
    path = Path(source)
    if relative_to is None:
        relative_to = path.parent if path.suffix == ".toml" else Path.cwd()
    root = Table(data, str(source), "", TaskError)
    root.allow_only(("name", "catalog", "description", "base", "search", "payload", "targets", "environment",
                     "motion"))
    name = root.string("name")
    if "/" in name or name.startswith("."):
        raise root.fail("name", f"must be a plain folder name (no '/', not starting with '.'), got {name!r}")
    catalog_path = resolve_catalog_path(root.string("catalog"), relative_to=relative_to)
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
    if trials > MAX_TRIALS:
        raise search.fail("trials", f"must be <= {MAX_TRIALS} (the limit of one run; resume to add more), got {trials}")
    seed = search.integer("seed", default=0, low=0)
    if seed > MAX_SEED:
        raise search.fail("seed", f"must be <= {MAX_SEED} (2**32 - 1, the samplers' range), got {seed}")
    within_rating = search.data.get("within_rating", False)
    if not isinstance(within_rating, bool):
        raise search.fail("within_rating", f"must be true or false, got {within_rating!r}")
    sampler = search.choice("sampler", SAMPLERS, default="tpe")

    payload = 0.0
    if root.has("payload"):
        p = root.table("payload")
        p.allow_only(("mass",))
        payload = p.number("mass", low=0.0)

    target_tables = root.tables("targets", id_key="name")
    targets = tuple(_target(t) for t in target_tables)
    if not targets:
        raise root.fail("targets", "at least one [[targets]] entry with a position is required")
    if len(targets) > MAX_TARGETS:
        raise root.fail("targets", f"at most {MAX_TARGETS} [[targets]] entries (each is IK work in every trial), "
                                   f"got {len(targets)}")
    environment = _environment(root, base_ranges, targets)
    motion = _motion(root, target_tables)
    return Task(name, path, catalog_path, base_ranges, joint_counts, trials, seed, payload, within_rating, targets,
                sampler, data, environment, motion)


#: Longest pause at one target [s] (an hour): a typo's guard, not a physical limit.
MAX_HOLD = 3600.0


def _motion(root: Table, target_tables: list[Table]) -> Motion | None:
    """``[motion]`` (keys ``return``) and each target's ``hold`` [s]; a ``hold`` without
    ``[motion]`` is refused (there is no order to pause in)."""
    if not root.has("motion"):
        for t in target_tables:
            if t.has("hold"):
                raise t.fail("hold", "a pause needs an ordered sequence: add a [motion] table, or remove hold")
        return None
    table = root.table("motion")
    table.allow_only(("return",))
    back = table.data.get("return", False)
    if not isinstance(back, bool):
        raise table.fail("return", f"must be true or false, got {back!r}")
    holds = []
    for t in target_tables:
        hold = t.number("hold", default=0.0, low=0.0) if t.has("hold") else 0.0
        if hold > MAX_HOLD:
            raise t.fail("hold", f"must be 0 .. {MAX_HOLD:g} s, got {hold:g}")
        holds.append(hold)
    return Motion(back, tuple(holds))


def _environment(root: Table, base_ranges: tuple[tuple[float, float], ...], targets: tuple[Target, ...]) -> Environment:
    """``[environment]``: ``surface`` (true: at the base mount's underside, the default; false:
    none; a number: a fixed height [m]) and ``[[environment.obstacles]]`` boxes."""
    if not root.has("environment"):
        env = root.table("environment", default={"surface": True})
    else:
        env = root.table("environment")
    env.allow_only(("surface", "obstacles"))
    value = env.data.get("surface", True)
    highest = max(float(t.position[2]) for t in targets)
    if isinstance(value, bool):
        surface: float | str | None = AT_BASE if value else None
        if value and base_ranges[2][0] > highest:
            raise env.fail("surface", f"the surface under the base (z >= {base_ranges[2][0]:g} m, [base] z) lies above "
                                      f"every target (highest z = {highest:g} m); lower the base or set surface = false")
    else:
        if not isinstance(value, (int, float)):
            raise env.fail("surface", f"must be true (at the base), false (none) or a height [m], got {value!r}")
        surface = env.check_number("surface", value)
        if surface >= highest:
            raise env.fail("surface", f"must lie below some target (highest z = {highest:g} m), got {surface:g}")
    obstacles, seen = [], set()
    for t in env.tables("obstacles", id_key="name"):
        t.allow_only(("name", "size", "position", "rpy_deg"))
        name = t.string("name")
        if name in seen or name == SURFACE:
            raise t.fail("name", f"obstacle names must be unique and not {SURFACE!r}, got {name!r} twice or reserved")
        seen.add(name)
        size = np.array(t.vector("size"))
        if np.any(size <= 0.0):
            raise t.fail("size", f"every edge length must be > 0 m, got {size.tolist()}")
        rpy = np.radians(t.vector("rpy_deg", default=(0.0, 0.0, 0.0)))
        obstacles.append(Obstacle(name, size, homogeneous(rotation_from_rpy(*rpy), t.vector("position"))))
    return Environment(surface, tuple(obstacles))


def _target(t: Table) -> Target:
    t.allow_only(("name", "position", "rpy_deg", "axis", "hold"))  # hold: read by _motion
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
    joints: str | Sequence[int] | None = None,
    sampler: str | None = None,
) -> Task:
    """The task with overrides applied (``joints`` as written on the command line, ``"2,3"``,
    or as a sequence of counts); errors name the command-line option."""
    from dataclasses import replace

    where = "command line"
    if trials is not None:
        if not 1 <= trials <= MAX_TRIALS:
            raise TaskError(where, "", "--trials", f"must be 1 .. {MAX_TRIALS} (the limit of one run), got {trials}")
        task = replace(task, trials=trials)
    if seed is not None:
        if not 0 <= seed <= MAX_SEED:
            raise TaskError(where, "", "--seed", f"must be 0 .. {MAX_SEED} (the samplers' range), got {seed}")
        task = replace(task, seed=seed)
    if sampler is not None:
        if sampler not in SAMPLERS:
            raise TaskError(where, "", "--sampler", f"must be one of {', '.join(SAMPLERS)}, got {sampler!r}")
        task = replace(task, sampler=sampler)
    if joints is not None and not isinstance(joints, str):
        joints = ",".join(str(n) for n in joints)
    if joints is not None:
        try:
            counts = tuple(sorted({int(n) for n in joints.split(",")}))
        except ValueError:
            raise TaskError(where, "", "--joints", f"must be joint counts separated by commas, e.g. 2,3; got {joints!r}") from None
        if not counts or min(counts) < 1:
            raise TaskError(where, "", "--joints", f"joint counts must be >= 1, got {joints!r}")
        task = replace(task, joints=counts)
    return task

