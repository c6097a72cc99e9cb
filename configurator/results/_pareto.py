"""Non-dominated sets and the exact hypervolume for any number of minimised objectives.

Two objectives (the paper's E_x [m], E_tau [N m]) take an O(n log n) sweep; more take a
pairwise comparison (O(n^2 d): fronts here are hundreds of points) and the hypervolume a
recursion over the last objective (slicing: exact, fine for the 3 to 5 objectives a task has).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np


def _as_points(points: Sequence[Sequence[float]], dims: int | None = None) -> np.ndarray:
    pts = np.asarray(points, dtype=float)
    if pts.size == 0:
        return np.zeros((0, dims or 2))
    return pts.reshape(len(pts), -1)


def non_dominated(points: Sequence[Sequence[float]]) -> list[int]:
    """Indices of the points no other point dominates (every objective minimised).

    A point dominates another when it is no worse in every objective and better in one. Of
    exact duplicates on the front all are kept: they are equally good designs.
    """
    pts = _as_points(points)
    if len(pts) == 0:
        return []
    if pts.shape[1] == 2:
        return _non_dominated_2d(pts)
    keep = []
    for i in range(len(pts)):
        no_worse = np.all(pts <= pts[i], axis=1)
        better = np.any(pts < pts[i], axis=1)
        if not np.any(no_worse & better):
            keep.append(i)
    return keep


def _non_dominated_2d(pts: np.ndarray) -> list[int]:
    """Sort by the first objective, sweep the second: O(n log n)."""
    order = np.lexsort((pts[:, 1], pts[:, 0]))
    front: list[int] = []
    best_second = np.inf
    i = 0
    while i < len(order):
        # Points with the same first objective: only those with the least second value survive.
        j = i
        while j < len(order) and pts[order[j], 0] == pts[order[i], 0]:
            j += 1
        group = order[i:j]
        least = pts[group, 1].min()
        if least < best_second:
            front.extend(int(k) for k in group if pts[k, 1] == least)
            best_second = least
        i = j
    return sorted(front)


def hypervolume(points: Sequence[Sequence[float]], reference: Sequence[float]) -> float:
    """Volume dominated by ``points`` and bounded by ``reference`` (points not strictly inside
    it count nothing), in the product of the objectives' units."""
    ref = np.asarray(reference, dtype=float)
    pts = _as_points(points, len(ref))
    pts = pts[np.all(pts < ref, axis=1)]
    if len(pts) == 0:
        return 0.0
    return float(_volume(pts[non_dominated(pts)], ref))


def _volume(front: np.ndarray, ref: np.ndarray) -> float:
    if front.shape[1] == 2:
        front = front[np.argsort(front[:, 0], kind="stable")]
        area, previous_second = 0.0, ref[1]
        for first, second in front:
            if second < previous_second:
                area += (ref[0] - first) * (previous_second - second)
                previous_second = second
        return area
    if front.shape[1] == 1:
        return float(ref[0] - front[:, 0].min())
    # Slices along the last objective: between consecutive values, the points at or below the
    # slice dominate a (d-1)-dimensional set of constant volume.
    last = np.unique(front[:, -1])
    bounds = np.append(last, ref[-1])
    total = 0.0
    for k, z in enumerate(last):
        below = front[front[:, -1] <= z, :-1]
        below = below[non_dominated(below)]
        total += _volume(below, ref[:-1]) * (bounds[k + 1] - z)
    return total
