"""The collision rule ``configurator verify`` holds a URDF to, with pinocchio and coal only: one
place for the target postures (:mod:`._verify`) and every sample of a motion (:mod:`._motion`).

The pairs :mod:`._urdf_parts` allows (with their ``joint_overlap`` allowance), every part against
each of the task's obstacles (a base mount without geometry: its origin must lie outside), and
every part but the base mount against the surface (parts joined to the base mount with their
allowance). A value below zero is a penetration beyond the allowance [m].
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ._urdf_parts import part_tree


def signed_distance(shape_a: Any, T_a: Any, shape_b: Any, T_b: Any) -> float:
    """coal's signed distance [m] of two placed shapes (negative: the penetration depth)."""
    import coal

    request = coal.DistanceRequest()
    request.gjk_tolerance = request.epa_tolerance = 1e-10
    return float(coal.distance(shape_a, T_a, shape_b, T_b, request, coal.DistanceResult()))


def point_box(point: np.ndarray, size: np.ndarray, R: np.ndarray, p: np.ndarray) -> float:
    """Signed distance [m] of a point to a box: outside the distance, inside minus the depth."""
    local = R.T @ (point - p)
    excess = np.abs(local) - 0.5 * size
    return float(np.linalg.norm(np.maximum(excess, 0.0)) if np.any(excess > 0) else np.max(excess))


class Environment:
    """The task's fixed bodies as coal shapes: its obstacles and the surface at ``surface_z`` [m]."""

    def __init__(self, environment: Any, surface_z: float | None) -> None:
        import coal

        self.obstacles = [(o.name, coal.Box(*o.size), np.asarray(o.size, float), o.T_world_box[:3, :3].copy(),
                           o.T_world_box[:3, 3].copy()) for o in environment.obstacles]
        self.surface = None if surface_z is None else coal.Halfspace(np.array([0.0, 0.0, 1.0]), float(surface_z))


class UrdfModel:
    """A design's URDF read once by pinocchio: its model, collision boxes and the pairs the rule checks."""

    def __init__(self, urdf: Path, joint_overlap: float) -> None:
        import pinocchio as pin

        self.urdf = urdf
        self.model = model = pin.buildModelFromUrdf(str(urdf))
        self.geom = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.COLLISION)
        self.data, self.gdata = model.createData(), pin.GeometryData(self.geom)
        self.tree = tree = part_tree(urdf)
        self.ee = model.getFrameId("end_effector")
        self.base_frame = model.getFrameId(tree.base)
        self.links = links = [model.frames[g.parentFrame].name for g in self.geom.geometryObjects]
        self.shapes = [g.geometry for g in self.geom.geometryObjects]
        pairs = [(i, j, tree.allowance(links[i], links[j], joint_overlap))
                 for i in range(len(links)) for j in range(i + 1, len(links))]
        self.pairs = [(i, j, a) for i, j, a in pairs if a is not None]
        on_surface = [(i, tree.allowance(tree.base, links[i], joint_overlap)) for i in range(len(links))
                      if links[i] != tree.base]
        self.on_surface = [(i, 0.0 if a is None else a) for i, a in on_surface]

    def q_of(self, angles: dict[str, float]) -> np.ndarray:
        """The configuration [rad] of joint angles by joint name (joints not named at 0)."""
        q = np.zeros(self.model.nq)
        for name, angle in angles.items():
            q[self.model.joints[self.model.getJointId(name)].idx_q] = float(angle)
        return q

    def place(self, q: np.ndarray) -> None:
        """Frames (``data.oMf``) and collision boxes (``gdata.oMg``) at ``q``."""
        import pinocchio as pin

        pin.framesForwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.geom, self.gdata, q)

    def distances(self, env: Environment) -> list[tuple[float, str]]:
        """(signed distance plus allowance [m], what) of every checked pair at the last :meth:`place`."""
        import coal

        links, shapes, tree = self.links, self.shapes, self.tree
        placed = [coal.Transform3s(M.rotation, M.translation) for M in self.gdata.oMg]
        values = [(signed_distance(shapes[i], placed[i], shapes[j], placed[j]) + a, f"{links[i]} and {links[j]}")
                  for i, j, a in self.pairs]
        for name, box, size, R, p in env.obstacles:
            T = coal.Transform3s(R, p)
            values += [(signed_distance(shapes[i], placed[i], box, T), f"{links[i]} and {name}") for i in range(len(links))]
            if tree.base not in links:  # a base mount without geometry: its origin must be outside
                values.append((point_box(self.data.oMf[self.base_frame].translation, size, R, p), f"{tree.base} and {name}"))
        if env.surface is not None:
            values += [(signed_distance(shapes[i], placed[i], env.surface, coal.Transform3s()) + a,
                        f"{links[i]} and the surface") for i, a in self.on_surface]
        return values
