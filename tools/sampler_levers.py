"""What each sampler and storage lever costs per trial, on lighting's search space (issue 12, point 2).

An internal measurement (it builds samplers and search spaces the public API does not expose), so
it lives in tools/, not benchmarks/ (which uses only the public API). ``benchmarks/search.py``
measures what the command costs as a whole.

Sampler levers: every configuration gets the same history (trials drawn at random in the real
search space, with objective values from a fixed pseudo-random cloud, so cost not quality is
measured), then draws ``--window`` more trials at two study sizes; the table gives ms per trial
for the sampler alone (ask + the space's suggestions + tell, in memory). Storage levers: a
negligible sampler (random) and an objective that only sets this project's trial attributes, on
a journal file through ``study.optimize`` (one write per attribute) and through this project's
loop (one write per trial), with the full result attribute and without it.

    python tools/sampler_levers.py [--sizes 100,1000] [--window 30] [--rustuna PATH]

``--rustuna PATH`` adds rustuna's TPE (installed under PATH, e.g. by pip --target) through its
Optuna adapter; the project does not depend on it.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import argparse
import json
import tempfile
import time
import warnings

import numpy as np
import optuna

from configurator.search._loop import MirroredLoop
from configurator.search._sampler import RefitTPE
from configurator.search._space import DesignSpace
from configurator.task._task import load_task
from grammar import Grammar, load_catalog

ROOT = Path(__file__).resolve().parent.parent
DIRECTIONS = ["minimize", "minimize"]


def tpe(**kw):
    def make(seed: int) -> optuna.samplers.TPESampler:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return optuna.samplers.TPESampler(seed=seed, **kw)

    return make


def configurations(rustuna: str | None) -> dict:
    out = {
        "plain: multivariate group (tpe-plain)": (tpe(multivariate=True, group=True), True),
        "  constant_liar=False": (tpe(multivariate=True, group=True, constant_liar=False), True),
        "  n_ei_candidates=8": (tpe(multivariate=True, group=True, n_ei_candidates=8), True),
        "  group=False": (tpe(multivariate=True, group=False), True),
        "  multivariate=False (Optuna 5 MO default)": (tpe(), True),
        "  fewer parameters (no base/lengths)": (tpe(multivariate=True, group=True), False),
        "RefitTPE, refit every trial": (lambda seed: RefitTPE(seed=seed, refit_fraction=0.0), False),
        "RefitTPE 10 % (default, tpe)": (lambda seed: RefitTPE(seed=seed), False),
    }
    if rustuna:
        sys.path.insert(0, rustuna)
        import rustuna as rt
        from rustuna.converter import ToOptunaSampler

        out["rustuna TPESampler (adapter)"] = (lambda seed: ToOptunaSampler(rt.samplers.TPESampler(seed=seed)), True)
    return out


def history(space: DesignSpace, n: int) -> list[optuna.trial.FrozenTrial]:
    study = optuna.create_study(directions=DIRECTIONS, sampler=optuna.samplers.RandomSampler(seed=1))
    rng = np.random.default_rng(2)
    for _ in range(n):
        trial = study.ask()
        space.suggest(trial)
        e_x = rng.exponential(1.0)
        study.tell(trial, (e_x, rng.exponential(1.0) / (1.0 + e_x)))
    return study.get_trials()


def sampler_ms(make, space: DesignSpace, past: list, window: int) -> float:
    study = optuna.create_study(directions=DIRECTIONS, sampler=make(0))
    study.add_trials(past)
    rng = np.random.default_rng(3)
    started = time.process_time()
    for _ in range(window):
        trial = study.ask()
        space.suggest(trial)
        study.tell(trial, (rng.exponential(1.0), rng.exponential(1.0)))
    return 1e3 * (time.process_time() - started) / window


def storage_ms(tmp: Path, loop: bool, big: bool, trials: int) -> float:
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    path = tmp / f"s-{loop}-{big}.journal"
    study = optuna.create_study(storage=JournalStorage(JournalFileBackend(str(path))), directions=DIRECTIONS,
                                sampler=optuna.samplers.RandomSampler(seed=0))
    result = {"targets": [{"q": [0.1] * 3, "reached": [0.2] * 3, "torque": [0.3] * 3, "position": [0.4] * 3}] * 9}
    payload = json.loads(json.dumps(result)) if big else {}

    def objective(trial: optuna.Trial) -> tuple[float, float]:
        for k in range(10):
            trial.suggest_categorical(f"c{k}", ["a", "b", "c"])
        trial.set_user_attr("design", {"base": "x", "links": ["a"] * 3})
        trial.set_user_attr("result", payload)
        trial.set_user_attr("eval_seconds", 0.01)
        trial.set_user_attr("proposal", "k" * 120)
        trial.set_constraint("overlap", 0.0)
        return 1.0, 1.0

    started = time.perf_counter()
    if loop:
        MirroredLoop(study).run(objective, trials)
    else:
        study.optimize(objective, n_trials=trials)
    return 1e3 * (time.perf_counter() - started) / trials


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="100,1000")
    parser.add_argument("--window", type=int, default=30)
    parser.add_argument("--rustuna", default=None)
    args = parser.parse_args()
    optuna.logging.set_verbosity(optuna.logging.ERROR)
    sizes = [int(s) for s in args.sizes.split(",")]
    task = load_task(ROOT / "examples" / "lighting.toml")
    grammar = Grammar(load_catalog(task.catalog_path))
    spaces = {True: DesignSpace(grammar, task), False: DesignSpace(grammar, task, refine=True, propose_continuous=False)}
    pasts = {(full, n): history(spaces[full], n) for full in spaces for n in sizes}
    print(f"sampler CPU ms per trial (ask + suggest + tell, in memory), window {args.window} trials after n trials")
    print(f"{'configuration':<44}" + "".join(f"{'n=' + str(n):>10}" for n in sizes) + f"{'growth':>8}")
    for name, (make, full) in configurations(args.rustuna).items():
        window = args.window if "RefitTPE 10" not in name else max(args.window, sizes[-1] // 10)
        ms = [sampler_ms(make, spaces[full], pasts[full, n], window) for n in sizes]
        print(f"{name:<44}" + "".join(f"{v:>10.1f}" for v in ms) + f"{ms[-1] / ms[0]:>8.2f}", flush=True)
    print()
    print("storage, journal file, random sampler, 60 trials: wall ms per trial")
    with tempfile.TemporaryDirectory() as tmp:
        for loop in (False, True):
            for big in (True, False):
                label = ("one write a trial (MirroredLoop)" if loop else "study.optimize (a write per attribute)")
                print(f"{label:<44}{'full result attr' if big else 'small attrs':>18}{storage_ms(Path(tmp), loop, big, 60):>10.1f}")


if __name__ == "__main__":
    main()
