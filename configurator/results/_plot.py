"""pareto.png: the evaluated designs in the (E_x, E_tau) plane, one panel per joint count
(with more objectives: a grid, one row per pair of objectives).

E_x is on a symmetric-log axis: the designs that reach the targets (E_x of millimetres or
less) and those that miss by metres are both readable. Each panel shows every feasible design
of its joint count, its front (red), the line E_x = :data:`REACHED` (1 mm: a design left of it
is within 1 mm at every target; one to its right may still be, E_x being a sum), the designs
of the front that reach every target within 1 mm (filled), and the recommended design (a star
and its trial number).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

from ..evaluation._evaluate import REACHED
from ..objectives._registry import MEASURES
from ..task._task import Task

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: [m] E_x is linear below this on the plot (0.01 mm: far below any reaching tolerance), log above.
LINEAR_BELOW = 1e-5
#: Figure size [in] per panel and dots per inch: at least 1200 px wide in all.
PANEL_WIDTH, HEIGHT, DPI, MIN_WIDTH = 6.5, 5.0, 100, 12.5


def pareto_figure(task: Task, rows: Sequence[Any], front: dict[str, Any]) -> "Figure":
    """The figure of pareto.png (``front``: the pareto.json content), on its own Agg canvas.

    One row per pair of the task's objectives (the paper's two: one row), one column per joint
    count (one column when ``joints`` is an objective: the front is one across joint counts)."""
    # A Figure with its own Agg canvas, not pyplot: no global backend is set, so a notebook's
    # inline plots keep working after a solve.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    counts: list[int | None] = [None] if task.one_front else list(task.joints)
    pairs = [(a, b) for i, a in enumerate(task.objectives) for b in task.objectives[i + 1:]]
    fig = Figure(figsize=(max(PANEL_WIDTH * len(counts), MIN_WIDTH), HEIGHT * len(pairs)), dpi=DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(pairs), len(counts), squeeze=False)
    for row, pair in zip(axes, pairs):
        for ax, n in zip(row, counts):
            _panel(ax, task, rows, front, n, pair, staircase=len(task.objectives) == 2)
    fig.tight_layout()
    return fig


def _panel(ax: Any, task: Task, rows: Sequence[Any], front: dict[str, Any], n: int | None,
           pair: tuple[str, str], staircase: bool) -> None:
    """One panel: the designs of ``n`` joints (None: all) in the plane of the objectives ``pair``."""
    mx, my = MEASURES[pair[0]], MEASURES[pair[1]]
    recommended = front.get("recommended") or {}
    mm = f"{1000 * REACHED:g} mm"
    points = [(r.value(pair[0]), r.value(pair[1])) for r in rows if r.feasible and (n is None or r.joints == n)]
    if points:
        xs, ys = zip(*points)
        ax.scatter(xs, ys, s=8, c="tab:blue", alpha=0.4, label=f"feasible designs ({len(points)})")
    designs = sorted((d for d in front["designs"] if n is None or d["joints"] == n),
                     key=lambda d: (d[mx.key], d[my.key]))
    if designs:
        if staircase:
            ax.plot([d[mx.key] for d in designs], [d[my.key] for d in designs], "-", c="tab:red", lw=1,
                    drawstyle="steps-post", label=f"Pareto front ({len(designs)})")
        every = [d for d in designs if d["targets_reached"] == len(d["targets"])]
        some = [d for d in designs if d not in every]
        front_label = "front" if staircase else f"front ({len(designs)}, projected)"
        if some:
            ax.scatter([d[mx.key] for d in some], [d[my.key] for d in some], s=28, facecolors="white",
                       edgecolors="tab:red", zorder=3, label=f"{front_label}, misses a target")
        if every:
            ax.scatter([d[mx.key] for d in every], [d[my.key] for d in every], s=28, c="tab:red", zorder=3,
                       label=f"{front_label}, every target within {mm}")
    if mx.name == "position_error":
        ax.axvline(REACHED, c="tab:green", ls="--", lw=1, label=f"E_x = {mm}")
    if recommended and (n is None or recommended.get("joints") == n):
        x, y = recommended[mx.key], recommended[my.key]
        ax.scatter([x], [y], marker="*", s=260, c="gold", edgecolors="black", zorder=4,
                   label=f"recommended: trial {recommended['trial']}")
        # Up and to the right of the point is dominated space: the label covers no front design.
        ax.annotate(f"trial {recommended['trial']}", (x, y), xytext=(12, 12), textcoords="offset points",
                    fontsize=9, arrowprops={"arrowstyle": "-", "lw": 0.8})
    if mx.name == "position_error":
        ax.set_xscale("symlog", linthresh=LINEAR_BELOW)
        ax.set_xlim(left=-0.3 * LINEAR_BELOW)  # a margin: designs at E_x = 0 are not cut in half
    ax.set_title(f"{task.name}: {n} joints" if n is not None else f"{task.name}: every joint count")
    ax.set_xlabel(_axis_label(mx, task))
    ax.set_ylabel(_axis_label(my, task))
    ax.grid(alpha=0.3, which="both")
    if ax.get_legend_handles_labels()[0]:  # a panel without feasible designs has nothing to label
        ax.legend(fontsize=8, loc="upper right")


def _axis_label(m: Any, task: Task) -> str:
    """The paper's two keep their long labels; the others their text and unit."""
    if m.name == "position_error":
        return "E_x [m], sum of the targets' position errors (symmetric log)"
    if m.name == "torque":
        return "E_tau [N m], sum of the joint-torque norms"
    return f"{m.heading}, {m.text}"


def pareto_plot(path: Path, task: Task, rows: Sequence[Any], front: dict[str, Any]) -> "Figure":
    """Write pareto.png (to a temporary name, then renamed); returns the figure."""
    fig = pareto_figure(task, rows, front)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}.png")
    fig.savefig(tmp)
    os.replace(tmp, path)
    return fig
