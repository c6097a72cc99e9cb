"""Non-dominated sets and hypervolume against brute force."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from configurator.results._pareto import hypervolume, non_dominated


def _brute_front(points: np.ndarray) -> list[int]:
    out = []
    for i, p in enumerate(points):
        dominated = any(np.all(q <= p) and np.any(q < p) for j, q in enumerate(points) if j != i)
        if not dominated:
            out.append(i)
    return out


def _brute_hv(points: np.ndarray, ref: np.ndarray, grid: int = 400) -> float:
    xs = np.linspace(0, ref[0], grid, endpoint=False) + ref[0] / grid / 2
    ys = np.linspace(0, ref[1], grid, endpoint=False) + ref[1] / grid / 2
    X, Y = np.meshgrid(xs, ys)
    covered = np.zeros_like(X, dtype=bool)
    for p in points:
        covered |= (X >= p[0]) & (Y >= p[1])
    return covered.mean() * ref[0] * ref[1]


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 6), st.integers(0, 6)), min_size=1, max_size=25))
def test_front_equals_brute_force_with_ties(raw: list[tuple[int, int]]) -> None:
    points = np.array(raw, dtype=float)
    assert non_dominated(points) == _brute_front(points)


def test_front_of_random_clouds() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        points = rng.random((rng.integers(1, 60), 2))
        assert non_dominated(points) == _brute_front(points)


def test_hypervolume_against_grid() -> None:
    rng = np.random.default_rng(4)
    for _ in range(10):
        points = rng.random((12, 2)) * 0.9
        ref = np.array([1.0, 1.0])
        assert abs(hypervolume(points, ref) - _brute_hv(points, ref)) < 0.01


def test_hypervolume_simple_cases() -> None:
    assert hypervolume([[0.5, 0.5]], [1, 1]) == 0.25
    assert hypervolume([[0.0, 0.5], [0.5, 0.0]], [1, 1]) == 0.75
    assert hypervolume([[2.0, 0.0]], [1, 1]) == 0.0
