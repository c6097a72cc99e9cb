"""One of the paper's findings as a regression test of the whole search (benchmarks/paper.py runs
all of them): on Target-3 (five targets on the plane z = 0.5 m, 2.6 m wide) four joints give an
all-yaw (SCARA) design with E_x ~ 0 and E_tau ~ 0.

The search runs examples/general_target3.toml with 4 joints at a small budget and a fixed seed,
and the design is checked with the definitions of benchmarks/paper.py (every target within
1 cm, E_tau below 1e-6 N m, every joint axis vertical at the zero posture).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: Budget and seed. NSGA-II, because the project's TPE finds the SCARA only on some seeds within
#: 2000 trials (and takes about 3x longer a trial). With the design space that splits each
#: connection into attachment and way, NSGA-II at 3000 trials first finds it at trial 2164, -,
#: 1471 and 1959 for seeds 0 to 3 (seed 1 misses); seed 2 leaves the most margin.
SAMPLER, TRIALS, SEED = "nsga2", 3000, 2


def _paper():
    spec = importlib.util.spec_from_file_location("paper_benchmark", ROOT / "benchmarks" / "paper.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_target3_four_joints_make_a_scara(tmp_path: Path) -> None:
    paper = _paper()
    experiment = paper.Experiment("general_target3", "Target-3, 4 joints", (4,), TRIALS, SEED)
    outcome = paper.run_experiment(experiment, tmp_path, reuse=False, say=lambda line: None, sampler=SAMPLER, outputs=False)
    scara = paper.all_yaw_zero(outcome, 4)
    zero = [r for r in outcome.feasible(4) if r.result.e_tau < paper.TAU_TOL]
    closest = min((r.result.e_x for r in zero), default=float("nan"))
    assert scara, f"no all-yaw design with E_x ~ 0 and E_tau ~ 0 in {TRIALS} trials; least E_x at zero torque {closest:.3f} m"
    best = min(scara, key=lambda d: d.e_x)
    assert best.kinds == ["yaw"] * 4
    assert best.e_tau < paper.TAU_TOL
    assert best.max_error < paper.X_TOL
    # Every joint axis is vertical in every posture, so the torque is zero at every target.
    assert all(max(abs(v) for v in t.torque) < paper.TAU_TOL for t in best.record.result.targets)
