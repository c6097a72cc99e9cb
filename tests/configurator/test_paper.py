"""One of the paper's findings as a regression test of the whole search (benchmarks/paper.py runs
all of them): on Target-3 (five targets on the plane z = 0.5 m, 2.6 m wide) four joints give an
all-yaw (SCARA) design with E_x ~ 0 and E_tau ~ 0.

The default search runs examples/general_target3.toml with 4 joints at a small budget on seed 0,
and the design is checked with the definitions of benchmarks/paper.py (E_tau below 1e-6 N m,
every joint axis vertical at the zero posture) and issue 12's bar: every target within 1 mm.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: Budget and seed: the default search (TPE over the grammar, CasADi refining base and lengths)
#: on seed 0. benchmarks/front.py reports the trial at which seeds 0-4 first find the SCARA
#: (seed 0: trial 17 of 300 when this was written); 80 trials leave margin and take about a minute.
SAMPLER, TRIALS, SEED = "tpe", 80, 0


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
    assert best.max_error < 1e-3
    # Every joint axis is vertical in every posture, so the torque is zero at every target.
    assert all(max(abs(v) for v in t.torque) < paper.TAU_TOL for t in best.record.result.targets)
