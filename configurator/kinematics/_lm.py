"""The compiled Levenberg-Marquardt behind the IK: CasADi expressions, built once per joint count.

One *sample* is one (target, start) pair. :func:`solver_function` returns a compiled function
``(q0, ref, params, lo, hi[, w]) -> out`` that runs a fixed number of steps (``fold``) on one
sample; CasADi maps it over any number of samples at call time. The chain enters as numbers
(:func:`configurator._kinematics.pack`), so the function serves every assembly with that many
joints. ``out`` stacks, per sample: q [rad] (N), p_world_ee [m] (3), R_world_ee column-major (9),
tau [N m] (N), the residual norm [m] (1) and the rank gap of J (1), see :func:`layout`.

A step on half the objective ``phi`` with model (cost, gradient g, Hessian H):

- joints at a limit whose gradient points out of the box are held (their rows and columns
  leave H), so the limits do not stall the free joints (projected Newton);
- ``(H + lambda s I) dq = -g`` by an unrolled Cholesky, ``s`` = mean diagonal of H;
- ``q + dq`` is clamped to the limits and taken only if it lowers phi; lambda shrinks by 3 on
  success and grows by 4 on failure (also when H + lambda s I is not positive definite).

Plain steps (accuracy, polish) are Gauss-Newton on ``||r||^2``, torque steps Gauss-Newton on
``||r||^2 + w ||tau||^2`` (see :func:`_local_model`). The residual ``r`` is documented in
:mod:`configurator._ik`.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca

from ._compile import compiled
from ._kinematics import ChainExpr, chain_expr, gravity_jacobian, param_size

REF_POSITION = 3  #: per-target reference numbers, position variant: x_ref
REF_POSE = 15  #: pose variant: x_ref (3), R_ref column-major (9), column weights (3)
LAMBDA_START, LAMBDA_TORQUE, LAMBDA_POLISH = 1e-3, 1e-7, 1e-6
LAMBDA_MIN, LAMBDA_MAX = 1e-12, 1e8


def layout(dof: int) -> dict[str, slice]:
    """Where each result sits in a sample's output row."""
    n = dof
    return {"q": slice(0, n), "p": slice(n, n + 3), "R": slice(n + 3, n + 12), "tau": slice(n + 12, 2 * n + 12),
            "rho": slice(2 * n + 12, 2 * n + 13), "gap": slice(2 * n + 13, 2 * n + 14)}


def _residual(e: ChainExpr, ref: ca.SX, oriented: bool) -> tuple[ca.SX, ca.SX]:
    """Residual r and its Jacobian J = dr/dq.

    Turning joint i moves every vector outboard of it by a_i x v: the end-effector point's
    column is a_i x (p_world_ee - o_i), a rotation column R_c's is a_i x R_c.
    """
    n = e.axes_world.shape[1]
    a = [e.axes_world[:, i] for i in range(n)]
    # (residual block, per joint the vector that joint turns)
    blocks = [(e.p_world_ee - ref[0:3], [e.p_world_ee - e.p_world_joint[:, i] for i in range(n)])]
    if oriented:
        R_ref, w = ca.reshape(ref[3:12], 3, 3), ref[12:15]
        for c in range(3):
            R_c = e.R_world_ee[:, c]
            blocks.append((w[c] * (R_c - R_ref[:, c]), [w[c] * R_c] * n))
    r = ca.vertcat(*[b[0] for b in blocks])
    J = ca.horzcat(*[ca.vertcat(*[ca.cross(a[i], lever[i]) for _, lever in blocks]) for i in range(n)])
    return r, J


def _cholesky(H: ca.SX) -> tuple[list[list[ca.SX]], list[ca.SX]]:
    """Unrolled Cholesky factor L (lists) of a small symmetric H, and its pivots L_jj^2.

    A pivot <= 0 means H is not positive definite; L is then finite but meaningless.
    """
    n = H.shape[0]
    L = [[ca.SX(0)] * n for _ in range(n)]
    pivots = []
    for j in range(n):
        pivots.append(H[j, j] - sum((L[j][k] ** 2 for k in range(j)), ca.SX(0)))
        L[j][j] = ca.sqrt(ca.fmax(pivots[j], 1e-300))
        for i in range(j + 1, n):
            L[i][j] = (H[i, j] - sum((L[i][k] * L[j][k] for k in range(j)), ca.SX(0))) / L[j][j]
    return L, pivots


def _cholesky_solve(H: ca.SX, b: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Solve H x = b; returns (x, ok) with ok = 0 when H is not positive definite (a Newton
    step on a nonconvex model): the caller rejects the step."""
    n = H.shape[0]
    L, pivots = _cholesky(H)
    ok = ca.SX(1)
    for p in pivots:
        ok = ca.logic_and(ok, p > 0)
    y = [ca.SX(0)] * n
    for i in range(n):
        y[i] = (b[i] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0))) / L[i][i]
    x = [ca.SX(0)] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0))) / L[i][i]
    return ca.vertcat(*x), ok


def _local_model(dof: int, oriented: bool, torque: bool) -> ca.Function:
    """q -> m, the local model a step needs at q.

    Plain: m = [r; vec(J)]. Torque: m = [phi; grad; vec(hess)] of
    phi = (||r||^2 + w ||tau||^2) / 2, Gauss-Newton on the residual [r; sqrt(w) tau].

    Why a strong pull (w ~ 0.3 / torque_scale^2, then polish steps to recover accuracy) and not
    a faint one (1e-5): with a faint pull every step along a curved self-motion manifold costs
    more residual than it gains torque and is rejected, and the phase crawls (measured 10-100x
    slower); adding the exact residual curvature to the Hessian did not beat the strong pull.
    """
    q = ca.SX.sym("q", dof)
    ref = ca.SX.sym("ref", REF_POSE if oriented else REF_POSITION)
    params, w = ca.SX.sym("params", param_size(dof)), ca.SX.sym("w")
    e = chain_expr(q, params)
    r, J = _residual(e, ref, oriented)
    if not torque:
        return ca.Function("local", [q, ref, params], [ca.vertcat(r, ca.vec(J))])
    phi = (ca.dot(r, r) + w * ca.dot(e.tau, e.tau)) / 2
    G = gravity_jacobian(e)
    grad = J.T @ r + w * (G.T @ e.tau)
    hess = J.T @ J + w * (G.T @ G)
    return ca.Function("local", [q, ref, params, w], [ca.vertcat(phi, grad, ca.vec(hess))])


def _step(dof: int, oriented: bool, torque: bool) -> ca.Function:
    """One projected, damped (Gauss-)Newton step: state [q; lambda; m] -> next state.

    The state carries the local model m at q (see :func:`_local_model`), so a step evaluates
    the kinematics once, at the trial point, instead of twice.
    """
    rows = REF_POSE - 3 if oriented else 3  # residual size: 12 or 3
    local = _local_model(dof, oriented, torque)
    z = ca.SX.sym("z", dof + 1 + local.size1_out(0))
    ref = ca.SX.sym("ref", REF_POSE if oriented else REF_POSITION)
    params, lo, hi = ca.SX.sym("params", param_size(dof)), ca.SX.sym("lo", dof), ca.SX.sym("hi", dof)
    w = ca.SX.sym("w")
    q, lam, m = z[:dof], z[dof], z[dof + 1 :]
    extra = [w] if torque else []

    def model(m: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """(cost, gradient, Hessian) of half the objective."""
        if torque:
            return m[0], m[1 : dof + 1], ca.reshape(m[dof + 1 :], dof, dof)
        r, J = m[:rows], ca.reshape(m[rows:], rows, dof)
        return ca.dot(r, r) / 2, J.T @ r, J.T @ J

    cost, grad, H = model(m)
    held = ca.logic_or(ca.logic_and(q <= lo, grad > 0), ca.logic_and(q >= hi, grad < 0))
    free = 1 - held
    H = H * (free @ free.T)
    scale = ca.trace(ca.fabs(H)) / dof + 1e-12
    H = H + lam * scale * ca.SX.eye(dof) + ca.diag(held)
    dq, ok = _cholesky_solve(H, -free * grad)
    q_new = ca.fmin(ca.fmax(q + dq, lo), hi)
    m_new = local(q_new, ref, params, *extra)
    better = ca.logic_and(ok, model(m_new)[0] < cost)
    z_next = ca.vertcat(
        ca.if_else(better, q_new, q),
        ca.if_else(better, ca.fmax(lam / 3, LAMBDA_MIN), ca.fmin(lam * 4, LAMBDA_MAX)),
        ca.if_else(better, m_new, m),
    )
    return ca.Function("step", [z, ref, params, lo, hi, *extra], [z_next])


def _iterate(dof: int, oriented: bool, torque: bool, count: int, q: ca.MX, lam: float, args: list) -> ca.MX:
    """``count`` steps from q with damping ``lam``; returns the final q."""
    ref, params = args[0], args[1]
    z = ca.vertcat(q, lam, _local_model(dof, oriented, torque)(q, ref, params, *args[4:]))
    return _step(dof, oriented, torque).fold(count)(z, *args)[:dof]


def _outputs(dof: int, oriented: bool) -> ca.Function:
    """q -> (p_world_ee [m], R_world_ee column-major, tau [N m], residual norm [m], rank gap).

    The rank gap, the smallest Cholesky pivot of J^T J over its mean diagonal, is ~0 where
    J has a null space at q: only there can the torque phase find another posture.
    """
    q = ca.SX.sym("q", dof)
    ref = ca.SX.sym("ref", REF_POSE if oriented else REF_POSITION)
    params = ca.SX.sym("params", param_size(dof))
    e = chain_expr(q, params)
    r, J = _residual(e, ref, oriented)
    H = J.T @ J
    scale = ca.trace(H) / dof + 1e-300
    gap = ca.mmin(ca.vertcat(*_cholesky(H + 1e-14 * scale * ca.SX.eye(dof))[1])) / scale
    outputs = [e.p_world_ee, ca.reshape(e.R_world_ee, 9, 1), e.tau, ca.norm_2(r), gap]
    return ca.Function("out", [q, ref, params], outputs)


def _build(dof: int, oriented: bool, phase: str, counts: tuple[int, ...], name: str) -> ca.Function:
    q0 = ca.MX.sym("q0", dof)
    ref = ca.MX.sym("ref", REF_POSE if oriented else REF_POSITION)
    params, lo, hi = ca.MX.sym("params", param_size(dof)), ca.MX.sym("lo", dof), ca.MX.sym("hi", dof)
    w = ca.MX.sym("w")
    # counts: (accuracy steps,) for "plain", (torque steps, polish steps) for "torque".
    q = q0
    if phase == "plain":
        q = _iterate(dof, oriented, False, counts[0], q, LAMBDA_START, [ref, params, lo, hi])
    else:
        if counts[0]:
            q = _iterate(dof, oriented, True, counts[0], q, LAMBDA_TORQUE, [ref, params, lo, hi, w])
        if counts[1]:
            q = _iterate(dof, oriented, False, counts[1], q, LAMBDA_POLISH, [ref, params, lo, hi])
    inputs = [q0, ref, params, lo, hi] + ([w] if phase == "torque" else [])
    # One stacked output (see _run): one conversion to numpy per call instead of six.
    return ca.Function(name, inputs, [ca.vertcat(q, *_outputs(dof, oriented)(q, ref, params))])


@lru_cache(maxsize=None)
def solver_function(dof: int, oriented: bool, phase: str, counts: tuple[int, ...]) -> ca.Function:
    """The compiled per-(target, start) solver; ``phase`` is ``plain`` or ``torque``.

    Built and compiled once per joint count and variant (see :mod:`configurator._compile`).
    """
    # Counts in the name too: two libraries in one process must not export the same symbols.
    name = f"ik_{phase}_{'pose' if oriented else 'pos'}_{dof}_" + "_".join(map(str, counts))
    return compiled(name, lambda: _build(dof, oriented, phase, counts, name))
