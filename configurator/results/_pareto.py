"""Non-dominated sets and hypervolume for two minimised objectives (E_x [m], E_tau [N m])."""

from __future__ import annotations

from typing import Sequence

import numpy as np


def non_dominated(points: Sequence[Sequence[float]]) -> list[int]:
    """Indices of the points no other point dominates (both objectives minimised).

    A point dominates another when it is no worse in both objectives and better in one. Of
    exact duplicates on the front all are kept: they are equally good designs.
    O(n log n): sort by the first objective, sweep the second.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        return []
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
    """Area dominated by ``points`` and bounded by ``reference`` (points beyond it count nothing)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    ref = np.asarray(reference, dtype=float)
    pts = pts[np.all(pts < ref, axis=1)]
    if len(pts) == 0:
        return 0.0
    front = pts[non_dominated(pts)]
    front = front[np.argsort(front[:, 0])]
    area, previous_second = 0.0, ref[1]
    for first, second in front:
        area += (ref[0] - first) * (previous_second - second)
        previous_second = second
    return float(area)
