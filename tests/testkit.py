"""Helpers shared by the tests: catalogs loaded once, random assemblies by seed."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from hypothesis import strategies as st

from grammar import Assembly, Grammar, derive, load_catalog, resolve_catalog_path


@lru_cache(maxsize=None)
def grammar_of(name: str) -> Grammar:
    """The grammar of a shipped catalog, loaded once per test session."""
    return Grammar(load_catalog(resolve_catalog_path(name)))


def assembly(catalog: str, seed: int, joints: int, base_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Assembly:
    """A uniformly random assembly of ``catalog`` with ``joints`` joints, fixed by ``seed``."""
    g = grammar_of(catalog)
    return derive(g, g.random(np.random.default_rng(seed), joints), base_xyz)


def design_strategies(min_payload: float, max_payload: float) -> dict[str, st.SearchStrategy]:
    """Hypothesis arguments for a random assembly: catalog, seed, joints, base [m], payload [kg]
    (0, or in [min_payload, max_payload])."""
    return dict(
        catalog=st.sampled_from(["actuator_module", "general"]),
        seed=st.integers(0, 2**32 - 1),
        joints=st.integers(1, 6),
        base=st.tuples(*[st.floats(-1.0, 1.0)] * 3),
        payload=st.one_of(st.just(0.0), st.floats(min_payload, max_payload)),
    )


def two_joint_task(name: str, trials: int, targets: tuple[tuple[float, float, float], ...] = ((0.15, 0.05, 0.30),)) -> str:
    """A small actuator-module task file's text: 2 joints, random sampler, seed 5, the base on a
    0.2 m line: cheap enough for the tests that kill, resume and share studies."""
    lines = [f'name = "{name}"', 'catalog = "actuator_module"', "[base]", "x = [-0.2, 0.0]", "y = [0.0, 0.0]",
             "z = [0.0, 0.0]", "[search]", "joints = [2]", f"trials = {trials}", "seed = 5", 'sampler = "random"']
    for p in targets:
        lines += ["[[targets]]", f"position = [{p[0]}, {p[1]}, {p[2]}]"]
    return "\n".join(lines) + "\n"
