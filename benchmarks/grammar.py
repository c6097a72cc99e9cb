"""Time the grammar's per-candidate work: derive, chain, overlap check and URDF export.

For both shipped catalogs and 3 and 6 joints, each repetition draws one random derivation and
times, in milliseconds:

- derive:         ``Grammar.random`` and ``derive`` (the assembly graph);
- chain:          ``Assembly.chain()`` (the serial chain the solver uses);
- overlap:        ``check_overlaps`` (every pair of part boxes);
- xacro_document: the ``.urdf.xacro`` document of part macros;
- expand_xacro:   its expansion to URDF with the xacro package;
- instructions:   ``assembly_instructions`` from the document (not part of the totals).

The table gives medians per step; ``total`` is the median over repetitions of
derive + chain + overlap (what the search does per candidate), ``with xacro`` the same plus
xacro_document + expand_xacro (the URDF: one writer, done only for designs written out). Run
from the repository root:

    .venv/bin/python benchmarks/grammar.py [--reps N] [--seed S]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from grammar import (  # noqa: E402
    Grammar,
    assembly_instructions,
    check_overlaps,
    derive,
    expand_xacro,
    load_catalog,
    resolve_catalog_path,
    xacro_document,
)

STEPS = ("derive", "chain", "overlap", "xacro_document", "expand_xacro", "instructions")
CATALOGS = ("actuator_module", "general")
JOINTS = (3, 6)
PAYLOAD = 0.5  # [kg], so that the payload link is exported too


def one(grammar: Grammar, rng: np.random.Generator, joints: int) -> dict[str, float]:
    """Seconds per step for one random assembly."""
    clock = time.perf_counter
    t = {}
    t0 = clock()
    assembly = derive(grammar, grammar.random(rng, joints), tuple(rng.uniform(-0.5, 0.5, 3)))
    t1 = clock()
    assembly.chain()
    t2 = clock()
    check_overlaps(assembly)
    t3 = clock()
    document = xacro_document(assembly, PAYLOAD)
    t4 = clock()
    expand_xacro(document)
    t5 = clock()
    assembly_instructions(document)
    t6 = clock()
    for name, (a, b) in zip(STEPS, [(t0, t1), (t1, t2), (t2, t3), (t3, t4), (t4, t5), (t5, t6)]):
        t[name] = b - a
    return t


def run(reps: int, seed: int) -> list[tuple[str, int, dict[str, float], float, float]]:
    rows = []
    for catalog in CATALOGS:
        grammar = Grammar(load_catalog(resolve_catalog_path(catalog)))
        for joints in JOINTS:
            rng = np.random.default_rng([seed, joints])
            for _ in range(3):  # warm up caches and lazy imports
                one(grammar, rng, joints)
            samples = [one(grammar, rng, joints) for _ in range(reps)]
            ms = {k: 1e3 * float(np.median([s[k] for s in samples])) for k in STEPS}
            common = ("derive", "chain", "overlap")
            total = 1e3 * float(np.median([sum(s[k] for k in common) for s in samples]))
            with_xacro = 1e3 * float(np.median([sum(s[k] for k in common) + s["xacro_document"] + s["expand_xacro"]
                                                for s in samples]))
            rows.append((catalog, joints, ms, total, with_xacro))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--reps", type=int, default=300, help="random assemblies per catalog and joint count")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    rows = run(args.reps, args.seed)
    head = ["catalog", "joints", *STEPS, "total", "with xacro"]
    print(f"median ms per step over {args.reps} random assemblies each (payload {PAYLOAD} kg)")
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join(["---"] * 2 + ["---:"] * (len(head) - 2)) + "|")
    for catalog, joints, ms, total, with_xacro in rows:
        cells = [catalog, str(joints), *(f"{ms[k]:.3f}" for k in STEPS), f"{total:.3f}", f"{with_xacro:.3f}"]
        print("| " + " | ".join(cells) + " |")
    print(f"({time.perf_counter() - start:.1f} s)")
    actuator = {joints: (total, wx) for catalog, joints, _, total, wx in rows if catalog == "actuator_module"}
    (a, b), (c, d) = actuator[3], actuator[6]
    print(f"grammar: 3 joints {a:.2f} ms ({b:.2f} ms with xacro), 6 joints {c:.2f} ms ({d:.2f} ms with xacro)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
