"""What a trial costs as the number of targets grows: the default search against the random sampler.

A lighting-like task (examples/lighting.toml's catalog, base box, payload and desk surface, 3
joints) with T targets drawn uniformly (fixed seed) in the box around lighting's nine, where its
designs reach. For each T in ``--targets`` both samplers run as the command a user types,
``python -m configurator solve TASK --trials K --seed 0 --quiet --no-recording``, in a subprocess:

- ``tpe``    the default search: every proposal refined (kinematics/_refine.py), then evaluated;
- ``random`` Optuna's random sampler, no refinement: the evaluation alone, the baseline.

Per run, from the run's study: ``first`` the first trial's duration (it compiles whatever the
compiled-function cache does not hold yet) and ``mean`` the mean of the other trials'. All runs
of one benchmark share one fresh cache folder (``CONFIGURATOR_CACHE``), warmed by a 1-target
random run, so the IK is compiled before the first row and each ``first`` shows only what that
T adds. Then one ``tpe`` run at ``--memory-targets`` (1000) targets and 2 trials, and its peak
resident memory: ``ru_maxrss`` of that child process (its compiler runs included), from
``os.wait4``. Wall times depend on the machine's load: compare the rows of one run.

``--code PATH`` runs another checkout's configurator (e.g. ``git archive main | tar -x -C DIR``)
for a before/after in the same session; ``--max-tpe-targets`` skips the default search above a
target count (the code before issue 19 compiled the refinement per target count: 47 s at 30,
more than 590 s at 100). The last line:

    targets: first100 F s mean-ratio R memory1000 M GB

F the first tpe trial at 100 targets, R its mean trial over the 10-target one, M the peak memory
at ``--memory-targets`` (goals: F <= 30 s, R <= 10, M < 1 GB).

    python benchmarks/targets.py [--targets 1,10,30,100,300] [--trials 8] [--memory-targets 1000]
        [--code PATH] [--max-tpe-targets N]

Measured 2026-12-18 (2-core machine, load ~7), tpe first / mean trial [s] at 1, 10, 30, 100, 300
targets: 1.80/0.013, 0.29/0.013, 0.48/0.029, 0.36/0.084, 0.56/0.140 (random: mean 0.014, 0.020,
0.014, 0.028, 0.084); 1000 targets: trials 1.23 and 0.69 s, 0.14 GB. The code before (per target
count compiled): 2.07/0.018, 4.02/0.022, 74.4/0.090 at 1, 10, 30 targets.
"""

from __future__ import annotations

import sys
from pathlib import Path

# Run as a script, this folder is first on sys.path and its grammar.py would shadow the package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse
import json
import os
import subprocess
import tempfile
import time

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
#: [m] lighting's nine targets span x 0.2-0.3, y -0.12-0.12, z 0.28-0.40; these boxes hold them
LOW, HIGH = np.array([0.18, -0.15, 0.26]), np.array([0.32, 0.15, 0.42])
TASK = """name = "targets_{count}"
catalog = "actuator_module"
[base]
x = [-1.0, 0.0]
y = [-1.0, 1.0]
z = [-1.0, 0.0]
[search]
joints = [3]
trials = 8
seed = 0
[payload]
mass = 0.3
[environment]
surface = true
"""


def write_task(folder: Path, count: int, seed: int) -> Path:
    points = np.random.default_rng(seed).uniform(LOW, HIGH, size=(count, 3))
    path = folder / f"targets_{count}.toml"
    path.write_text(TASK.format(count=count)
                    + "".join(f"[[targets]]\nposition = [{x:.4f}, {y:.4f}, {z:.4f}]\n" for x, y, z in points))
    return path


def solve(code: Path, task: Path, sampler: str, trials: int, out: Path, cache: Path) -> dict:
    """Run the CLI of the checkout ``code``; per-trial durations [s], wall time and peak memory."""
    command = [sys.executable, "-m", "configurator", "solve", str(task), "--trials", str(trials), "--seed", "0",
               "--sampler", sampler, "--out", str(out), "--quiet", "--no-recording"]
    env = {**os.environ, "CONFIGURATOR_CACHE": str(cache), "PYTHONPATH": str(code)}
    env.pop("CONFIGURATOR_JIT", None)
    with tempfile.TemporaryFile() as errors:
        started = time.perf_counter()
        child = subprocess.Popen(command, cwd=code, env=env, stdout=subprocess.DEVNULL, stderr=errors)
        _, status, usage = os.wait4(child.pid, 0)  # this child's own peak memory, not the others'
        wall = time.perf_counter() - started
        child.returncode = os.waitstatus_to_exitcode(status)
        if child.returncode != 0:
            errors.seek(0)
            last = errors.read().decode(errors="replace").strip().splitlines()[-1:]
            raise SystemExit(f"{' '.join(command)} failed ({child.returncode}): {last}")
    durations = _durations(code, out, env)
    return {"wall": wall, "trials": durations, "maxrss_gb": usage.ru_maxrss * 1024 / 1e9}


def _durations(code: Path, out: Path, env: dict) -> list[float]:
    """Trial durations [s] in trial order, read by the same checkout that wrote the study."""
    script = ("import json, sys, configurator as cf\n"
              "rows = sorted(cf.open_run(sys.argv[1]).study.get_trials(deepcopy=False), key=lambda t: t.number)\n"
              "print(json.dumps([(t.datetime_complete - t.datetime_start).total_seconds() for t in rows]))\n")
    done = subprocess.run([sys.executable, "-c", script, str(out)], cwd=code, env=env, capture_output=True, text=True,
                          check=True)
    return json.loads(done.stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", default="1,10,30,100,300")
    parser.add_argument("--trials", type=int, default=8)
    parser.add_argument("--memory-targets", type=int, default=1000, help="0 skips the memory run")
    parser.add_argument("--code", type=Path, default=ROOT, help="the checkout whose configurator runs")
    parser.add_argument("--max-tpe-targets", type=int, default=None)
    parser.add_argument("--seed", type=int, default=0, help="of the targets")
    args = parser.parse_args()
    counts = [int(c) for c in args.targets.split(",")]
    code = args.code.resolve()
    first100 = mean_ratio = memory = float("nan")
    with tempfile.TemporaryDirectory(prefix="targets-") as tmp:
        folder, cache = Path(tmp), Path(tmp) / "cache"
        solve(code, write_task(folder, 1, args.seed), "random", 1, folder / "warm", cache)
        print(f"code {code}; {args.trials} trials per run, 3 joints, targets seed {args.seed}")
        print(f"{'targets':>8}{'tpe first s':>13}{'tpe mean s':>12}{'random first s':>16}{'random mean s':>15}")
        mean = {}
        for count in counts:
            task = write_task(folder, count, args.seed)
            row = {}
            for sampler in ("tpe", "random"):
                if sampler == "tpe" and args.max_tpe_targets is not None and count > args.max_tpe_targets:
                    row[sampler] = (float("nan"), float("nan"))
                    continue
                r = solve(code, task, sampler, args.trials, folder / f"{sampler}_{count}", cache)
                row[sampler] = (r["trials"][0], float(np.mean(r["trials"][1:])))
            mean[count] = row["tpe"][1]
            if count == 100:
                first100 = row["tpe"][0]
            print(f"{count:>8}{row['tpe'][0]:>13.2f}{row['tpe'][1]:>12.3f}{row['random'][0]:>16.2f}"
                  f"{row['random'][1]:>15.3f}", flush=True)
        if 100 in mean and 10 in mean:
            mean_ratio = mean[100] / mean[10]
        if args.memory_targets:
            task = write_task(folder, args.memory_targets, args.seed)
            r = solve(code, task, "tpe", 2, folder / "memory", cache)
            memory = r["maxrss_gb"]
            print(f"{args.memory_targets} targets, tpe, 2 trials: wall {r['wall']:.1f} s, trials "
                  f"{', '.join(f'{d:.2f}' for d in r['trials'])} s, peak memory {memory:.2f} GB")
    print(f"targets: first100 {first100:.1f} s mean-ratio {mean_ratio:.2f} memory{args.memory_targets} {memory:.2f} GB")


if __name__ == "__main__":
    main()
