"""The overlap constraint's rules: which part pairs interpenetrate, and how deep they may go.

The rules, depths and reports are here; applying them to an assembly at a posture is
:class:`grammar._posture.PostureCheck` (and :func:`grammar._posture.check_overlaps`), which
imports this module, never the other way.

Every part is a union of boxes (oriented boxes in the world once posed). Two boxes' penetration
depth is the shortest translation that separates them; for two boxes that is exactly the
smallest overlap of their projections over the 15 separating axes (3 face normals of each, 9
edge-edge cross products), because these are the face normals of their Minkowski difference.
A part pair's depth is the deepest of its box pairs: for parts of several boxes that is a lower
bound of what separating the whole parts takes, and enough to tell contact from interpenetration.

Which pairs are checked, and how deep they may go:

- distance 1 in the assembly graph (a module and the attachment on its shaft, an attachment and
  the module on its face): not checked, they are joined and touch by design;
- distance 2 through a module whose joint turns one of the two (the links before and after a
  joint): ``catalog.joint_overlap`` [m], the designed interpenetration at a joint;
- everything else: 0.

A pair is flagged when its depth exceeds its allowance by more than :data:`TOLERANCE`, so faces
that only touch (zero depth up to rounding) pass.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ._assembly import Assembly

#: [m] depth beyond the allowance that still counts as touching: far below any machining
#: tolerance, far above the rounding of composed quarter-turn transforms (~1e-16 m).
TOLERANCE = 1e-6

#: Edge-edge axes A_i x B_j shorter than this (edges within 1e-6 rad of parallel) are skipped:
#: their direction is mostly rounding noise, and for such edges the face normals give the depth
#: to within about 1e-6 rad x the box size, at most TOLERANCE for parts up to a metre.
_PARALLEL = 1e-6


@dataclass(frozen=True)
class Overlap:
    """Two part instances that interpenetrate deeper than they may.

    Attributes:
        part_a, part_b: instance names, ``part_a`` nearer the base.
        depth: penetration depth [m]: over their box pairs, the largest of the shortest
            translations that separate two boxes.
        allowed: the depth this pair may reach by design [m].
    """

    part_a: str
    part_b: str
    depth: float
    allowed: float

    @property
    def excess(self) -> float:
        """``depth - allowed`` [m], > 0."""
        return self.depth - self.allowed


@dataclass(frozen=True)
class OverlapReport:
    """The outcome of :func:`grammar._posture.check_overlaps`.

    Attributes:
        overlaps: the flagged pairs, in assembly order.
        violation: sum of ``depth - allowed`` over the flagged pairs [m]; 0 iff feasible. A
            constraint value for the search: it grows with how deep the worst parts go.
    """

    overlaps: tuple[Overlap, ...] = ()
    violation: float = 0.0

    @property
    def feasible(self) -> bool:
        return not self.overlaps


# The 9 edge-edge axes A_i x B_j, and the cyclic successors of i and j that their formulas use.
_I = np.repeat(np.arange(3), 3)
_J = np.tile(np.arange(3), 3)
_I1, _I2, _J1, _J2 = (_I + 1) % 3, (_I + 2) % 3, (_J + 1) % 3, (_J + 2) % 3


def obb_depths(
    size_a: np.ndarray, T_a: np.ndarray, size_b: np.ndarray, T_b: np.ndarray, *, clip: bool = True
) -> np.ndarray:
    """Penetration depths [m] of ``P`` pairs of oriented boxes, 0 for separated or touching pairs.

    Args:
        size_a, size_b: (P, 3) edge lengths [m].
        T_a, T_b: (P, 4, 4) world poses of the box centres (box axes are the rotation columns).
        clip: False keeps negative values: minus the widest gap over the 15 axes, a lower bound
            of the separation (the separation itself is :func:`grammar._distance.box_distances`).

    Returns:
        (P,) the smallest projection overlap over the 15 separating axes, clipped at 0.
    """
    ha, hb = 0.5 * np.asarray(size_a, float), 0.5 * np.asarray(size_b, float)
    Ra_T = np.swapaxes(T_a[:, :3, :3], 1, 2)
    # Everything in box A's frame: R[p, i, j] = A_i . B_j, t = B's centre.
    R = Ra_T @ T_b[:, :3, :3]
    t = (Ra_T @ (T_b[:, :3, 3] - T_a[:, :3, 3])[:, :, None])[:, :, 0]
    absR = np.abs(R)
    # Face normals of A (A_i) and of B (B_j): a box's half-width along a unit axis L is
    # sum_k h_k |L . axis_k|.
    face_a = ha + (absR @ hb[:, :, None])[:, :, 0] - np.abs(t)
    face_b = hb + (ha[:, None, :] @ absR)[:, 0, :] - np.abs((t[:, None, :] @ R)[:, 0, :])
    # Edge-edge axes L = A_i x B_j (Gottschalk's OBBTree formulas), divided by |L| so that the
    # overlap is a length. |L|^2 = R[i1, j]^2 + R[i2, j]^2 has no cancellation near parallel.
    R_i1j, R_i2j = R[:, _I1, _J], R[:, _I2, _J]
    reach = (ha[:, _I1] * absR[:, _I2, _J] + ha[:, _I2] * absR[:, _I1, _J]
             + hb[:, _J1] * absR[:, _I, _J2] + hb[:, _J2] * absR[:, _I, _J1])
    gap = np.abs(t[:, _I2] * R_i1j - t[:, _I1] * R_i2j)
    norm = np.hypot(R_i1j, R_i2j)
    edge = np.where(norm > _PARALLEL, (reach - gap) / np.maximum(norm, _PARALLEL), np.inf)
    depth = np.minimum(np.minimum(face_a.min(axis=1), face_b.min(axis=1)), edge.min(axis=1))
    return np.maximum(depth, 0.0) if clip else depth


@lru_cache(maxsize=64)
def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i < j) of ``n`` boxes; cached, as the same few counts recur in a search."""
    first, second = np.triu_indices(n, k=1)
    first.flags.writeable = second.flags.writeable = False  # shared between calls
    return first, second


def _allowances(assembly: Assembly, names: list[str]) -> np.ndarray:
    """(n, n) allowed depth [m] for each pair of the named instances (upper triangle), NaN where
    the pair is not checked (joined parts, and the diagonal).

    The assembly graph is a tree, so pairs at distance 1 are its edges and pairs at distance 2
    share a neighbour; all others get 0 without a search.
    """
    g = assembly.graph
    index = {name: k for k, name in enumerate(names)}
    n = len(names)
    out = np.zeros((n, n))
    np.fill_diagonal(out, np.nan)

    def put(u: str, v: str, value: float) -> None:
        a, b = index.get(u), index.get(v)
        if a is not None and b is not None:
            out[min(a, b), max(a, b)] = value

    joint_overlap = float(assembly.grammar.catalog.joint_overlap)
    if joint_overlap > 0.0:
        # The links before and after a joint both reach into it: the part that carries the
        # module (its predecessor) and the part the module's joint turns.
        for m, child, kind in g.edges(data="kind"):
            if kind == "joint":
                for before in g.predecessors(m):
                    put(before, child, joint_overlap)
    for u, v in g.edges:
        put(u, v, np.nan)
    return out
