"""How close each search gets to the true front, at equal wall time and at equal trials.

Tasks: lighting, monitor, general_target1 with 3 joints, general_target3 with 4 joints; seeds
0, 1, 2; searches: the default (``tpe``: TPE over the grammar, CasADi refining base and lengths),
``tpe-plain`` (the search before issue 12), NSGA-II and random. Each run gets the same wall-clock
budget (``--seconds``, 60 s: 1700-2900 trials of the default search here, 1000-1400 of
``tpe-plain``; the search alone, stopped through the public API's ``stop``). Equal trials are the
first ``--trials`` trials of each run: the samplers never see the budget, so a run's first N
trials are exactly what an N-trial run with the same seed does (every run here gets past 300
trials in 60 s; a run that does not is flagged).

A front's quality is its hypervolume divided by that of the reference front: the non-dominated
union of every feasible design found on that task in this run and in the longer runs of
``--reference`` (kept in ``benchmarks/front_reference/<task>.json``). Objectives are divided by the
task's reference point, fixed per task in ``REFERENCE``: 1.1 x the nadir of the reference front,
but at least ``FLOOR`` (1 mm per target, 1e-3 N m) so that a front that is a single ideal point
(Target-3's SCARA at E_x = E_tau = 0) still grades a near miss instead of scoring it 0. A task
missing from ``REFERENCE`` uses this run's union. The last line:

    front: default D tpe-plain T nsga2 N random R

with the median ratio at equal wall time over tasks and seeds. ``--quick`` runs two tasks
(lighting, general_target3), three seeds, 20 s and 100 trials, in about 9 minutes.
The full run also reports, for Target-3 with 4 joints, the first trial of the default search
at which every target is within 1 mm with E_tau <= 1e-3 N m, on seeds 0-4 within the example's
budget (issue 12, point 4).

    python benchmarks/front.py [--quick] [--seconds 60] [--trials 300] [--out runs/front]
    python benchmarks/front.py --reference [--tasks lighting,monitor]   # the longer runs
    python benchmarks/front.py --reuse --rerun tpe   # the default's runs again, the others read back
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import argparse
import json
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
#: From the full run of 16 Dec 2026 (its reference front: the runs plus benchmarks/front_reference).
REFERENCE: dict[str, tuple[float, float]] = {
    "lighting": (1.238, 6.65), "monitor": (0.9086, 17.64), "general_target1": (0.4122, 30.26),
    "general_target3": (0.005, 0.001),
}
SEEDS = (0, 1, 2)
SCARA_TOL = (1e-3, 1e-3)  # every target within 1 mm [m]; E_tau at most 1e-3 [N m]
FLOOR = (1e-3, 1e-3)  # least reference point: [m] per target, [N m]
#: The longer runs of ``--reference``: (sampler, trials, seeds) per task.
LONG_RUNS = (("tpe", 2000, (10, 11)), ("nsga2", 4000, (10,)), ("random", 4000, (10,)))
REFERENCE_DIR = ROOT / "benchmarks" / "front_reference"


def load_reference(name: str) -> list[tuple[int, float, float]]:
    """The reference front of the longer runs (``--reference``), empty when not made."""
    path = REFERENCE_DIR / f"{name}.json"
    if not path.exists():
        return []
    return [(-1, x, t) for x, t in json.loads(path.read_text())["front"]]


def reference_point(name: str, front: list[tuple[int, float, float]]) -> tuple[float, float]:
    """1.1 x the nadir of ``front``, at least FLOOR (E_x's floor scaled by the task's targets)."""
    targets = len(cf.load_task(ROOT / "examples" / f"{name}.toml").targets)
    return (max(1.1 * max(x for _, x, _ in front), FLOOR[0] * targets),
            max(1.1 * max(t for _, _, t in front), FLOOR[1]))


def _reference_json(name: str, front: list[tuple[float, float]]) -> str:
    """The file of a reference front: its runs, then one (E_x [m], E_tau [N m]) point a line."""
    head = json.dumps({"task": name, "joints": TASKS[name], "runs": [[s, n, list(seeds)] for s, n, seeds in LONG_RUNS]})
    points = ",\n  ".join(json.dumps(list(p)) for p in front)
    return head[:-1] + ',\n "front": [\n  ' + points + "\n ]}\n"


def make_reference(tasks: tuple[str, ...], out: Path) -> None:
    """Run LONG_RUNS per task; write each reference front and print its reference point."""
    REFERENCE_DIR.mkdir(exist_ok=True)
    for name in tasks:
        union = load_reference(name)
        for sampler, trials, seeds in LONG_RUNS:
            for seed in seeds:
                r = search(name, sampler, seed, out / f"long_{name}_{sampler}_{seed}", None, trials)
                print(f"  {name} {sampler} seed {seed}: {r['trials']} trials {r['seconds']:.0f} s", flush=True)
                union += r["points"]
        front = sorted({union[k][1:] for k in cf.non_dominated([(x, t) for _, x, t in union])})
        (REFERENCE_DIR / f"{name}.json").write_text(_reference_json(name, front))
        ref = reference_point(name, [(-1, x, t) for x, t in front])
        print(f"{name}: {len(front)} points on the reference front, reference point ({ref[0]:.4g}, {ref[1]:.4g})")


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


def read_back(name: str, out: Path) -> dict | None:
    """A run this script made before in ``out`` (``--reuse``), or None when there is none."""
    if not (out / "study.journal").exists():
        return None
    task = cf.load_task(ROOT / "examples" / f"{name}.toml")
    if TASKS[name]:
        task = task.with_overrides(joints=(TASKS[name],))
    run = cf.open_run(out, task=task)
    trials = run.study.trials
    seconds = (trials[-1].datetime_complete - trials[0].datetime_start).total_seconds() if trials else 0.0
    return {"points": points(run), "seconds": seconds, "trials": len(run.trials())}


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
    parser.add_argument("--seconds", type=float, default=None, help="wall budget per run (default 60, quick 20)")
    parser.add_argument("--trials", type=int, default=None, help="trial budget per run (default 300, quick 100)")
    parser.add_argument("--out", default=str(ROOT / "runs" / "front"))
    parser.add_argument("--tasks", default=None, help="comma-separated task names (default all, quick two)")
    parser.add_argument("--samplers", default=",".join(SAMPLERS), help="comma-separated, of " + ", ".join(SAMPLERS))
    parser.add_argument("--no-scara", action="store_true", help="skip the SCARA check of the full run")
    parser.add_argument("--reuse", action="store_true",
                        help="read back the runs already in --out instead of making them again (not those of --rerun)")
    parser.add_argument("--rerun", default="", help="with --reuse: comma-separated samplers whose runs are made again")
    parser.add_argument("--reference", action="store_true", help="make the longer runs' reference fronts")
    args = parser.parse_args()
    samplers = tuple(args.samplers.split(","))
    seconds = args.seconds or (20.0 if args.quick else 60.0)
    trials = args.trials or (100 if args.quick else 300)
    tasks = tuple(args.tasks.split(",")) if args.tasks else QUICK_TASKS if args.quick else tuple(TASKS)
    out = Path(args.out)
    if args.reference:
        make_reference(tasks, out)
        return
    results: dict[tuple, dict] = {}
    for name in tasks:
        for seed in SEEDS:
            for sampler in samplers:
                key = (name, seed, sampler)
                folder = out / "_".join(map(str, key))
                r = read_back(name, folder) if args.reuse and sampler not in args.rerun.split(",") else None
                again = "" if r is None else "  (read back)"
                if r is None:
                    r = search(name, sampler, seed, folder, seconds, 100_000)
                results[key] = r
                short = "" if r["trials"] >= trials else f"  (fewer than {trials}: its equal-trials front is all of it)"
                print(f"  {name} seed {seed} {sampler:<9} {r['trials']:5d} trials {r['seconds']:6.1f} s{short}{again}",
                      flush=True)
    print()
    print(f"hypervolume / reference front's, at {seconds:g} s per run (time) and at its first {trials} trials (trials)")
    print(f"{'task':<17}{'mode':<8}" + "".join(f"{LABELS[s]:>11}" for s in samplers) + "   reference point")
    medians: dict[str, list[float]] = {s: [] for s in samplers}
    behind: list[str] = []  # tasks where the default's median is not above every other's
    made: dict[str, tuple[float, float]] = {}  # reference points computed here (not in REFERENCE)
    for name in tasks:
        union = load_reference(name) + [p for k, r in results.items() if k[0] == name for p in r["points"]]
        front = [union[i] for i in cf.non_dominated([(x, t) for _, x, t in union])]
        ref = REFERENCE.get(name)
        if ref is None:
            ref = made[name] = reference_point(name, front)
        best = ratio(front, ref, 1.0)
        for mode, last in (("time", None), ("trials", trials)):
            row = {s: [ratio([p for p in results[name, seed, s]["points"] if last is None or p[0] < last], ref, best)
                       for seed in SEEDS] for s in samplers}
            if mode == "time":
                at_time = row
                for s in samplers:
                    medians[s] += row[s]
                if "tpe" in row and _behind(row):
                    behind.append(name)
            print(f"{name:<17}{mode:<8}" + "".join(f"{statistics.median(row[s]):>11.3f}" for s in samplers)
                  + f"   ({ref[0]:.4g} m, {ref[1]:.4g} N m)")
        print(f"{'':<17}{'seeds':<8}" + "  ".join(" ".join(f"{v:.2f}" for v in at_time[s]) for s in samplers)
              + "   (time, per seed)")
    if made:
        print("reference points of this run (for REFERENCE): "
              + ", ".join(f'"{k}": ({x:.4g}, {t:.4g})' for k, (x, t) in made.items()))
    if "tpe" in samplers:
        d = statistics.median(medians["tpe"])
        print(f"goal: D >= 0.95 {'met' if d >= 0.95 else 'NOT met'} (D = {d:.3f}); default above the others "
              f"on every task: {'yes' if not behind else 'no, not on ' + ', '.join(behind)}")
    if not args.quick and not args.no_scara:
        hits = [first_scara(seed, out / f"scara_{seed}") for seed in range(5)]
        print("scara (Target-3, 4 joints, default search, first trial within 1 mm and 1e-3 N m), seeds 0-4: "
              + " ".join("-" if h is None else str(h) for h in hits))
    print("front: " + " ".join(f"{LABELS[s]} {statistics.median(medians[s]):.3f}" for s in samplers))


def _behind(row: dict[str, list[float]]) -> bool:
    """The default's median is not above another's. A tie at 1 (both found the whole reference
    front) is not behind: nothing can be above it."""
    mine = statistics.median(row["tpe"])
    others = [statistics.median(v) for s, v in row.items() if s != "tpe"]
    return any(o > mine + 1e-9 or (o >= mine - 1e-9 and mine < 1.0 - 1e-9) for o in others)


if __name__ == "__main__":
    main()
