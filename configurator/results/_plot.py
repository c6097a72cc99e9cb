"""pareto.png: the evaluated designs in the (E_x, E_tau) plane, one panel per joint count.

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
from ..task._task import Task

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: [m] E_x is linear below this on the plot (0.01 mm: far below any reaching tolerance), log above.
LINEAR_BELOW = 1e-5
#: Figure size [in] per panel and dots per inch: at least 1200 px wide in all.
PANEL_WIDTH, HEIGHT, DPI, MIN_WIDTH = 6.5, 5.0, 100, 12.5


def pareto_figure(task: Task, rows: Sequence[Any], front: dict[str, Any]) -> "Figure":
    """The figure of pareto.png (``front``: the pareto.json content), on its own Agg canvas."""
    # A Figure with its own Agg canvas, not pyplot: no global backend is set, so a notebook's
    # inline plots keep working after a solve.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    counts = list(task.joints)
    fig = Figure(figsize=(max(PANEL_WIDTH * len(counts), MIN_WIDTH), HEIGHT), dpi=DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(counts), squeeze=False)
    recommended = front.get("recommended") or {}
    mm = f"{1000 * REACHED:g} mm"
    for ax, n in zip(axes[0], counts):
        points = [(r.result.e_x, r.result.e_tau) for r in rows if r.feasible and r.joints == n]
        if points:
            xs, ys = zip(*points)
            ax.scatter(xs, ys, s=8, c="tab:blue", alpha=0.4, label=f"feasible designs ({len(points)})")
        designs = sorted((d for d in front["designs"] if d["joints"] == n), key=lambda d: (d["e_x"], d["e_tau"]))
        if designs:
            ax.plot([d["e_x"] for d in designs], [d["e_tau"] for d in designs], "-", c="tab:red", lw=1,
                    drawstyle="steps-post", label=f"Pareto front ({len(designs)})")
            every = [d for d in designs if d["targets_reached"] == len(d["targets"])]
            some = [d for d in designs if d not in every]
            if some:
                ax.scatter([d["e_x"] for d in some], [d["e_tau"] for d in some], s=28, facecolors="white",
                           edgecolors="tab:red", zorder=3, label="front, misses a target")
            if every:
                ax.scatter([d["e_x"] for d in every], [d["e_tau"] for d in every], s=28, c="tab:red", zorder=3,
                           label=f"front, every target within {mm}")
        ax.axvline(REACHED, c="tab:green", ls="--", lw=1, label=f"E_x = {mm}")
        if recommended.get("joints") == n:
            x, y = recommended["e_x"], recommended["e_tau"]
            ax.scatter([x], [y], marker="*", s=260, c="gold", edgecolors="black", zorder=4,
                       label=f"recommended: trial {recommended['trial']}")
            # Up and to the right of the point is dominated space: the label covers no front design.
            ax.annotate(f"trial {recommended['trial']}", (x, y), xytext=(12, 12), textcoords="offset points",
                        fontsize=9, arrowprops={"arrowstyle": "-", "lw": 0.8})
        ax.set_xscale("symlog", linthresh=LINEAR_BELOW)
        ax.set_xlim(left=-0.3 * LINEAR_BELOW)  # a margin: designs at E_x = 0 are not cut in half
        ax.set_title(f"{task.name}: {n} joints")
        ax.set_xlabel("E_x [m], sum of the targets' position errors (symmetric log)")
        ax.set_ylabel("E_tau [N m], sum of the joint-torque norms")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    return fig


def pareto_plot(path: Path, task: Task, rows: Sequence[Any], front: dict[str, Any]) -> "Figure":
    """Write pareto.png (to a temporary name, then renamed); returns the figure."""
    fig = pareto_figure(task, rows, front)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}.png")
    fig.savefig(tmp)
    os.replace(tmp, path)
    return fig
