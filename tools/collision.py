"""What the collision checks at every posture cost: a search on a task with them on and off.

Two measurements in the same run, both on the same task (default examples/lighting.toml):

- search: ``--trials`` trials of the task's sampler (in-memory storage, same seed), wall-clock
  seconds with the checks on (self at every IK posture, environment, clearance) and off
  (self-overlap at the zero posture only, the behaviour before the checks existed);
- evaluation: the same ``--designs`` random designs evaluated both ways, ms per design.

Each is repeated ``--reps`` times, alternating off/on, and the medians are compared; the ratio
on/off is printed. The issue's bound is 1.3 for the search. It lives in tools/, not benchmarks/,
because the "off" baseline swaps the search's evaluation for the old one through private names
(benchmarks/ use the public API only). Run from the repository root:

    .venv/bin/python tools/collision.py [--task examples/lighting.toml] [--trials 300]
"""

from __future__ import annotations

import argparse
import functools
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import optuna  # noqa: E402

from configurator.evaluation import _candidate  # noqa: E402
from configurator.evaluation._design import Design  # noqa: E402
from configurator.search import _search, _workers  # noqa: E402
from configurator.task._task import load_task  # noqa: E402
from grammar import Grammar, load_catalog  # noqa: E402


def search_seconds(task, trials: int, collisions: bool) -> float:
    """Wall-clock [s] of ``trials`` trials of the task's sampler with the checks on or off."""
    original = _search.evaluate_design
    _search.evaluate_design = functools.partial(_candidate.evaluate_design, collisions=collisions)
    try:
        storage = optuna.storages.InMemoryStorage()
        study = _workers.create_study(task, storage, _search.make_sampler(task.sampler, task.seed))
        objective = _search.Objective(task, Grammar(load_catalog(task.catalog_path)))
        started = time.perf_counter()
        study.optimize(objective, n_trials=trials, catch=(Exception,))
        return time.perf_counter() - started
    finally:
        _search.evaluate_design = original


def evaluation_ms(task, designs: list[Design], grammar: Grammar, collisions: bool) -> float:
    started = time.perf_counter()
    for d in designs:
        _candidate.evaluate_design(grammar, task, d, collisions=collisions)
    return 1e3 * (time.perf_counter() - started) / len(designs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="examples/lighting.toml")
    parser.add_argument("--trials", type=int, default=300)
    parser.add_argument("--designs", type=int, default=100)
    parser.add_argument("--reps", type=int, default=2)
    args = parser.parse_args()
    optuna.logging.set_verbosity(optuna.logging.ERROR)
    task = load_task(args.task)
    grammar = Grammar(load_catalog(task.catalog_path))
    rng = np.random.default_rng(0)
    lo, hi = np.array(task.base_ranges).T
    designs = [Design(grammar.random(rng, task.joints[0]), tuple(rng.uniform(lo, hi))) for _ in range(args.designs)]
    evaluation_ms(task, designs[:5], grammar, True)  # compile the IK once, outside the timing
    timing: dict[str, dict[bool, list[float]]] = {"search": {False: [], True: []}, "evaluation": {False: [], True: []}}
    for _ in range(args.reps):
        for collisions in (False, True):
            timing["evaluation"][collisions].append(evaluation_ms(task, designs, grammar, collisions))
            timing["search"][collisions].append(search_seconds(task, args.trials, collisions))
    print(f"{task.name}: {args.trials} trials ({task.sampler}), {args.designs} designs, {args.reps} reps, medians")
    print("| measurement | checks off | checks on | on / off |")
    print("|---|---|---|---|")
    for name, unit in (("search", "s"), ("evaluation", "ms a design")):
        off, on = (statistics.median(timing[name][c]) for c in (False, True))
        print(f"| {name} | {off:.3g} {unit} | {on:.3g} {unit} | {on / off:.2f} |")


if __name__ == "__main__":
    main()
