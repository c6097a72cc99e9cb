"""One of the paper's findings as a regression test of the whole search (benchmarks/paper.py runs
all of them): on Target-3 (five targets on the plane z = 0.5 m, 2.6 m wide) four joints give an
all-yaw (SCARA) design with E_x ~ 0 and E_tau ~ 0.

The default search runs examples/general_target3.toml with 4 joints at a small budget on seed 0,
and the design is checked with the definitions of benchmarks/paper.py (E_tau below 1e-6 N m,
every joint that moves anything vertical at the zero posture) and issue 12's bar: every target
within 1 mm.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from grammar import Grammar, load_catalog

ROOT = Path(__file__).resolve().parents[2]

#: The default search on seed 0, stopped at its first SCARA (within the example's 1500 trials).
#: Seed 0 finds it at trial 230 (benchmarks/front.py reports seeds 0-4): about a minute here.
SEED = 0


def _paper():
    spec = importlib.util.spec_from_file_location("paper_benchmark", ROOT / "benchmarks" / "paper.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_target3_four_joints_make_a_scara(tmp_path: Path) -> None:
    import configurator as cf

    paper = _paper()
    task = cf.load_task(ROOT / "examples" / "general_target3.toml")
    found = []

    def on_trial(r: "cf.TrialRecord") -> None:
        if r.feasible and r.result.e_tau < paper.TAU_TOL and max(t.error for t in r.result.targets) < 1e-3:
            found.append(r)

    run = cf.solve(task, seed=SEED, joints=[4], out=tmp_path / "run", on_trial=on_trial, stop=lambda: bool(found),
                   write=False)
    zero = [r for r in run.trials() if r.feasible and r.result.e_tau < paper.TAU_TOL]
    closest = min((r.result.e_x for r in zero), default=float("nan"))
    assert found, f"no design within 1 mm of every target at zero torque in {task.trials} trials; least E_x at zero torque {closest:.3f} m"
    best = paper.describe(Grammar(load_catalog(task.catalog_path)), found[0])
    # Every joint that moves anything is a yaw joint; a joint whose carried masses and end effector
    # stay on its own axis in every posture (benchmarks/paper.py's "idle") may be of any kind.
    assert best.working_yaw_only, (best.kinds, best.idle)
    assert sum(k == "yaw" for k in best.kinds) >= 3
    assert best.e_tau < paper.TAU_TOL
    assert best.max_error < 1e-3
    # Every joint axis is vertical in every posture, so the torque is zero at every target.
    assert all(max(abs(v) for v in t.torque) < paper.TAU_TOL for t in best.record.result.targets)
