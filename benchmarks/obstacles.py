"""An obstacle changes the winning design: lighting (desk only) against shelf (the same task with a
shelf board between the base box and the targets), same trials and seed.

Solves both tasks (or reuses run folders given with ``--reuse``), runs ``configurator verify``
on each, prints both fronts and the most accurate design of each, and draws
docs/obstacles.png: the two fronts in the (E_x, E_tau) plane, and a side view (x-z) of each
task's most accurate design at every target posture, the shelf board in brown. Run from the
repository root:

    .venv/bin/python benchmarks/obstacles.py [--trials 400] [--out runs/obstacles] [--reuse]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import configurator as cf  # noqa: E402
from configurator import Design, build, load_task  # noqa: E402
from grammar import Grammar  # noqa: E402
from grammar import box_corners as corners  # noqa: E402

TASKS = ("lighting", "shelf")


def _best(front: dict) -> dict:
    """The most accurate design of a front (least E_x, then least E_tau)."""
    return min(front["designs"], key=lambda d: (d["e_x"], d["e_tau"]))


def _side_view(ax, task, design: dict, ghosts=()) -> None:
    """Every box of the design at every target posture, projected on the x-z plane; ``ghosts``:
    obstacles of another task, outlined."""
    grammar = Grammar(task.catalog)
    assembly = build(grammar, Design.from_json(design["design"]))
    chain = assembly.chain()
    names = [f"joint_{i}" for i in range(1, chain.dof + 1)]
    Q = np.array([[t["q"][n] for n in names] for t in design["targets"]])
    poses = chain.body_poses_batch(Q)
    for k, body in enumerate(chain.bodies):
        for size, T_body_box in body.boxes:
            for p in range(Q.shape[0]):
                c = corners(np.asarray(size)[None], (poses[p, k] @ T_body_box)[None])[0]
                hull = _hull(c[:, [0, 2]])
                ax.fill(hull[:, 0], hull[:, 1], color="tab:blue", alpha=0.12, lw=0)
    for o in task.environment.obstacles:
        c = corners(o.size[None], o.T_world_box[None])[0]
        hull = _hull(c[:, [0, 2]])
        ax.fill(hull[:, 0], hull[:, 1], color="saddlebrown", alpha=0.8, label=o.name)
    for o in ghosts:
        hull = _hull(corners(o.size[None], o.T_world_box[None])[0][:, [0, 2]])
        ax.plot(hull[:, 0], hull[:, 1], "--", c="saddlebrown", lw=1, label=f"{o.name} (shelf task)")
    if design.get("surface_z") is not None:
        ax.axhline(design["surface_z"], color="k", lw=1, label="surface")
    t = np.array([target.position for target in task.targets])
    ax.plot(t[:, 0], t[:, 2], "r+", ms=8, label="targets")
    ax.set_xlim(-0.35, 0.5)
    ax.set_ylim(-0.1, 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")


def _turn(o, a, b) -> float:
    """z of (a - o) x (b - o): > 0 for a left turn."""
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull of 2-D points (monotone chain), closed."""
    pts = sorted(map(tuple, np.round(points, 12)))
    if len(pts) < 3:
        return np.array(pts + pts[:1])

    def half(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and _turn(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    ring = lower[:-1] + upper[:-1]
    return np.array(ring + ring[:1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=400)
    parser.add_argument("--out", default="runs/obstacles")
    parser.add_argument("--reuse", action="store_true", help="use the run folders under --out as they are")
    parser.add_argument("--figure", default=str(ROOT / "docs" / "obstacles.png"))
    args = parser.parse_args()
    fronts, tasks = {}, {}
    for name in TASKS:
        run = Path(args.out) / name
        tasks[name] = load_task(ROOT / "examples" / f"{name}.toml")
        if not args.reuse:
            cf.solve(tasks[name], trials=args.trials, out=run, recording=False)
        # The command a user runs: pinocchio and coal re-derive the front (exit 1 on a disagreement).
        subprocess.run([sys.executable, "-m", "configurator", "verify", str(run)], check=True)
        fronts[name] = json.loads((run / "pareto.json").read_text())
        best = _best(fronts[name])
        print(f"{name}: {len(fronts[name]['designs'])} Pareto designs; most accurate: trial {best['trial']}, "
              f"E_x {best['e_x']:.4f} m, E_tau {best['e_tau']:.3f} N m, clearance {best['clearance']:.4f} m, "
              f"base {best['design']['base']}, links {best['design']['links']}")

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 4.2))
    FigureCanvasAgg(fig)
    ax_front, *ax_sides = fig.subplots(1, 3)
    for name, colour in zip(TASKS, ("tab:blue", "tab:orange")):
        pts = sorted((d["e_x"], d["e_tau"]) for d in fronts[name]["designs"])
        ax_front.plot(*zip(*pts), "o-", c=colour, ms=4, lw=1, label=name)
    ax_front.set_xlabel("E_x [m]")
    ax_front.set_ylabel("E_tau [N m]")
    ax_front.set_title(f"Pareto fronts, {args.trials} trials, same seed")
    ax_front.legend(fontsize=8)
    ax_front.grid(alpha=0.3)
    for ax, name in zip(ax_sides, TASKS):
        best = _best(fronts[name])
        ghosts = tasks["shelf"].environment.obstacles if name == "lighting" else ()
        _side_view(ax, tasks[name], best, ghosts)
        ax.set_title(f"{name}: most accurate design (trial {best['trial']})", fontsize=9)
        ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(args.figure, dpi=100)
    print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
