"""IK and evaluation: torque-weighted regularisation against an exhaustive sweep, unreachable
targets, orientation targets, failures that must not raise."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import grammar
from configurator import Evaluation, IKOptions, Target, evaluate, solve_ik
from configurator.evaluation import _evaluate
from configurator.kinematics import _ik

GENERAL = grammar.Grammar(grammar.load_catalog(grammar.resolve_catalog_path("general")))
ACTUATOR = grammar.Grammar(grammar.load_catalog(grammar.resolve_catalog_path("actuator_module")))
# Yaw root, then three parallel pitch joints: redundant (1-D self-motion) for position targets.
YAW_3PITCH = grammar.Derivation(
    "axis_z0", ("link_pz/origin/axis_y0", "link_px/origin/axis_z0", "link_px/origin/axis_z0", "link_px@origin"),
    (0.3, 0.4, 0.3, 0.25))
# Yaw, two pitches, then a spherical wrist (roll, pitch, roll meeting at one point).
ARM_6 = grammar.Derivation(
    "axis_z0", ("link_pz/origin/axis_y0", "link_px/origin/axis_z0", "link_px/origin/axis_x0", "link_pz/origin/axis_y0",
                "link_ny/origin/axis_y0", "link_nz@origin"), (0.3, 0.4, 0.3, 0.1, 0.1, 0.1))


def _chain(g: grammar.Grammar, d: grammar.Derivation, payload: float, base=(0.0, 0.0, 0.0)) -> grammar.SerialChain:
    return grammar.derive(g, d, base).chain().with_payload(payload)


def _fk_targets(chain: grammar.SerialChain, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    q = np.random.default_rng(seed).uniform(chain.lower, chain.upper, size=(count, chain.dof))
    return q, np.array([chain.T_world_ee(qi)[:3, 3] for qi in q])


# ---------------------------------------------------------------- exhaustive sweep (numpy only)


def _batch_fk(chain: grammar.SerialChain, Q: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """Joint frames (B, 4, 4) and T_world_ee of a batch of postures, by the chain's URDF rule."""
    T = np.broadcast_to(chain.T_world_base, (len(Q), 4, 4)).copy()
    frames = []
    for j, joint in enumerate(chain.joints):
        k = joint.axis
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        s, c = np.sin(Q[:, j])[:, None, None], np.cos(Q[:, j])[:, None, None]
        R = np.zeros((len(Q), 4, 4))
        R[:, :3, :3], R[:, 3, 3] = np.eye(3) + s * K + (1 - c) * (K @ K), 1.0
        T = T @ joint.T_parent_joint @ R
        frames.append(T)
    return frames, T @ chain.T_joint_ee


def _solve_others(chain, x_ref, fixed_values, fixed=3, starts=8) -> np.ndarray:
    """Postures reaching x_ref exactly (< 1e-9 m) with joint ``fixed`` at each given value:
    Newton on the other three joints from several starts; only those inside the limits."""
    lo, hi = chain.lower, chain.upper
    free = [j for j in range(chain.dof) if j != fixed]
    Q = np.zeros((len(fixed_values) * starts, chain.dof))
    Q[:, fixed] = np.repeat(fixed_values, starts)
    Q[:, free] = np.random.default_rng(0).uniform(lo[free], hi[free], size=(len(Q), len(free)))
    for _ in range(60):
        frames, T = _batch_fk(chain, Q)
        p = T[:, :3, 3]
        J = np.stack([np.cross(frames[j][:, :3, :3] @ chain.joints[j].axis, p - frames[j][:, :3, 3]) for j in free], 2)
        H = np.einsum("bki,bkj->bij", J, J) + 1e-9 * np.eye(len(free))
        step = -np.linalg.solve(H, np.einsum("bki,bk->bi", J, p - x_ref)[..., None])[..., 0]
        Q[:, free] += np.clip(step, -0.5, 0.5)
    Q = (Q + np.pi) % (2 * np.pi) - np.pi
    err = np.linalg.norm(_batch_fk(chain, Q)[1][:, :3, 3] - x_ref, axis=1)
    return Q[(err < 1e-9) & np.all((Q >= lo - 1e-12) & (Q <= hi + 1e-12), axis=1)]


def _sweep_min_torque(chain, x_ref, fixed=3) -> float:
    """Min ||tau|| [N m] over every posture reaching x_ref: a grid over the last joint, then a
    grid 200x finer around the best (the minimum of ||tau|| can be a sharp V)."""
    lo, hi = chain.lower[fixed], chain.upper[fixed]
    best = np.inf
    values = np.linspace(lo, hi, 721)
    for _ in range(2):
        Q = _solve_others(chain, x_ref, values, fixed)
        tau = np.linalg.norm([chain.gravity_torque(q) for q in Q], axis=1)
        k = int(np.argmin(tau))
        best = min(best, float(tau[k]))
        h = values[1] - values[0]
        values = np.clip(np.linspace(Q[k, fixed] - 3 * h, Q[k, fixed] + 3 * h, 601), lo, hi)
    return best


def test_torque_regularisation_finds_the_minimum_torque_posture():
    chain = _chain(GENERAL, YAW_3PITCH, 1.0)
    _, x = _fk_targets(chain, 4, seed=5)
    result = evaluate(chain, x)
    assert result.ok
    for k in range(len(x)):
        reference = _sweep_min_torque(chain, x[k])
        assert result.error[k] < 1e-9
        assert np.linalg.norm(result.tau[k]) <= 1.01 * reference, (k, np.linalg.norm(result.tau[k]), reference)


def test_torque_regularisation_never_costs_accuracy_and_lowers_torque():
    chain = _chain(GENERAL, YAW_3PITCH, 0.5, base=(0.2, -0.1, 0.3))
    _, x = _fk_targets(chain, 200, seed=6)
    project = evaluate(chain, x)
    plain = evaluate(chain, x, options=IKOptions(torque_weight=0.0))
    assert project.ok and plain.ok
    assert np.all(project.error < 1e-3) and np.all(plain.error < 1e-3)
    assert np.all(project.error <= plain.error + IKOptions().tolerance)
    lower = np.linalg.norm(project.tau, axis=1) <= np.linalg.norm(plain.tau, axis=1) + 1e-9
    assert lower.mean() >= 0.95
    assert project.E_tau < plain.E_tau


@pytest.mark.parametrize("g, d", [
    (GENERAL, grammar.Derivation("axis_y0", ("link_px/origin/axis_z0",) * 2 + ("link_px@origin",), (0.3, 0.4, 0.25))),
    (ACTUATOR, grammar.Derivation("upright", ("attachment_2_straight_100/both_ends/r0",
                                              "attachment_2_straight_150/both_ends/r0",
                                              "attachment_2_straight_60@both_ends"), (None,) * 3)),
], ids=["general_horizontal", "actuator_vertical"])
def test_unreachable_target_error_is_distance_minus_reach(g, d):
    chain = _chain(g, d, 0.5, base=(0.1, -0.2, 0.3))
    o_1 = chain.joint_frames(np.zeros(chain.dof))[1][:3, 3]
    tip = chain.T_world_ee(np.zeros(chain.dof))[:3, 3]  # the zero posture is a straight line
    reach = np.linalg.norm(tip - o_1)
    extra = np.array([0.005, 0.05, 0.3, 1.0])
    result = evaluate(chain, o_1 + (reach + extra)[:, None] * (tip - o_1) / reach)
    assert result.ok
    np.testing.assert_allclose(result.error, extra, atol=1e-6, rtol=0)
    assert result.E_x == pytest.approx(float(np.sum(result.error)))


@pytest.mark.parametrize("mode", ["rotation", "axis"])
def test_orientation_targets_are_reached_on_a_6_joint_arm(mode):
    chain = _chain(GENERAL, ARM_6, 0.5)
    q, _ = _fk_targets(chain, 30, seed=0)
    poses = [chain.T_world_ee(qi) for qi in q]
    if mode == "rotation":
        targets = [Target(T[:3, 3], rotation=T[:3, :3]) for T in poses]
    else:
        targets = [Target(T[:3, 3], axis=T[:3, 2]) for T in poses]
    result = evaluate(chain, targets)
    assert result.ok
    assert np.all(result.error < 1e-6) and np.all(result.orientation_error < 1e-6)
    for k, qk in enumerate(result.q):  # the reported orientation error is the real one
        R = chain.T_world_ee(qk)[:3, :3]
        ref = poses[k][:3, :3]
        angle = (np.arccos(np.clip((np.trace(ref.T @ R) - 1) / 2, -1, 1)) if mode == "rotation"
                 else np.arccos(np.clip(R[:, 2] @ ref[:, 2], -1, 1)))
        assert angle < 1e-5


def test_mixed_targets_and_unnormalised_axes():
    """Position-only and oriented targets in one call; an axis given at any length."""
    chain = _chain(GENERAL, ARM_6, 0.5)
    q, _ = _fk_targets(chain, 3, seed=8)
    T = [chain.T_world_ee(qi) for qi in q]
    targets = [Target(T[0][:3, 3]), Target(T[1][:3, 3], axis=3.0 * T[1][:3, 2]), Target(T[2][:3, 3], rotation=T[2][:3, :3])]
    result = evaluate(chain, targets)
    assert result.ok and np.all(result.error < 1e-6)
    assert np.isnan(result.orientation_error[0]) and np.all(result.orientation_error[1:] < 1e-6)
    assert solve_ik(chain, []).q.shape == (0, 6)


def test_orientation_targets_on_random_6_joint_arms_of_both_catalogs():
    rng = np.random.default_rng(21)
    reached = []
    for g in (GENERAL, ACTUATOR):
        for _ in range(8):
            chain = grammar.derive(g, g.random(rng, 6), tuple(rng.uniform(-0.5, 0.5, 3))).chain().with_payload(0.3)
            q, _ = _fk_targets(chain, 6, seed=int(rng.integers(1 << 30)))
            poses = [chain.T_world_ee(qi) for qi in q]
            for targets in ([Target(T[:3, 3], rotation=T[:3, :3]) for T in poses],
                            [Target(T[:3, 3], axis=T[:3, 2]) for T in poses]):
                result = evaluate(chain, targets)
                assert result.ok
                reached += list((result.error < 1e-3) & (result.orientation_error < 1e-3))
    assert np.mean(reached) >= 0.97


def test_results_are_consistent_with_the_chain():
    """q within limits; reached position, torque and sums agree with SerialChain's numpy code."""
    rng = np.random.default_rng(3)
    chain = grammar.derive(ACTUATOR, ACTUATOR.random(rng, 4), (0.0, 0.1, 0.2)).chain()
    x = rng.uniform(-0.4, 0.4, size=(12, 3))  # reachable or not
    result = evaluate(chain, x, payload=0.7)
    loaded = chain.with_payload(0.7)
    assert result.ok and result.reason == ""
    assert np.all(result.q >= chain.lower) and np.all(result.q <= chain.upper)
    for k, q in enumerate(result.q):
        np.testing.assert_allclose(result.position[k], loaded.T_world_ee(q)[:3, 3], atol=1e-12)
        np.testing.assert_allclose(result.tau[k], loaded.gravity_torque(q), atol=1e-9)
    np.testing.assert_allclose(result.error, np.linalg.norm(result.position - x, axis=1), atol=1e-12)
    assert result.E_x == pytest.approx(result.error.sum())
    assert result.E_tau == pytest.approx(np.linalg.norm(result.tau, axis=1).sum())
    assert np.all(np.isnan(result.orientation_error)) and result.E_orientation == 0.0
    np.testing.assert_array_equal(_ik.start_postures(chain, 8)[0], np.zeros(chain.dof))


# ---------------------------------------------------------------- failures are results


def _assert_failed(result: Evaluation, *words: str) -> None:
    assert isinstance(result, Evaluation) and not result.ok
    assert all(w in result.reason for w in words), result.reason
    assert result.E_x == np.inf and result.E_tau == np.inf
    assert np.all(np.isnan(result.q))


def test_nan_target_is_a_failed_evaluation():
    chain = _chain(GENERAL, YAW_3PITCH, 0.0)
    _assert_failed(evaluate(chain, np.array([[0.3, 0.1, 0.2], [np.nan, 0.0, 0.1]])), "target 1", "position")
    _assert_failed(evaluate(chain, [Target(np.zeros(3), axis=np.zeros(3))]), "target 0", "axis")
    _assert_failed(evaluate(chain, [Target(np.zeros(3), rotation=2 * np.eye(3))]), "rotation")
    _assert_failed(evaluate(chain, []), "no targets")
    _assert_failed(evaluate(chain, [[0.1, 0.2, 0.3]], payload=float("nan")), "payload")


def test_nan_in_the_chain_is_a_failed_evaluation():
    chain = _chain(GENERAL, YAW_3PITCH, 0.0)
    broken = chain.joints[1].T_parent_joint.copy()
    broken[0, 3] = np.nan
    joints = (chain.joints[0], dataclasses.replace(chain.joints[1], T_parent_joint=broken)) + chain.joints[2:]
    _assert_failed(evaluate(dataclasses.replace(chain, joints=joints), [[0.3, 0.1, 0.2]]), "non-finite")


def test_exception_inside_the_solver_is_a_failed_evaluation(monkeypatch):
    def boom(*args, **kwargs):
        raise RuntimeError("casadi: something broke")

    monkeypatch.setattr(_evaluate, "solve_ik", boom)
    _assert_failed(evaluate(_chain(GENERAL, YAW_3PITCH, 0.0), [[0.3, 0.1, 0.2]]), "RuntimeError", "something broke")


def test_many_targets_in_chunks_give_what_each_target_gets_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    # 40 targets x 8 starts = 320 samples in calls of 100 (100, 100, 100, 20) on a redundant arm
    # (torque phase on): without a posture check each target's result depends on nothing else.
    monkeypatch.setattr(_ik, "CHUNK", 100)
    chain = _chain(GENERAL, YAW_3PITCH, 0.3)
    _, x = _fk_targets(chain, 40, 11)
    x[::5] += 2.0  # some out of reach
    together = solve_ik(chain, [Target(p) for p in x])
    for k, p in enumerate(x):
        alone = solve_ik(chain, [Target(p)])
        np.testing.assert_array_equal(together.q[k], alone.q[0])
        np.testing.assert_array_equal(together.tau[k], alone.tau[0])
    assert np.sum(together.position_error < 1e-6) >= 30 and np.all(together.position_error[::5] > 1.0)
