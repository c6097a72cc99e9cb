"""End-effector pose and static gravity torque of a serial chain as CasADi SX expressions.

"Built once, used many times": the expressions are symbolic in the chain's numbers as well as in
the joint angles, so one function per joint count serves every assembly. A chain enters as a
flat parameter vector (:func:`pack`), per joint ``i`` (1-based, ``N`` joints):

- ``T_prev_joint`` rotation (9, column-major) and translation (3): joint ``i``'s frame in joint
  ``i - 1``'s frame (in the world frame for joint 1, the base pose folded in);
- lumped mass ``m_i`` [kg] and first mass moment ``h_i = sum m_b c_b`` [kg m] (in joint ``i``'s
  frame) of every body that turns with joint ``i``, payload included: static gravity needs
  nothing else (no inertia);

then ``T_joint_ee`` (12) of the last joint: ``16 N + 12`` numbers.

Frames are renormalised so that every joint turns about its local z: with ``A_i`` a rotation
taking z to the joint's axis, the packed frame is ``J_i A_i`` (``J_i`` the chain's joint frame),
which turns ``Rot(axis, q)`` into a cheap ``Rot_z(q)`` and changes no world quantity.

Gravity is (0, 0, -9.81) m/s^2 and the torque sign is pinocchio's ``computeGeneralizedGravity``
(the torque the motors apply to hold the posture), as :meth:`grammar.SerialChain.gravity_torque`.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import casadi as ca
import numpy as np

from grammar import GRAVITY, SerialChain

PER_JOINT = 16  #: packed numbers per joint
EE_SIZE = 12  #: packed numbers of T_joint_ee


def param_size(dof: int) -> int:
    """Length of the packed parameter vector of a chain with ``dof`` joints."""
    return PER_JOINT * dof + EE_SIZE


def _z_to(axis: np.ndarray) -> np.ndarray:
    """A rotation ``A`` with ``A @ e_z = axis`` (unit); exactly the identity when axis is z."""
    return _z_to_cached(tuple(float(v) for v in axis))


@lru_cache(maxsize=1024)
def _z_to_cached(axis: tuple[float, float, float]) -> np.ndarray:
    # Catalogs use a handful of axes: computing each once keeps pack() cheap per candidate.
    a = np.array(axis)
    a = a / np.linalg.norm(a)
    v = np.cross([0.0, 0.0, 1.0], a)
    s, c = np.linalg.norm(v), a[2]
    if s < 1e-15:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    K = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]]) / s
    # Rodrigues with sin = s, cos = c; rounding kept exact for the quarter turns catalogs use.
    A = np.eye(3) + s * K + (1.0 - c) * (K @ K)
    A[np.abs(A) < 1e-15] = 0.0
    A.flags.writeable = False
    return A


def pack(chain: SerialChain) -> np.ndarray:
    """The chain's numbers as the parameter vector of the kinematics functions (module docstring)."""
    n = chain.dof
    A = np.stack([np.eye(3)] + [_z_to(j.axis) for j in chain.joints])  # A[i] for joint i, A[0] = I
    T = np.stack([j.T_parent_joint for j in chain.joints])
    T[0] = chain.T_world_base @ T[0]
    mass = np.zeros(n + 1)
    moment = np.zeros((n + 1, 3))
    for body in chain.bodies:
        if body.mass != 0.0:
            mass[body.joint] += body.mass
            moment[body.joint] += body.mass * (body.T_joint_body[:3, :3] @ body.com + body.T_joint_body[:3, 3])
    R = A[:-1].transpose(0, 2, 1) @ T[:, :3, :3] @ A[1:]  # A_{i-1}^T R_prev_joint A_i
    p = np.einsum("nji,nj->ni", A[:-1], T[:, :3, 3])
    h = np.einsum("nji,nj->ni", A[1:], moment[1:])
    joints = np.concatenate([R.transpose(0, 2, 1).reshape(n, 9), p, mass[1:, None], h], axis=1)
    R_ee = A[n].T @ chain.T_joint_ee[:3, :3]
    p_ee = A[n].T @ chain.T_joint_ee[:3, 3]
    return np.concatenate([joints.reshape(-1), R_ee.reshape(-1, order="F"), p_ee])


def torque_scale(chain: SerialChain) -> float:
    """A typical static torque [N m]: total moving mass times g times the chain's length.

    Used to make the torque regularisation weight dimensionless (same effect on any robot).
    """
    length = sum(float(np.linalg.norm(j.T_parent_joint[:3, 3])) for j in chain.joints[1:])
    length += float(np.linalg.norm(chain.T_joint_ee[:3, 3]))
    moving = sum(b.mass for b in chain.bodies if b.joint > 0)
    return max(moving * float(np.linalg.norm(GRAVITY)) * max(length, 1e-3), 1e-6)


class ChainExpr(NamedTuple):
    """SX expressions of one chain at symbolic joint angles.

    Attributes:
        R_world_ee: 3x3, p_world_ee: 3x1 [m]: end-effector pose.
        axes_world: 3xN unit joint axes, p_world_joint: 3xN joint origins [m] (geometric Jacobian).
        tau: Nx1 static gravity torque [N m].
        moment: 3xN, column i: sum of m_b (c_b - o_i) over the bodies outboard of joint i [kg m].
    """

    R_world_ee: ca.SX
    p_world_ee: ca.SX
    axes_world: ca.SX
    p_world_joint: ca.SX
    tau: ca.SX
    moment: ca.SX


def _unpack_T(v: ca.SX) -> tuple[ca.SX, ca.SX]:
    return ca.reshape(v[0:9], 3, 3), v[9:12]


def chain_expr(q: ca.SX, params: ca.SX) -> ChainExpr:
    """FK and gravity torque of the packed chain ``params`` at joint angles ``q`` [rad]."""
    n = q.numel()
    R, p = ca.SX.eye(3), ca.SX.zeros(3, 1)
    frames, masses, moments = [], [], []
    for i in range(n):
        block = params[PER_JOINT * i : PER_JOINT * (i + 1)]
        R_pj, p_pj = _unpack_T(block[0:12])
        c, s = ca.cos(q[i]), ca.sin(q[i])
        p = p + R @ p_pj
        R = R @ R_pj
        # R @ Rot_z(q): only the first two columns mix.
        R = ca.horzcat(c * R[:, 0] + s * R[:, 1], c * R[:, 1] - s * R[:, 0], R[:, 2])
        frames.append((R, p))
        masses.append(block[12])
        moments.append(block[13:16])
    R_ee_j, p_ee_j = _unpack_T(params[PER_JOINT * n : PER_JOINT * n + EE_SIZE])
    R_last, p_last = frames[-1]
    R_world_ee = R_last @ R_ee_j
    p_world_ee = p_last + R_last @ p_ee_j
    # Backward sweep: mass M_i and world first moment H_i of everything outboard of joint i;
    # tau_i = -axis_i . ((H_i - M_i p_i) x g), the moment of gravity about joint i's axis.
    g = ca.DM(GRAVITY)
    M, H = 0, ca.SX.zeros(3, 1)
    tau, D = [None] * n, [None] * n
    for i in reversed(range(n)):
        R_i, p_i = frames[i]
        M = M + masses[i]
        H = H + masses[i] * p_i + R_i @ moments[i]
        D[i] = H - M * p_i
        tau[i] = -ca.dot(R_i[:, 2], ca.cross(D[i], g))
    axes = ca.horzcat(*[f[0][:, 2] for f in frames])
    origins = ca.horzcat(*[f[1] for f in frames])
    return ChainExpr(R_world_ee, p_world_ee, axes, origins, ca.vertcat(*tau), ca.horzcat(*D))


def gravity_jacobian(e: ChainExpr) -> ca.SX:
    """d tau / d q (N x N) [N m/rad], analytically: far cheaper than CasADi's AD of the sweep.

    Turning joint j rotates everything outboard of it about (a_j, o_j): a vector v outboard
    changes by a_j x v. For j <= i that moves a_i and D_i (the moment arm sum about o_i); for
    j > i only the bodies past j move, changing D_i by a_j x D_j.
    """
    n = e.tau.numel()
    g = ca.DM(GRAVITY)
    a, D = e.axes_world, e.moment
    rows = []
    for i in range(n):
        Dg = ca.cross(D[:, i], g)
        row = []
        for j in range(n):
            if j <= i:
                row.append(-(ca.dot(ca.cross(a[:, j], a[:, i]), Dg) + ca.dot(a[:, i], ca.cross(ca.cross(a[:, j], D[:, i]), g))))
            else:
                row.append(-ca.dot(a[:, i], ca.cross(ca.cross(a[:, j], D[:, j]), g)))
        rows.append(ca.horzcat(*row))
    return ca.vertcat(*rows)


@lru_cache(maxsize=None)
def kinematics_function(dof: int) -> ca.Function:
    """``kin(q[N], params[16N+12]) -> (T_world_ee 4x4, tau[N] [N m])``, built once per joint count."""
    q = ca.SX.sym("q", dof)
    params = ca.SX.sym("params", param_size(dof))
    e = chain_expr(q, params)
    T = ca.vertcat(ca.horzcat(e.R_world_ee, e.p_world_ee), ca.DM([[0, 0, 0, 1]]))
    return ca.Function("kin", [q, params], [T, e.tau], ["q", "params"], ["T_world_ee", "tau"])


def forward(chain: SerialChain, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T_world_ee 4x4, tau [N m] (N,)) of ``chain`` at ``q`` [rad], through the CasADi expressions."""
    T, tau = kinematics_function(chain.dof)(np.asarray(q, dtype=float), pack(chain))
    return np.array(T), np.array(tau).reshape(-1)
