"""pareto.png: the evaluated designs in the (E_x, E_tau) plane per joint count, front in red."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Sequence

from ..task._task import Task


def pareto_plot(path: Path, task: Task, rows: Sequence[Any], front: dict[str, Any]) -> None:
    # A Figure with its own Agg canvas, not pyplot: no global backend is set, so a notebook's
    # inline plots keep working after a solve.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    counts = list(task.joints)
    fig = Figure(figsize=(4.2 * len(counts), 3.6))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(counts), squeeze=False)
    for ax, n in zip(axes[0], counts):
        points = [(r.result.e_x, r.result.e_tau) for r in rows if r.feasible and r.joints == n]
        if points:
            xs, ys = zip(*points)
            ax.scatter(xs, ys, s=8, c="tab:blue", alpha=0.5, label=f"feasible ({len(points)})")
        best = sorted((d["e_x"], d["e_tau"]) for d in front["designs"] if d["joints"] == n)
        if best:
            bx, by = zip(*best)
            ax.plot(bx, by, "o-", c="tab:red", ms=5, lw=1, label=f"Pareto front ({len(best)})")
        ax.set_title(f"{task.name}: N_joint = {n}")
        ax.set_xlabel("E_x [m]")
        ax.set_ylabel("E_tau [N m]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}.png")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)
