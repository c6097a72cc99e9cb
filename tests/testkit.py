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
