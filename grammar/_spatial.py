"""Rigid transforms, rotations and box inertia: the small amount of geometry the grammar needs.

Conventions: 4x4 homogeneous matrices named ``T_a_b`` map coordinates in frame ``b`` to frame
``a``; roll-pitch-yaw is URDF's (``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``); lengths in metres.
"""

from __future__ import annotations

import numpy as np

#: Tolerance for "this 3x3 matrix is a proper rotation" (orthonormal, det = +1).
ROTATION_TOLERANCE = 1e-6


def rot_x(angle: float) -> np.ndarray:
    """Rotation about x by ``angle`` [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> np.ndarray:
    """Rotation about y by ``angle`` [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> np.ndarray:
    """Rotation about z by ``angle`` [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def snap(matrix: np.ndarray) -> np.ndarray:
    """Round entries within 1e-12 of -1, 0 or 1, so quarter turns compose exactly."""
    out = np.array(matrix, dtype=float)
    nearest = np.clip(np.round(out), -1.0, 1.0)
    return np.where(np.abs(out - nearest) < 1e-12, nearest, out) + 0.0  # + 0.0 turns -0.0 into 0.0


def rotation_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF roll-pitch-yaw [rad] to a rotation matrix."""
    return snap(rot_z(yaw) @ rot_y(pitch) @ rot_x(roll))


def rpy_from_rotation(R: np.ndarray) -> tuple[float, float, float]:
    """Rotation matrix to URDF roll-pitch-yaw [rad]; exact inverse of :func:`rotation_from_rpy`."""
    sy = -R[2, 0]
    if abs(sy) >= 1.0 - 1e-12:
        # Gimbal lock: only roll - yaw (or roll + yaw) is defined; put it all in roll.
        pitch = np.copysign(np.pi / 2, sy)
        roll = np.arctan2(-R[1, 2], R[1, 1]) if sy > 0 else np.arctan2(-R[1, 2], R[1, 1])
        return float(roll), float(pitch), 0.0
    pitch = np.arcsin(np.clip(sy, -1.0, 1.0))
    roll = np.arctan2(R[2, 1], R[2, 2])
    yaw = np.arctan2(R[1, 0], R[0, 0])
    return float(roll), float(pitch), float(yaw)


def is_proper_rotation(R: np.ndarray, tol: float = ROTATION_TOLERANCE) -> bool:
    """True when ``R`` is orthonormal with determinant +1 (no reflection, no scaling)."""
    R = np.asarray(R, dtype=float)
    return (
        R.shape == (3, 3)
        and bool(np.all(np.isfinite(R)))
        and np.allclose(R.T @ R, np.eye(3), atol=tol)
        and abs(np.linalg.det(R) - 1.0) < tol
    )


def joint_kind(axis_world: np.ndarray, tol: float = 1e-6) -> str:
    """Name a joint by its axis in the world at the zero posture: ``yaw`` (vertical axis),
    ``pitch`` (horizontal) or ``tilted``."""
    vertical = abs(float(axis_world[2]))
    if vertical > 1.0 - tol:
        return "yaw"
    if vertical < tol:
        return "pitch"
    return "tilted"


#: The 4x4 identity, to copy (cheaper than np.eye: transforms are made by the thousand).
_EYE4 = np.eye(4)
_EYE4.setflags(write=False)


def homogeneous(R: np.ndarray, p: np.ndarray | tuple[float, ...]) -> np.ndarray:
    """4x4 transform from rotation ``R`` and translation ``p`` [m]."""
    T = _EYE4.copy()
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` [rad] about the unit vector ``axis`` (Rodrigues)."""
    k = np.asarray(axis, dtype=float)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def box_inertia(mass: float, size: np.ndarray | tuple[float, float, float]) -> np.ndarray:
    """Inertia [kg m^2] of a solid box of ``mass`` [kg] and edge lengths ``size`` [m] about its centre."""
    x, y, z = size
    return (mass / 12.0) * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])


def shift_inertia(inertia_c: np.ndarray, mass: float, offset: np.ndarray) -> np.ndarray:
    """Parallel-axis theorem: inertia about a point ``offset`` [m] away from the centre of mass."""
    d = np.asarray(offset, dtype=float)
    return inertia_c + mass * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
