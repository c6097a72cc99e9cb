"""What a MuJoCo check of a design costs: simulate time per design and per target on the lighting
front, beside the evaluation time of the same design (the IK and torque at every target, as the
search runs it) and the time to make its files (URDF against MJCF).

Solves lighting (or reuses a run folder given with ``--reuse``), then per front design times, in
this process: ``evaluate_design`` (after one warm-up evaluation, so CasADi's compile is not
counted), the URDF text, the MJCF text (``MjSpec`` built, compiled for the gains, written), and
the simulation itself (``DesignSimulation.seconds``: a 1 s hold at the first target, then a 1 s
move and a 1 s hold per further target at 1 ms steps). Run from the repository root:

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
from grammar import Grammar, load_catalog, urdf_string  # noqa: E402


def _best_of(fn, repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=300)
    parser.add_argument("--out", default="runs/bench-simulate")
    parser.add_argument("--reuse", action="store_true", help="use the run folder --out as it is")
    args = parser.parse_args()
    run = Path(args.out)
    task = cf.load_task(ROOT / "examples" / "lighting.toml")
    if not args.reuse:
        cf.solve(task, trials=args.trials, out=run, recording=False)
    grammar = Grammar(load_catalog(task.catalog_path))
    front = json.loads((run / "pareto.json").read_text())["designs"]
    simulated = {s.trial: s for s in cf.simulate_designs(run, recording=False)}
    designs = [cf.Design.from_json(d["design"]) for d in front]
    cf.evaluate_design(grammar, task, designs[0])  # warm-up: CasADi's JIT compile, once per joint count
    rows = []
    print(f"lighting, {len(front)} front designs, {len(task.targets)} targets each; ms (best of 3 for evaluate "
          "and files, one simulation)")
    print(f"{'trial':>6} {'evaluate':>9} {'URDF':>7} {'MJCF':>7} {'simulate':>9} {'per target':>10} {'sim/eval':>9}  ok")
    for d, design in zip(front, designs):
        names = [f"joint_{i}" for i in range(1, design.joints + 1)]
        postures = [[t["q"][n] for n in names] for t in d["targets"]]
        t_eval = _best_of(lambda: cf.evaluate_design(grammar, task, design))
        t_urdf = _best_of(lambda: urdf_string(cf.build(grammar, design), task.payload))
        t_mjcf = _best_of(lambda: cf.mjcf_spec(cf.build(grammar, design), task, postures).to_xml())
        sim = simulated[d["trial"]]
        rows.append((t_eval, t_urdf, t_mjcf, sim.seconds))
        print(f"{d['trial']:>6} {1e3 * t_eval:>9.1f} {1e3 * t_urdf:>7.1f} {1e3 * t_mjcf:>7.1f} {1e3 * sim.seconds:>9.0f} "
              f"{1e3 * sim.seconds / len(postures):>10.0f} {sim.seconds / t_eval:>9.0f}  {sim.ok}")
    med = [statistics.median(c) for c in zip(*rows)]
    print(f"median: evaluate {1e3 * med[0]:.1f} ms, URDF {1e3 * med[1]:.1f} ms, MJCF {1e3 * med[2]:.1f} ms "
          f"({med[2] / med[1]:.2f}x the URDF), simulate {1e3 * med[3]:.0f} ms "
          f"({1e3 * med[3] / len(task.targets):.0f} ms a target, {med[3] / med[0]:.0f}x the evaluation); "
          f"{sum(s.ok for s in simulated.values())} of {len(simulated)} designs hold every target")


if __name__ == "__main__":
    main()
