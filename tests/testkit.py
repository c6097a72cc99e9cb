"""Helpers shared by the tests: catalogs loaded once, random assemblies by seed."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from grammar import Assembly, Grammar, derive, load_catalog, resolve_catalog_path


@lru_cache(maxsize=None)
def grammar_of(name: str) -> Grammar:
    """The grammar of a shipped catalog, loaded once per test session."""
    return Grammar(load_catalog(resolve_catalog_path(name)))


def assembly(catalog: str, seed: int, joints: int, base_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Assembly:
    """A uniformly random assembly of ``catalog`` with ``joints`` joints, fixed by ``seed``."""
    g = grammar_of(catalog)
    return derive(g, g.random(np.random.default_rng(seed), joints), base_xyz)
