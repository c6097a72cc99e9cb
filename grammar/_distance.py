"""Exact distances between oriented boxes, for the reported clearance of a design.

The distance between two convex polytopes is attained between a pair of their features. Where a
face is involved, the closest points can be moved along it (keeping the distance) until one of
them is a vertex or lies on an edge of that face, so over two boxes the distance is the smallest
of: each vertex of one to the other box (exact: clamp in the box frame), and the 12 x 12
edge-segment pairs (exact: Ericson's closest points of two segments). Penetration depth, for
intersecting boxes, is :func:`grammar._overlap.obb_depths` (the 15 separating axes).
"""

from __future__ import annotations

import numpy as np

#: The 8 corners of the unit cube [-1, 1]^3 and its 12 edges as corner index pairs.
_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
_EDGES = np.array([(a, b) for a in range(8) for b in range(a + 1, 8)
                   if np.count_nonzero(_CORNERS[a] != _CORNERS[b]) == 1])


def corners(size: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(P, 8, 3) world corners of ``P`` boxes of edge lengths ``size`` (P, 3) [m] at poses ``T`` (P, 4, 4)."""
    local = 0.5 * np.asarray(size, float)[:, None, :] * _CORNERS[None]
    return np.einsum("pij,pkj->pki", T[:, :3, :3], local) + T[:, None, :3, 3]


def _point_box(points: np.ndarray, size: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(P, K) distances [m] of world points (P, K, 3) to boxes (0 inside)."""
    local = np.einsum("pji,pkj->pki", T[:, :3, :3], points - T[:, None, :3, 3])
    outside = np.maximum(np.abs(local) - 0.5 * np.asarray(size, float)[:, None, :], 0.0)
    return np.linalg.norm(outside, axis=2)


def _segments(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Distances [m] between segments p1-q1 and p2-q2 (any matching leading shape, last axis 3).

    Ericson, Real-Time Collision Detection, 5.1.9: the closest parameters clamped to [0, 1];
    parallel segments take s = 0 first, which the clamping of t and then s keeps exact.
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e = np.sum(d1 * d1, -1), np.sum(d2 * d2, -1)
    b, c, f = np.sum(d1 * d2, -1), np.sum(d1 * r, -1), np.sum(d2 * r, -1)
    denom = a * e - b * b
    tiny = 1e-300
    s = np.where(denom > 1e-12 * np.maximum(a * e, tiny), np.clip((b * f - c * e) / np.maximum(denom, tiny), 0, 1), 0.0)
    t = (b * s + f) / np.maximum(e, tiny)
    # t outside [0, 1]: clamp it and recompute s for that t.
    t_clamped = np.clip(t, 0.0, 1.0)
    s = np.where(t != t_clamped, np.clip((b * t_clamped - c) / np.maximum(a, tiny), 0.0, 1.0), s)
    gap = (p1 + s[..., None] * d1) - (p2 + t_clamped[..., None] * d2)
    return np.linalg.norm(gap, axis=-1)


def box_distances(size_a: np.ndarray, T_a: np.ndarray, size_b: np.ndarray, T_b: np.ndarray) -> np.ndarray:
    """(P,) exact distances [m] between ``P`` pairs of oriented boxes; 0 when they intersect.

    Args:
        size_a, size_b: (P, 3) edge lengths [m]. T_a, T_b: (P, 4, 4) world poses of the centres.
    """
    ca, cb = corners(size_a, T_a), corners(size_b, T_b)
    vertex = np.minimum(_point_box(ca, size_b, T_b).min(axis=1), _point_box(cb, size_a, T_a).min(axis=1))
    ea0, ea1 = ca[:, _EDGES[:, 0]], ca[:, _EDGES[:, 1]]  # (P, 12, 3)
    eb0, eb1 = cb[:, _EDGES[:, 0]], cb[:, _EDGES[:, 1]]
    edge = _segments(ea0[:, :, None], ea1[:, :, None], eb0[:, None], eb1[:, None]).min(axis=(1, 2))
    return np.minimum(vertex, edge)


def point_box_distances(points: np.ndarray, size: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(P,) distances [m] of points (P, 3) to boxes (P, 3 sizes; P, 4, 4 poses); an upper bound
    of the distance of any box containing the point."""
    return _point_box(np.asarray(points, float)[:, None, :], size, T)[:, 0]
