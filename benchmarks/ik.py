"""IK speed and success against an IPOPT baseline on the same targets, in the same run.

For both shipped catalogs and 3, 4 and 6 joints: ``--assemblies`` random assemblies (random base
position, random payload 0..1 kg), each with ``--targets`` reachable position targets (the FK of
random joint angles within the limits). Per case:

- project:  ``configurator.solve_ik`` on the assembly's targets in one call (the search's use:
            one call per candidate), default options (torque phase included);
- baseline: one ``casadi.nlpsol('ipopt')`` solve per target from q = 0, objective
            ||p_world_ee(q) - x_ref||^2, bounds = joint limits, print_level 0; the NLP is built
            once per joint count with the chain and the target as parameters.

Success = position error < 1 mm. Times are wall-clock, after a warm-up (the one-time compile is
not counted). The last line reads ``ik: success <S>% speedup <X>x``: S the project's success
over all cases, X = baseline time per target / project time per target. Run from the root:

    .venv/bin/python benchmarks/ik.py [--assemblies 20] [--targets 10] [--seed 0]
"""

from __future__ import annotations

import sys
from pathlib import Path

# Run as a script, this folder is first on sys.path and its grammar.py would shadow the package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse
import time
from functools import lru_cache

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import grammar  # noqa: E402
from configurator import Target, kinematics_function, pack_chain, solve_ik  # noqa: E402

SUCCESS = 1e-3  #: [m]


@lru_cache(maxsize=None)
def ipopt_solver(dof: int) -> ca.Function:
    """One NLP per joint count: min ||p(q) - x_ref||^2 over q in the limits, chain as parameter."""
    kin = kinematics_function(dof)
    q = ca.SX.sym("q", dof)
    params, x_ref = ca.SX.sym("params", kin.numel_in(1)), ca.SX.sym("x_ref", 3)
    r = kin(q, params)[0][:3, 3] - x_ref
    nlp = {"x": q, "p": ca.vertcat(params, x_ref), "f": ca.dot(r, r)}
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"}
    return ca.nlpsol("baseline", "ipopt", nlp, opts)


def baseline(chain: grammar.SerialChain, x: np.ndarray) -> np.ndarray:
    """Position errors [m] of one IPOPT solve per target from q = 0."""
    solver, params = ipopt_solver(chain.dof), pack_chain(chain)
    errors = []
    for x_ref in x:
        sol = solver(x0=np.zeros(chain.dof), p=np.concatenate([params, x_ref]), lbx=chain.lower, ubx=chain.upper)
        q = np.array(sol["x"]).reshape(-1)
        errors.append(np.linalg.norm(chain.T_world_ee(q)[:3, 3] - x_ref))
    return np.array(errors)


def cases(catalog: str, joints: int, assemblies: int, targets: int, rng: np.random.Generator):
    g = grammar.Grammar(grammar.load_catalog(grammar.resolve_catalog_path(catalog)))
    for _ in range(assemblies):
        base = tuple(rng.uniform(-0.5, 0.5, 3))
        chain = grammar.derive(g, g.random(rng, joints), base).chain().with_payload(float(rng.uniform(0.0, 1.0)))
        q = rng.uniform(chain.lower, chain.upper, size=(targets, joints))
        yield chain, np.array([chain.T_world_ee(qi)[:3, 3] for qi in q])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--assemblies", type=int, default=20)
    parser.add_argument("--targets", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    rows = []
    total = {"n": 0, "ok": 0, "base_ok": 0, "t": 0.0, "base_t": 0.0}
    for catalog in ("general", "actuator_module"):
        for joints in (3, 4, 6):
            data = list(cases(catalog, joints, args.assemblies, args.targets, rng))
            solve_ik(data[0][0], [Target(x) for x in data[0][1]])  # warm-up: compile or load
            baseline(data[0][0], data[0][1][:1])
            n = ok = base_ok = 0
            t = base_t = 0.0
            for chain, x in data:
                targets = [Target(xi) for xi in x]
                start = time.perf_counter()
                sol = solve_ik(chain, targets)
                t += time.perf_counter() - start
                start = time.perf_counter()
                base_errors = baseline(chain, x)
                base_t += time.perf_counter() - start
                n += len(x)
                ok += int(np.sum(sol.position_error < SUCCESS))
                base_ok += int(np.sum(base_errors < SUCCESS))
            rows.append((catalog, joints, n, 1e3 * t / n, 100.0 * ok / n, 1e3 * base_t / n, 100.0 * base_ok / n))
            for key, value in (("n", n), ("ok", ok), ("base_ok", base_ok), ("t", t), ("base_t", base_t)):
                total[key] += value
    print(f"{'catalog':<16} {'joints':>6} {'targets':>7} | {'project ms/target':>17} {'success %':>9} |"
          f" {'IPOPT ms/target':>15} {'success %':>9} | {'speedup':>7}")
    for catalog, joints, n, ms, ok, base_ms, base_ok in rows:
        print(f"{catalog:<16} {joints:>6} {n:>7} | {ms:>17.3f} {ok:>9.1f} | {base_ms:>15.3f} {base_ok:>9.1f} |"
              f" {base_ms / ms:>6.1f}x")
    n = total["n"]
    ms, base_ms = 1e3 * total["t"] / n, 1e3 * total["base_t"] / n
    print(f"{'all':<16} {'':>6} {n:>7} | {ms:>17.3f} {100.0 * total['ok'] / n:>9.1f} | {base_ms:>15.3f}"
          f" {100.0 * total['base_ok'] / n:>9.1f} | {base_ms / ms:>6.1f}x")
    print(f"ik: success {100.0 * total['ok'] / n:.1f}% speedup {base_ms / ms:.1f}x")


if __name__ == "__main__":
    main()
