"""Search speed and quality on examples/lighting.toml, against Optuna baselines in the same run.

Prints, for the project's search (multivariate grouped TPE) at the full budget: trials per
second split into sampler time (everything but evaluation: sampling, storage) and evaluation
time, next to Optuna's default ``TPESampler()``; the hypervolume at 250, 500 and 1000 trials of
the project's search, ``RandomSampler`` and ``NSGAIISampler`` at equal budgets and seeds; and the
share of a solve that writing the Rerun recording takes. The last line reads
``search: <T> trials/s hv500 <H> random <R> nsga2 <N>``.

The hypervolume is normalised: objectives are divided by a reference point, 1.1 x the nadir of
the best front found by all samplers together in this run, so 1.0 would be a single design with
zero error and zero torque.

    python benchmarks/search.py [--trials 1000] [--task examples/lighting.toml] [--seed 0]
"""

from __future__ import annotations

import sys
from pathlib import Path

# Run as a script, this folder is first on sys.path and its grammar.py would shadow the package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse
import tempfile
import time

import numpy as np

from configurator.results._pareto import hypervolume, non_dominated
from configurator.results._results import records
from configurator.search._search import ATTR_EVAL_SECONDS
from configurator.search._workers import SearchSettings, run_search
from configurator.task._task import load_task, with_overrides
from grammar import Grammar, load_catalog

ROOT = Path(__file__).resolve().parent.parent
CHECKPOINTS = (250, 500, 1000)


def run(task, sampler: str, workdir: Path) -> dict:
    run_dir = workdir / sampler
    run_dir.mkdir()
    started = time.perf_counter()
    study = run_search(task, run_dir, SearchSettings(sampler=sampler))
    wall = time.perf_counter() - started
    trials = study.get_trials(deepcopy=False)
    evaluation = sum(t.user_attrs.get(ATTR_EVAL_SECONDS, 0.0) for t in trials)
    rows = records(study)
    points = [(r.number, r.result.e_x, r.result.e_tau) for r in rows if r.feasible]
    return {"wall": wall, "eval": evaluation, "n": len(trials), "points": points, "study": study, "dir": run_dir}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default=str(ROOT / "examples" / "lighting.toml"))
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    task = with_overrides(load_task(args.task), trials=args.trials, seed=args.seed)
    checkpoints = [c for c in CHECKPOINTS if c <= args.trials] or [args.trials]

    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        results = {s: run(task, s, workdir) for s in ("tpe", "tpe-default", "random", "nsga2")}

        grammar = Grammar(load_catalog(task.catalog_path))
        from configurator.recording._recording import record_run

        started = time.perf_counter()
        record_run(results["tpe"]["dir"], task, grammar, results["tpe"]["study"])
        recording = time.perf_counter() - started

    # Reference point: 1.1 x the nadir of the best front all samplers found together. The worst
    # feasible point would sit metres away from any useful design and make every hypervolume ~1.
    every = np.array([(x, t) for r in results.values() for _, x, t in r["points"]])
    best = every[non_dominated(every)]
    ref = 1.1 * best.max(axis=0) + 1e-9

    def hv(sampler: str, budget: int) -> float:
        pts = [(x / ref[0], t / ref[1]) for n, x, t in results[sampler]["points"] if n < budget]
        return hypervolume(pts, (1.0, 1.0)) if pts else 0.0

    print(f"task {Path(args.task).name}, {args.trials} trials, seed {args.seed}, reference point "
          f"E_x {ref[0]:.3f} m, E_tau {ref[1]:.3f} N m")
    print()
    print(f"{'sampler':<28}{'trials/s':>10}{'ms/trial':>10}{'sampler ms':>12}{'eval ms':>10}")
    labels = {"tpe": "project TPE (multivariate)", "tpe-default": "TPESampler() default",
              "random": "RandomSampler", "nsga2": "NSGAIISampler"}
    for s, r in results.items():
        per = 1000 * r["wall"] / r["n"]
        ev = 1000 * r["eval"] / r["n"]
        print(f"{labels[s]:<28}{r['n'] / r['wall']:>10.1f}{per:>10.1f}{per - ev:>12.1f}{ev:>10.1f}")
    print()
    print(f"{'hypervolume':<28}" + "".join(f"{'@' + str(c):>10}" for c in checkpoints))
    for s in results:
        print(f"{labels[s]:<28}" + "".join(f"{hv(s, c):>10.3f}" for c in checkpoints))
    print()
    tpe = results["tpe"]
    share = recording / (tpe["wall"] + recording)
    print(f"recording: {recording:.2f} s for {tpe['n']} candidates, {100 * share:.1f}% of the solve")
    h500 = min(500, args.trials)
    print(f"search: {tpe['n'] / tpe['wall']:.1f} trials/s hv500 {hv('tpe', h500):.3f} "
          f"random {hv('random', h500):.3f} nsga2 {hv('nsga2', h500):.3f}")


if __name__ == "__main__":
    main()
