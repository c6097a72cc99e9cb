"""What does not change in a recording: the targets, the base region, the environment (the
obstacles and the mounting surface, when the task has them), the front plot's axes, the run summary.

The environment is the task's (``Task.environment``): its obstacles, and its mounting surface
when at a fixed height; a surface at the base mount's underside moves with each design and is
drawn per candidate (``_recording``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import rerun as rr

from grammar import AT_BASE

from ..task._task import Task
from . import _layout as L
from ._front import Window
from ._scene import (
    AXES_COLOR, ENVIRONMENT_COLOR, JOINT_COLORS, LINE_UI, MARK_UI, REGION_COLOR, SURFACE_COLOR, TARGET_COLOR, quaternions_xyzw,
)

#: Axis ticks of the front, as fractions of the plot window.
TICKS = (0.0, 0.25, 0.5, 0.75, 1.0)
#: Margin [m] of the drawn mounting surface around the targets and the base region.
SURFACE_MARGIN = 0.1
SURFACE_NAME = "mounting surface"


class EnvironmentBox(NamedTuple):
    """A box fixed in the world: centre [m], half sizes [m], rotation (3x3) to the world."""

    name: str
    centre: tuple[float, float, float]
    half_size: tuple[float, float, float]
    R_world_box: np.ndarray


def surface_extent(task: Task) -> tuple[np.ndarray, np.ndarray]:
    """Centre and half sizes (x, y) [m] of the drawn mounting surface: the targets and the base
    region with a margin."""
    targets = np.array([t.position for t in task.targets], dtype=float).reshape(-1, 3)
    xy = np.vstack([targets[:, :2], np.array(task.base_ranges, dtype=float)[:2].T])
    lo, hi = xy.min(axis=0) - SURFACE_MARGIN, xy.max(axis=0) + SURFACE_MARGIN
    return 0.5 * (lo + hi), 0.5 * (hi - lo)


def surface_at_base(task: Task) -> bool:
    """Whether the task's mounting surface stands at each design's base (so it moves with it)."""
    return task.environment.surface == AT_BASE


def environment_boxes(task: Task) -> list[EnvironmentBox]:
    """The obstacles of the task's environment and its mounting surface when at a fixed height
    (a flat box, :func:`surface_extent`); none for a task without an environment."""
    environment = task.environment
    boxes = [EnvironmentBox(o.name, tuple(np.asarray(o.T_world_box, dtype=float)[:3, 3]),
                            tuple(0.5 * np.asarray(o.size, dtype=float)), np.asarray(o.T_world_box, dtype=float)[:3, :3])
             for o in environment.obstacles]
    height = environment.surface
    if height is not None and height != AT_BASE:
        centre, half = surface_extent(task)
        boxes.append(EnvironmentBox(SURFACE_NAME, (*centre, float(height)), (*half, 0.0), np.eye(3)))
    return boxes


def log_static(rec: rr.RecordingStream, task: Task, window: Window, summary: str | None = None) -> None:
    """The scene that does not change: targets, base region, environment, the plot's axes."""
    positions = np.array([t.position for t in task.targets], dtype=float).reshape(-1, 3)
    rec.log(L.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log(L.TARGETS, rr.Points3D(positions, radii=MARK_UI, colors=TARGET_COLOR,
                                   labels=[f"target {k}" for k in range(1, len(positions) + 1)], show_labels=False),
            static=True)
    lo = np.array([r[0] for r in task.base_ranges], dtype=float)
    hi = np.array([r[1] for r in task.base_ranges], dtype=float)
    rec.log(L.BASE_REGION, rr.Boxes3D(centers=[(lo + hi) / 2], half_sizes=[(hi - lo) / 2], colors=REGION_COLOR,
                                      radii=LINE_UI, fill_mode=rr.components.FillMode.MajorWireframe,
                                      labels=["allowed base positions"], show_labels=False), static=True)
    boxes = environment_boxes(task)
    if boxes:
        colors = [SURFACE_COLOR if b.name == SURFACE_NAME else ENVIRONMENT_COLOR for b in boxes]
        rec.log(L.ENVIRONMENT, rr.Boxes3D(
            centers=[b.centre for b in boxes], half_sizes=[b.half_size for b in boxes],
            quaternions=quaternions_xyzw(np.array([b.R_world_box for b in boxes])), colors=colors,
            fill_mode=rr.components.FillMode.Solid, labels=[b.name for b in boxes], show_labels=False), static=True)
    u, v = -0.05, 0.05  # the axes just outside the window's lower left corner
    rec.log(L.FRONT_AXES, rr.LineStrips2D([[(u, -1.0 - 0.1), (u, v), (1.1, v)]], colors=AXES_COLOR, radii=LINE_UI),
            static=True)
    ticks, labels = [], []
    for f in TICKS:
        ticks += [(f, v + 0.05), (u - 0.1, -f)]
        labels += [f"{window.x0 + f * window.dx:.3g}", f"{window.t0 + f * window.dt:.3g}"]
    ticks += [(1.0, v + 0.12), (u - 0.1, -1.12)]
    labels += ["E_x [m]", "E_tau [N m]"]
    rec.log(L.FRONT_TICKS, rr.Points2D(ticks, labels=labels, radii=-1.0, colors=AXES_COLOR, show_labels=True), static=True)
    rec.log(L.HISTORY_E_X, rr.SeriesPoints(names="E_x [m]", colors=JOINT_COLORS[0], marker_sizes=2.0), static=True)
    rec.log(L.HISTORY_E_TAU, rr.SeriesPoints(names="E_tau [N m]", colors=JOINT_COLORS[3], marker_sizes=2.0), static=True)
    rec.log(L.HISTORY_HYPERVOLUME, rr.SeriesLines(names="hypervolume", colors=JOINT_COLORS[2]), static=True)
    if summary is not None:
        rec.log(L.SUMMARY, rr.TextDocument(summary, media_type=rr.MediaType.MARKDOWN), static=True)
