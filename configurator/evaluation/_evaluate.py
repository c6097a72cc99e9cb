"""Evaluation of one candidate robot on a task's targets: the paper's E_x and E_tau.

For each target i the IK (:mod:`configurator._ik`) gives joint angles q_i, the reached position
x_i and the static gravity torque tau_i; then

    E_x   = sum_i || x_i - x_ref_i ||_2   [m]      (position only, as in the paper)
    E_tau = sum_i || tau_i ||_2           [N m]

Orientation errors [rad] are reported beside them (``E_orientation``), never mixed into E_x.
Nothing numerical escapes as an exception: a NaN, a malformed target or a CasADi error gives an
Evaluation with ``ok=False``, a ``reason``, NaN per-target arrays and infinite sums.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from grammar import SerialChain, is_proper_rotation

from ..kinematics._ik import IKOptions, PostureCheckFn, solve_ik
from ..task._target import Target

#: [m] a target counts as reached when the position error is below this (the benchmarks'
#: success criterion, the recording's green line, the viewer's "reaches every target").
REACHED = 1e-3


@dataclass(frozen=True, eq=False)
class Evaluation:
    """The result of :func:`evaluate` (T targets, N joints).

    Attributes:
        ok: False when the evaluation failed; then ``reason`` says why.
        reason: "" when ok.
        q: (T, N) joint angles [rad].
        position: (T, 3) reached end-effector positions in the world frame [m].
        error: (T,) position errors ||x_i - x_ref_i|| [m].
        tau: (T, N) static gravity torques [N m] (pinocchio's sign: what the motors apply).
        orientation_error: (T,) angle to the target rotation or tool axis [rad]; NaN for a
            target without one.
        E_x: sum of ``error`` [m]. E_tau: sum of ||tau_i|| [N m].
        E_orientation: sum of the orientation errors that were asked for [rad].
        collision: (T,) penetration beyond the allowances [m] at each chosen posture (0 when
            collision-free or without a posture check).
    """

    ok: bool
    reason: str
    q: np.ndarray
    position: np.ndarray
    error: np.ndarray
    tau: np.ndarray
    orientation_error: np.ndarray
    E_x: float
    E_tau: float
    E_orientation: float
    collision: np.ndarray | None = None

    @property
    def reached(self) -> np.ndarray:
        """(T,) bool: position error below :data:`REACHED`."""
        return self.error < REACHED


def _failed(reason: str, targets: int, dof: int) -> Evaluation:
    def nan(*shape: int) -> np.ndarray:
        return np.full(shape, np.nan)

    # Infinite sums: a failed candidate sorts behind every real one.
    return Evaluation(False, reason, nan(targets, dof), nan(targets, 3), nan(targets), nan(targets, dof),
                      nan(targets), np.inf, np.inf, np.inf)


def as_targets(targets: Sequence[Target] | np.ndarray) -> list[Target]:
    """Targets from a sequence of :class:`Target` or an (T, 3) array of positions [m]."""
    if isinstance(targets, np.ndarray) or (len(targets) and not isinstance(targets[0], Target)):
        return [Target(np.asarray(p, dtype=float)) for p in np.atleast_2d(np.asarray(targets, dtype=float))]
    return list(targets)


def _check(targets: list[Target]) -> tuple[list[Target], str]:
    """Targets as float arrays with unit axes, or the reason they are not usable."""
    out = []
    for k, t in enumerate(targets):
        p = np.asarray(t.position, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            return [], f"target {k}: position must be 3 finite numbers [m], got {t.position!r}"
        rotation = axis = None
        if t.rotation is not None:
            rotation = np.asarray(t.rotation, dtype=float)
            if not is_proper_rotation(rotation):
                return [], f"target {k}: rotation must be a proper 3x3 rotation matrix, got {t.rotation!r}"
        elif t.axis is not None:
            axis = np.asarray(t.axis, dtype=float)
            norm = np.linalg.norm(axis) if axis.shape == (3,) else np.nan
            if not np.isfinite(norm) or norm < 1e-9:
                return [], f"target {k}: axis must be a nonzero 3-vector, got {t.axis!r}"
            axis = axis / norm
        out.append(Target(p, rotation, axis))
    return out, ""


def evaluate(chain: SerialChain, targets: Sequence[Target] | np.ndarray, payload: float | None = None,
             options: IKOptions = IKOptions(), posture_check: PostureCheckFn | None = None) -> Evaluation:
    """Solve the IK of every target on ``chain`` and sum the errors and torques.

    Args:
        chain: the robot; its payload is whatever ``chain.with_payload(mass)`` put on it.
        targets: :class:`Target` list, or an (T, 3) array of positions in the world frame [m].
        payload: if given, a point mass [kg] at the end effector replacing the chain's payload.
        options: IK settings.
        posture_check: postures -> penetration [m] (see :func:`configurator.kinematics._ik.solve_ik`).
    """
    try:
        targets = as_targets(targets)
    except (TypeError, ValueError) as exc:
        return _failed(f"targets are not usable: {exc}", 0, chain.dof)
    T, n = len(targets), chain.dof
    if T == 0:
        return _failed("no targets", 0, n)
    if payload is not None:
        if not (np.isfinite(payload) and payload >= 0.0):
            return _failed(f"payload must be a finite mass >= 0 kg, got {payload!r}", T, n)
        chain = chain.with_payload(float(payload))
    targets, reason = _check(targets)
    if reason:
        return _failed(reason, T, n)
    try:
        sol = solve_ik(chain, targets, options, posture_check)
    except Exception as exc:  # noqa: BLE001 - CasADi raises RuntimeError, numpy many kinds
        return _failed(f"IK raised {type(exc).__name__}: {exc}", T, n)
    values = (sol.q, sol.p_world_ee, sol.tau, sol.position_error, sol.orientation_error)
    if not all(np.all(np.isfinite(v)) for v in values):
        bad = sorted(set(np.flatnonzero(~np.isfinite(sol.position_error) | ~np.all(np.isfinite(sol.tau), axis=1)
                                        | ~np.all(np.isfinite(sol.q), axis=1))))
        return _failed(f"IK produced non-finite numbers (targets {bad}); is the chain's data finite?", T, n)
    oriented = np.array([t.rotation is not None or t.axis is not None for t in targets])
    orientation = np.where(oriented, sol.orientation_error, np.nan)
    return Evaluation(True, "", sol.q, sol.p_world_ee, sol.position_error, sol.tau, orientation,
                      float(np.sum(sol.position_error)), float(np.sum(np.linalg.norm(sol.tau, axis=1))),
                      float(np.sum(sol.orientation_error[oriented])), sol.collision)
