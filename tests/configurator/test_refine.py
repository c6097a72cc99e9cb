"""The continuous refinement: its model of the chain against the grammar's own chains, and what
it finds against the IK's evaluation of the refined design."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import configurator as cf
from configurator.evaluation._candidate import refine_design
from configurator.kinematics._refine import KNEE, LengthModel, RefineOptions, residual_function
from grammar import Derivation, Grammar, load_catalog

ROOT = Path(__file__).resolve().parents[2]


def _target3() -> tuple["cf.Task", Grammar]:
    task = cf.load_task(ROOT / "examples" / "general_target3.toml")
    return task, Grammar(load_catalog(task.catalog_path))


def test_the_length_model_reproduces_the_grammars_chains_and_torques() -> None:
    # Packed at common lengths, the model must give the chain at any other lengths and base, and
    # its compiled residual the torques SerialChain.gravity_torque computes (numpy, no CasADi).
    task, g = _target3()
    links = ("link_pz/origin/axis_x90", "link_nx/origin/axis_y0", "link_py/origin/axis_z270", "link_px@origin")
    base0 = np.array([0.1, -0.2, -0.3])

    def chain(lengths, base):
        return cf.build(g, cf.Design(Derivation("axis_y90", links, tuple(lengths)), tuple(base))).chain().with_payload(0.2)

    lo, hi = 0.1, 0.6
    model = LengthModel(lambda u: chain([lo + u * (hi - lo)] * 4, base0), base0, [True] * 4, chain([0.3] * 4, base0))
    assert model.verify(base0, np.full(4, 0.4))
    rng = np.random.default_rng(0)
    f = residual_function(4, 1)
    for _ in range(5):
        u, base = rng.uniform(size=4), base0 + rng.uniform(-0.5, 0.5, size=3)
        c = chain(lo + u * (hi - lo), base)
        q = rng.uniform(c.lower, c.upper)
        ref = rng.uniform(-1, 1, size=3)
        r, J = f(np.concatenate([base, u, q]), model.P0, model.C, base0, ref[:, None], 1.0)
        assert r[:3] == pytest.approx(c.T_world_ee(q)[:3, 3] - ref, abs=1e-9)
        assert r[3:] == pytest.approx(c.gravity_torque(q), abs=1e-9)
        # The Jacobian against central differences of the grammar's chains in each length.
        for j in range(4):
            h = 1e-6
            up, down = u.copy(), u.copy()
            up[j] += h
            down[j] -= h
            fd = chain(lo + up * (hi - lo), base).gravity_torque(q) - chain(lo + down * (hi - lo), base).gravity_torque(q)
            assert J[3:, 3 + j] == pytest.approx(fd / (2 * h), rel=1e-5, abs=1e-6)


def test_refinement_turns_a_scara_topology_into_the_zero_torque_design() -> None:
    # Vertical first link, then three horizontal links on vertical axes: at the right base and
    # lengths every target of Target-3 is reachable with zero torque. From a proposal 3.8 m off,
    # the refined design, evaluated by the IK alone, reaches every target within 1 mm.
    task, g = _target3()
    links = ("link_pz/origin/axis_z0", "link_px/origin/axis_z0", "link_px/origin/axis_z0", "link_px@origin")
    proposal = cf.Design(Derivation("axis_z0", links, (0.3, 0.3, 0.3, 0.3)), (0.0, 0.0, -0.5))
    before = cf.evaluate_design(g, task, proposal)
    refined = refine_design(g, task, proposal, 1e-3)
    after = cf.evaluate_design(g, task, refined)
    assert before.e_x > 1.0
    assert after.feasible and max(t.error for t in after.targets) < 1e-3 and after.e_tau < 1e-6
    low, high = np.array(task.base_ranges).T
    assert np.all(low - 1e-12 <= refined.base_xyz) and np.all(np.array(refined.base_xyz) <= high + 1e-12)
    assert all(0.1 - 1e-12 <= v <= 0.6 + 1e-12 for v in refined.derivation.lengths)


def test_far_from_the_targets_the_refinement_minimises_the_sum_of_errors() -> None:
    # An all-yaw arm keeps its tip in one horizontal plane. Target-1 has three targets at
    # z = 0.4 m and one at 0.9 m: the least sum of errors puts the plane at 0.4 m (E_x 0.5 m);
    # least squares put it at the mean height 0.525 m (E_x 3 x 0.125 + 0.375 = 0.75 m). With
    # the knee the three low targets are in the quadratic zone, balancing the high one's pull
    # 2 knee: their plane sits knee / 3 above them, E_x = 0.5 + 2 knee / 3.
    task = cf.load_task(ROOT / "examples" / "general_target1.toml")
    g = Grammar(load_catalog(task.catalog_path))
    assert sorted(t.position[2] for t in task.targets) == pytest.approx([0.4, 0.4, 0.4, 0.9])
    links = ("link_py/origin/axis_z270", "link_pz/origin/axis_z180", "link_px@origin")
    proposal = cf.Design(Derivation("axis_z270", links, (0.35, 0.35, 0.35)), (0.0, 0.0, 0.0))
    e_x = {}
    for knee in (0.0, KNEE):
        refined = refine_design(g, task, proposal, 1e-2, RefineOptions(knee=knee))
        result = cf.evaluate_design(g, task, refined)
        assert result.feasible and result.e_tau < 1e-9
        e_x[knee] = result.e_x
    assert e_x[0.0] == pytest.approx(0.75, abs=2e-3)
    assert e_x[KNEE] == pytest.approx(0.5 + 2 * KNEE / 3, abs=2e-3)


def test_without_continuous_lengths_only_the_base_moves() -> None:
    task = cf.load_task(ROOT / "examples" / "lighting.toml")
    g = Grammar(load_catalog(task.catalog_path))
    for seed in range(50):  # the first random 3-joint derivation that does not overlap at the box centre
        proposal = cf.Design(g.random(np.random.default_rng(seed), 3), (-0.5, 0.0, -0.5))
        before = cf.evaluate_design(g, task, proposal)
        if before.feasible:
            break
    refined = refine_design(g, task, proposal, 1e-6)
    after = cf.evaluate_design(g, task, refined)
    assert refined.derivation == proposal.derivation and refined.base_xyz != proposal.base_xyz
    assert after.e_x < before.e_x


def test_the_refinement_starts_the_base_at_the_box_point_nearest_the_targets() -> None:
    # Lighting's targets have their centroid at (0.233, 0, 0.34) m, outside the base box
    # x, z in [-1, 0]: the start is the box's nearest point, (0, 0, 0). The base has local optima:
    # this topology refined from the box centre settles 2 cm off the targets at more torque.
    from configurator.search._space import base_start

    task = cf.load_task(ROOT / "examples" / "lighting.toml")
    g = Grammar(load_catalog(task.catalog_path))
    assert base_start(task) == pytest.approx((0.0, 0.0, 0.0))
    links = ("attachment_2_straight_150/both_ends/r90", "attachment_2_straight_150/both_ends/r90",
             "attachment_2_straight_150@both_ends")
    results = {}
    for name, start in (("near", base_start(task)), ("centre", (-0.5, 0.0, -0.5))):
        refined = refine_design(g, task, cf.Design(Derivation("side", links, (None, None, None)), start), 1e-4)
        results[name] = cf.evaluate_design(g, task, refined)
        assert results[name].feasible
    assert results["near"].e_x < 1e-3 and results["near"].e_tau < 7.0
    assert results["centre"].e_x > 0.01 and results["centre"].e_tau > results["near"].e_tau


def test_the_search_s_torque_weights_reach_the_low_torque_end_of_a_trade_off() -> None:
    # Target-1, 3 joints: yaw, then a pitch arm that lifts the tip to the high target. Refined at
    # weight 1 m^2 it still reaches all four (E_x 0.06 m, E_tau 12.5 N m); the search's
    # least-torque designs of it drop the high target (about 0.2 m) for a fraction of the torque,
    # which only a weight of order 1e2-1e3 asks for. The top of the search's range must get there:
    # the default search found 1.5 N m at E_x 0.29 m with the range capped at 1.
    from configurator.search._space import TORQUE_WEIGHT, base_start

    task = cf.load_task(ROOT / "examples" / "general_target1.toml").with_overrides(joints=(3,))
    g = Grammar(load_catalog(task.catalog_path))
    links = ("link_pz/origin/axis_z180", "link_py/origin/axis_x270", "link_nx@origin")
    proposal = cf.Design(Derivation("axis_z90", links, (0.35, 0.35, 0.35)), base_start(task))
    result = cf.evaluate_design(g, task, refine_design(g, task, proposal, TORQUE_WEIGHT[1]))
    assert result.feasible
    assert result.e_x < 0.25 and result.e_tau < 1.0, (result.e_x, result.e_tau)
    assert sum(t.error < 0.01 for t in result.targets) == 3
