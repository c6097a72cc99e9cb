"""What a MuJoCo check of a design costs: simulate time per design and per target on the lighting
front, beside the evaluation time of the same design (the IK and torque at every target, as the
search runs it) and the time to write its files (URDF and xacro against MJCF).

Solves lighting (or reuses a run folder given with ``--reuse``), then per front design times, in
this process: ``evaluate_design`` (after one warm-up evaluation, so CasADi's compile is not
counted), building and writing the URDF, building the MJCF with ``MjSpec`` and writing it, and
``simulate`` (MJCF compile + 1 s hold at the first target + 1 s move and 1 s hold per further
target at 1 ms steps). Run from the repository root:

    .venv/bin/python benchmarks/simulate.py [--trials 300] [--out runs/bench-simulate] [--reuse]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import configurator as cf  # noqa: E402
from configurator.evaluation._candidate import build, evaluate_design  # noqa: E402
from configurator.export._export import _from_front, mjcf_text  # noqa: E402
from configurator.results._task_copy import read_task_copy  # noqa: E402
from configurator.simulate._simulate import simulate_selected  # noqa: E402
from grammar import Grammar, load_catalog, urdf_string  # noqa: E402


def _timed(fn, repeat: int = 1) -> tuple[float, object]:
    best, value = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        value = fn()
        best = min(best, time.perf_counter() - start)
    return best, value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=300)
    parser.add_argument("--out", default="runs/bench-simulate")
    parser.add_argument("--reuse", action="store_true", help="use the run folder --out as it is")
    args = parser.parse_args()
    run = Path(args.out)
    if not args.reuse:
        cf.solve(cf.load_task(ROOT / "examples" / "lighting.toml"), trials=args.trials, out=run, recording=False)
    task, _ = read_task_copy(run)
    grammar = Grammar(load_catalog(task.catalog_path))
    front = json.loads((run / "pareto.json").read_text())["designs"]
    selected = [_from_front(run, d) for d in front]
    evaluate_design(grammar, task, selected[0].design)  # warm-up: CasADi's JIT compile, once per joint count
    rows = []
    print(f"lighting, {len(front)} front designs, {len(task.targets)} targets each (times in ms; min of 3 for "
          "evaluate and files, one simulation)")
    print(f"{'trial':>6} {'evaluate':>9} {'URDF':>7} {'MJCF':>7} {'simulate':>9} {'per target':>10} {'sim/eval':>9}  ok")
    for s in selected:
        t_eval, _ = _timed(lambda: evaluate_design(grammar, task, s.design), 3)
        t_urdf, _ = _timed(lambda: urdf_string(build(grammar, s.design), task.payload), 3)
        t_mjcf, _ = _timed(lambda: mjcf_text(grammar, task, s), 3)
        t_sim, result = _timed(lambda: simulate_selected(grammar, task, s))
        rows.append((t_eval, t_urdf, t_mjcf, t_sim))
        print(f"{s.trial:>6} {1e3 * t_eval:>9.1f} {1e3 * t_urdf:>7.1f} {1e3 * t_mjcf:>7.1f} {1e3 * t_sim:>9.0f} "
              f"{1e3 * t_sim / len(s.postures):>10.0f} {t_sim / t_eval:>9.0f}  {result.ok}")
    med = [statistics.median(c) for c in zip(*rows)]
    print(f"median: evaluate {1e3 * med[0]:.1f} ms, URDF {1e3 * med[1]:.1f} ms, MJCF {1e3 * med[2]:.1f} ms "
          f"({med[2] / med[1]:.2f}x the URDF), simulate {1e3 * med[3]:.0f} ms "
          f"({1e3 * med[3] / len(task.targets):.0f} ms a target, {med[3] / med[0]:.0f}x the evaluation)")


if __name__ == "__main__":
    main()
