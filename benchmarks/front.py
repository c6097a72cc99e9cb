"""How close each search gets to the true front, at equal wall time and at equal trials.

Tasks: lighting, monitor, general_target1 with 3 joints, general_target3 with 4 joints; seeds
0, 1, 2; searches: the default (``tpe``: TPE over the grammar, CasADi refining base and lengths),
``tpe-plain`` (the search before issue 12), NSGA-II and random. Each run gets the same wall-clock
budget (``--seconds``, the search alone: the run is stopped through the public API's ``stop``)
and, separately, the same number of trials (``--trials``).

A front's quality is its hypervolume divided by that of the reference front: the non-dominated
union of every feasible design found on that task in this run. Objectives are divided by the
task's reference point, 1.1 x the reference front's nadir, fixed per task in ``REFERENCE`` (from
the full run of this script; a task missing there uses this run's union). The last line:

    front: default D tpe-plain T nsga2 N random R

with the median ratio at equal wall time over tasks and seeds. ``--quick`` runs two tasks
(lighting, general_target3), three seeds and shorter budgets in at most about 10 minutes.
The full run also reports, for Target-3 with 4 joints, the first trial of the default search
at which every target is within 1 mm with E_tau <= 1e-3 N m, on seeds 0-4 within the example's
budget (issue 12, point 4).

    python benchmarks/front.py [--quick] [--seconds 60] [--trials 400] [--out runs/front]
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import argparse
import shutil
import statistics
import time

import configurator as cf

ROOT = Path(__file__).resolve().parent.parent
TASKS = {"lighting": None, "monitor": None, "general_target1": 3, "general_target3": 4}  # name: joints
QUICK_TASKS = ("lighting", "general_target3")
SAMPLERS = ("tpe", "tpe-plain", "nsga2", "random")
LABELS = {"tpe": "default", "tpe-plain": "tpe-plain", "nsga2": "nsga2", "random": "random"}
#: Per task, the reference point (E_x [m], E_tau [N m]): 1.1 x the nadir of the reference front.
REFERENCE: dict[str, tuple[float, float]] = {}
SCARA_TOL = (1e-3, 1e-3)  # every target within 1 mm [m]; E_tau at most 1e-3 [N m]


def points(run: "cf.Run") -> list[tuple[int, float, float]]:
    return [(r.number, r.result.e_x, r.result.e_tau) for r in run.trials() if r.feasible]


def search(name: str, sampler: str, seed: int, out: Path, seconds: float | None, trials: int) -> dict:
    task = cf.load_task(ROOT / "examples" / f"{name}.toml")
    joints = [TASKS[name]] if TASKS[name] else None
    shutil.rmtree(out, ignore_errors=True)
    started = time.monotonic()
    stop = None if seconds is None else (lambda: time.monotonic() - started > seconds)
    run = cf.solve(task, trials=trials, seed=seed, joints=joints, sampler=sampler, out=out, stop=stop, write=False)
    return {"points": points(run), "seconds": time.monotonic() - started, "trials": len(run.trials())}


def ratio(pts: list[tuple[int, float, float]], ref: tuple[float, float], best: float) -> float:
    scaled = [(x / ref[0], t / ref[1]) for _, x, t in pts]
    return cf.hypervolume(scaled, (1.0, 1.0)) / best if scaled and best > 0 else 0.0


def first_scara(seed: int, out: Path) -> int | None:
    """First trial of the default search on Target-3, 4 joints, that meets SCARA_TOL."""
    task = cf.load_task(ROOT / "examples" / "general_target3.toml")
    found: list[int] = []

    def on_trial(r: "cf.TrialRecord") -> None:
        if r.feasible and r.result.e_tau <= SCARA_TOL[1] and max(t.error for t in r.result.targets) < SCARA_TOL[0]:
            found.append(r.number)

    shutil.rmtree(out, ignore_errors=True)
    cf.solve(task, seed=seed, joints=[4], out=out, on_trial=on_trial, stop=lambda: bool(found), write=False)
    return found[0] if found else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--seconds", type=float, default=None, help="wall budget per run (default 60, quick 15)")
    parser.add_argument("--trials", type=int, default=None, help="trial budget per run (default 400, quick 60)")
    parser.add_argument("--out", default=str(ROOT / "runs" / "front"))
    args = parser.parse_args()
    seconds = args.seconds or (15.0 if args.quick else 60.0)
    trials = args.trials or (60 if args.quick else 400)
    tasks = QUICK_TASKS if args.quick else tuple(TASKS)
    out = Path(args.out)
    results: dict[tuple, dict] = {}
    for name in tasks:
        for seed in (0, 1, 2):
            for sampler in SAMPLERS:
                for mode, budget in (("time", seconds), ("trials", None)):
                    key = (name, seed, sampler, mode)
                    results[key] = search(name, sampler, seed, out / "_".join(map(str, key)), budget,
                                          100_000 if mode == "time" else trials)
                    r = results[key]
                    print(f"  {name} seed {seed} {sampler:<9} {mode:<6} {r['trials']:5d} trials "
                          f"{r['seconds']:6.1f} s", flush=True)
    print()
    print(f"hypervolume / reference front's, at {seconds:g} s per run and at {trials} trials per run")
    print(f"{'task':<17}{'mode':<8}" + "".join(f"{LABELS[s]:>11}" for s in SAMPLERS) + "   reference point")
    medians: dict[str, list[float]] = {s: [] for s in SAMPLERS}
    for name in tasks:
        union = [p for k, r in results.items() if k[0] == name for p in r["points"]]
        front = [union[i] for i in cf.non_dominated([(x, t) for _, x, t in union])]
        ref = REFERENCE.get(name) or (1.1 * max(x for _, x, _ in front) + 1e-9, 1.1 * max(t for _, _, t in front) + 1e-9)
        best = ratio(front, ref, 1.0)
        for mode in ("time", "trials"):
            row = {s: [ratio(results[name, seed, s, mode]["points"], ref, best) for seed in (0, 1, 2)] for s in SAMPLERS}
            if mode == "time":
                for s in SAMPLERS:
                    medians[s] += row[s]
            print(f"{name:<17}{mode:<8}" + "".join(f"{statistics.median(row[s]):>11.3f}" for s in SAMPLERS)
                  + f"   ({ref[0]:.4g} m, {ref[1]:.4g} N m)")
    if not args.quick:
        hits = [first_scara(seed, out / f"scara_{seed}") for seed in range(5)]
        print("scara (Target-3, 4 joints, default search, first trial within 1 mm and 1e-3 N m), seeds 0-4: "
              + " ".join("-" if h is None else str(h) for h in hits))
    print("front: " + " ".join(f"{LABELS[s]} {statistics.median(medians[s]):.3f}" for s in SAMPLERS))


if __name__ == "__main__":
    main()
