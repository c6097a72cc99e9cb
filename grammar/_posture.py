"""Collisions at any posture: an assembly's parts with each other and with its environment.

:class:`PostureCheck` is built once per assembly and checks many postures at once (P postures x
box pairs in one numpy pass). The pair rules and allowances are those of the zero posture
(:mod:`grammar._overlap`); the environment adds fixed bodies:

- obstacles: boxes fixed in the world, checked against every part (the base mount too: a base
  standing inside an obstacle is a collision; a base mount without boxes counts as its origin
  point), allowance 0;
- the mounting surface: the half-space below a horizontal plane (normal +z). Every part but the
  base mount must stay above it; a part that meets the base mount at the root joint may reach
  as deep as it may reach into the base mount (``catalog.joint_overlap``): the surface stands in
  for the base mount's underside.

Depths are exact (15 separating axes); the clearance is an exact signed distance
(:mod:`grammar._distance`): separation when apart, minus the depth when overlapping, plus the
pair's allowance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._assembly import Assembly
from ._chain import SerialChain
from ._distance import box_distances, point_box_distances
from ._overlap import TOLERANCE, Overlap, OverlapReport, _allowances, _pairs, obb_depths

#: ``Environment.surface`` value: the plane at the base mount's underside, wherever the base is.
AT_BASE = "base"
#: The mounting surface's name in collision reports.
SURFACE = "surface"


@dataclass(frozen=True, eq=False)
class Obstacle:
    """A box fixed in the world: ``size`` (3,) edge lengths [m], ``T_world_box`` its centre pose."""

    name: str
    size: np.ndarray
    T_world_box: np.ndarray


@dataclass(frozen=True, eq=False)
class Environment:
    """What surrounds the robot.

    Attributes:
        surface: :data:`AT_BASE` (a plane at the base mount's underside, the default), a fixed
            height [m] of the plane, or None (no surface).
        obstacles: fixed boxes.
    """

    surface: float | str | None = AT_BASE
    obstacles: tuple[Obstacle, ...] = ()

    def surface_height(self, chain: SerialChain) -> float | None:
        """World z [m] of the surface for a robot whose base stands where ``chain`` puts it."""
        if self.surface == AT_BASE:
            return base_underside(chain)
        return None if self.surface is None else float(self.surface)


def base_underside(chain: SerialChain) -> float:
    """Lowest world z [m] of the base mount's boxes (the base origin when it has none)."""
    lows = []
    for body in chain.bodies:
        if body.joint == 0 and body.name == "base":
            T = chain.T_world_base @ body.T_joint_body
            for size, T_body_box in body.boxes:
                T_world_box = T @ T_body_box
                lows.append(T_world_box[2, 3] - 0.5 * float(np.abs(T_world_box[2, :3]) @ np.asarray(size)))
    return float(min(lows)) if lows else float(chain.T_world_base[2, 3])


class PostureCheck:
    """Self- and environment collisions of one assembly at batches of postures.

    Args:
        assembly: the robot. chain: ``assembly.chain()`` (with or without payload) if at hand.
        environment: None for self-collisions only.
    """

    def __init__(self, assembly: Assembly, chain: SerialChain | None = None,
                 environment: Environment | None = None) -> None:
        chain = assembly.chain() if chain is None else chain
        self.chain = chain
        self._last: tuple[bytes, np.ndarray] | None = None
        env = environment or Environment(surface=None)
        bodies = [(i, b) for i, b in enumerate(chain.bodies) if b.name in assembly.graph]
        names = [b.name for _, b in bodies]
        allowance = _allowances(assembly, names)
        rows_owner, rows_body, sizes, T_body_box, point = [], [], [], [], []
        for k, (i, body) in enumerate(bodies):
            boxes = body.boxes or (((np.zeros(3), np.eye(4)),) if body.name == "base" else ())
            for size, T in boxes:
                rows_owner.append(k)
                rows_body.append(i)
                sizes.append(np.asarray(size, float))
                T_body_box.append(T)
                point.append(not body.boxes)
        n_rows, obstacles = len(rows_owner), env.obstacles
        self._body = np.array(rows_body, dtype=int)
        self._T_body_box = np.array(T_body_box).reshape(-1, 4, 4)
        self._T_obstacles = np.array([o.T_world_box for o in obstacles]).reshape(-1, 4, 4)
        self._size = np.vstack([np.array(sizes).reshape(-1, 3), np.array([o.size for o in obstacles]).reshape(-1, 3)])
        self.names = names + [o.name for o in obstacles]
        owner = np.array(rows_owner + [len(names) + j for j in range(len(obstacles))], dtype=int)
        point_arr = np.array(point, dtype=bool)

        # Self pairs (not the stand-in point of a boxless base), then every row with every obstacle.
        first, second = _pairs(n_rows)
        allowed = allowance[owner[first], owner[second]] if n_rows > 1 else np.zeros(0)
        use = np.isfinite(allowed) & ~point_arr[first] & ~point_arr[second]
        first, second, allowed = first[use], second[use], allowed[use]
        env_first = np.repeat(np.arange(n_rows), len(obstacles))
        env_second = n_rows + np.tile(np.arange(len(obstacles)), n_rows)
        self._first = np.concatenate([first, env_first]).astype(int)
        self._second = np.concatenate([second, env_second]).astype(int)
        self._allowed = np.concatenate([allowed, np.zeros(env_first.size)])
        self._owner = owner

        # The surface: every real box of a part other than the base mount.
        self.surface = env.surface_height(chain)
        base = names.index("base") if "base" in names else -1
        on_surface = np.array([names[o] != "base" for o in rows_owner], dtype=bool) & ~point_arr \
            if n_rows else np.zeros(0, bool)
        self._surface_rows = np.flatnonzero(on_surface) if self.surface is not None else np.zeros(0, int)
        if base >= 0:
            a, b = np.minimum(base, owner[self._surface_rows]), np.maximum(base, owner[self._surface_rows])
            to_base = allowance[a, b] if self._surface_rows.size else np.zeros(0)
        else:
            to_base = np.zeros(self._surface_rows.size)
        self._surface_allowed = np.where(np.isfinite(to_base), to_base, 0.0)

    def _world(self, Q: np.ndarray) -> np.ndarray:
        """(P, rows + obstacles, 4, 4) world poses of every box at postures ``Q`` (P, N) [rad].

        The last result is kept: the IK checks its chosen postures, then the clearance is taken
        at the same postures."""
        Q = np.ascontiguousarray(Q, dtype=float).reshape(-1, self.chain.dof)
        key = Q.tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        T_world_body = self.chain.body_poses_batch(Q)
        moving = T_world_body[:, self._body] @ self._T_body_box[None]
        fixed = np.broadcast_to(self._T_obstacles[None], (moving.shape[0],) + self._T_obstacles.shape)
        W = np.concatenate([moving, fixed], axis=1)
        W.flags.writeable = False
        self._last = (key, W)
        return W

    def _bounds(self, W: np.ndarray) -> np.ndarray:
        """(P, pairs) overlap [m] of the world-axis bounding boxes along their least axis: at
        least the pair's depth, and minus it at most the pair's separation."""
        half = (np.abs(W[:, :, :3, :3]) @ (0.5 * self._size)[None, :, :, None])[..., 0]
        centre = W[:, :, :3, 3]
        f, s = self._first, self._second
        return (half[:, f] + half[:, s] - np.abs(centre[:, s] - centre[:, f])).min(axis=2)

    def _pair_depths(self, W: np.ndarray) -> np.ndarray:
        """(P, pairs) depths [m]; 0 where the world-axis bounds already show depth <= allowed."""
        P, K = W.shape[0], self._first.size
        out = np.zeros((P, K))
        if K == 0:
            return out
        f, s = self._first, self._second
        keep = self._bounds(W) > self._allowed[None] + TOLERANCE
        if keep.any():
            p, k = np.nonzero(keep)
            out[p, k] = obb_depths(self._size[f[k]], W[p, f[k]], self._size[s[k]], W[p, s[k]])
        return out

    def _surface_depths(self, W: np.ndarray) -> np.ndarray:
        """(P, surface rows) signed height [m] of each box's lowest point above the surface."""
        rows = self._surface_rows
        if rows.size == 0:
            return np.zeros((W.shape[0], 0))
        R, centre_z = W[:, rows, 2, :3], W[:, rows, 2, 3]
        return centre_z - 0.5 * np.sum(np.abs(R) * self._size[rows][None], axis=2) - self.surface

    def excess(self, Q: np.ndarray) -> np.ndarray:
        """(P,) deepest penetration beyond its allowance [m] at each posture; exactly 0 when the
        posture is collision-free (within :data:`grammar._overlap.TOLERANCE`)."""
        W = self._world(Q)
        worst = np.zeros(W.shape[0])
        if self._first.size:
            worst = np.maximum(worst, (self._pair_depths(W) - self._allowed[None]).max(axis=1))
        if self._surface_rows.size:
            worst = np.maximum(worst, (-self._surface_depths(W) - self._surface_allowed[None]).max(axis=1))
        return np.where(worst > TOLERANCE, worst, 0.0)

    def report(self, q: np.ndarray) -> OverlapReport:
        """The pairs that collide at one posture ``q`` [rad], deepest box pair per part pair
        (an obstacle or :data:`SURFACE` as ``part_b``), and their summed excess [m]."""
        W = self._world(np.asarray(q, float)[None])
        worst: dict[tuple[int, int], tuple[float, float]] = {}
        depth = self._pair_depths(W)[0]
        for k in np.flatnonzero(depth > self._allowed + TOLERANCE):
            key = (int(self._owner[self._first[k]]), int(self._owner[self._second[k]]))
            if key not in worst or depth[k] > worst[key][0]:
                worst[key] = (float(depth[k]), float(self._allowed[k]))
        below = -self._surface_depths(W)[0]
        for j in np.flatnonzero(below > self._surface_allowed + TOLERANCE):
            key = (int(self._owner[self._surface_rows[j]]), -1)
            if key not in worst or below[j] > worst[key][0]:
                worst[key] = (float(below[j]), float(self._surface_allowed[j]))
        overlaps = tuple(Overlap(self.names[a], SURFACE if b < 0 else self.names[b], d, allow)
                         for (a, b), (d, allow) in sorted(worst.items()))
        return OverlapReport(overlaps, float(sum(o.excess for o in overlaps)))

    def clearance(self, Q: np.ndarray) -> np.ndarray:
        """(P,) least signed distance [m] plus allowance over every checked pair at each posture:
        the separation left, negative for a penetration beyond the allowance; inf with no pair."""
        W = self._world(Q)
        P = W.shape[0]
        best = np.full(P, np.inf)
        if self._surface_rows.size:
            best = np.minimum(best, (self._surface_depths(W) + self._surface_allowed[None]).min(axis=1))
        K = self._first.size
        if K == 0:
            return best
        # Bounds first, exact values only where they can decide the minimum: a pair's signed
        # distance + allowance lies between ``allowed - bound`` (bounding boxes) and the distance
        # from its first box's centre to its second box + allowed.
        f, s = self._first, self._second
        lower = self._allowed[None] - self._bounds(W)
        p_all = np.repeat(np.arange(P), K)
        upper = (point_box_distances(W[p_all, np.tile(f, P), :3, 3], self._size[np.tile(s, P)],
                                     W[p_all, np.tile(s, P)]).reshape(P, K) + self._allowed[None])
        least = np.minimum(best, upper.min(axis=1))
        p, k = np.nonzero(lower <= least[:, None])
        allowed = self._allowed[k]
        sat = obb_depths(self._size[f[k]], W[p, f[k]], self._size[s[k]], W[p, s[k]], clip=False)
        apart = sat <= 0.0
        value = np.where(apart, np.inf, allowed - sat)
        np.minimum.at(least, p, value)
        # Where apart, the widest axis gap is a lower bound too.
        need = np.flatnonzero(apart & (allowed - sat <= least[p]))
        if need.size:
            pn, kn = p[need], k[need]
            value[need] = box_distances(self._size[f[kn]], W[pn, f[kn]], self._size[s[kn]], W[pn, s[kn]]) + allowed[need]
        np.minimum.at(best, p, value)
        # ``least`` is an upper bound of the minimum (some pair's distance bound or exact value).
        # A pair whose bound it is may have been skipped above when its lower bound, the same
        # number rounded the other way, came out a last digit above it (a distant obstacle
        # straight above a point: both bounds exact): the minimum is then ``least`` itself.
        return np.minimum(best, least)


def check_overlaps(
    assembly: Assembly, q: np.ndarray | None = None, *, chain: SerialChain | None = None
) -> OverlapReport:
    """Which parts of ``assembly`` interpenetrate at joint angles ``q`` [rad] (default: zero posture).

    Args:
        assembly: the derived robot.
        q: joint angles [rad], ``assembly.joints`` of them; None for all zeros.
        chain: ``assembly.chain()`` if the caller already has it (building it costs more than
            the check itself).

    Returns:
        the flagged pairs and their summed excess depth; the rules are :mod:`grammar._overlap`'s.
    """
    chain = assembly.chain() if chain is None else chain
    q = np.zeros(chain.dof) if q is None else np.asarray(q, dtype=float)
    if q.shape != (chain.dof,):
        raise ValueError(f"q must hold {chain.dof} joint angles [rad], got shape {q.shape}")
    return PostureCheck(assembly, chain).report(q)
