"""Collision-free postures: the IK re-postures around an obstacle, a design folding back onto itself
at a target is rejected, the floor rejects a hanging arm, an obstacle changes the front."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from configurator.evaluation._candidate import evaluate_design
from configurator.evaluation._design import Design
from configurator.kinematics._ik import IKOptions, solve_ik
from configurator.results._pareto import non_dominated
from configurator.task._target import Target
from configurator.task._task import load_task, task_from_dict
from grammar import Derivation, Environment, Obstacle, PostureCheck, derive
from grammar._spatial import homogeneous
from testkit import grammar_of

YAW = "link_px/origin/axis_z0"  # a link along +x, the next joint's axis along z again: a SCARA link


def _task(targets: list[list[float]], environment: dict | None = None, catalog: str = "general") -> object:
    data = {"name": "t", "catalog": catalog, "base": {"x": [0, 0], "y": [0, 0], "z": [0, 0]},
            "search": {"joints": [2], "trials": 1}, "targets": [{"position": p} for p in targets]}
    if environment is not None:
        data["environment"] = environment
    return task_from_dict(data)


def test_the_ik_takes_the_elbow_the_obstacle_leaves_free() -> None:
    # Two 0.4 m yaw links reach (0.4, 0.4) elbow-right (link 1 along +x, q = (0, 90 deg)) or
    # elbow-left (link 1 along +y, q = (90, -90 deg)). A post on one elbow's link 1 picks the other.
    a = derive(grammar_of("general"), Derivation("axis_z0", (YAW, "link_px@origin"), (0.4, 0.4)))
    chain = a.chain()
    # A second target, first in the list, that no posture brings near the post: it keeps its choice.
    target = [Target(np.array([0.7, -0.2, 0.0])), Target(np.array([0.4, 0.4, 0.0]))]
    for post, q1 in (((0.2, 0.0, 0.0), np.pi / 2), ((0.0, 0.2, 0.0), 0.0)):
        env = Environment(None, (Obstacle("post", np.full(3, 0.05), homogeneous(np.eye(3), post)),))
        check = PostureCheck(a, chain, env)
        sol = solve_ik(chain, target, posture_check=check.excess)
        assert np.all(sol.position_error < 1e-6)
        assert sol.q[1, 0] == pytest.approx(q1, abs=1e-4)
        assert np.all(sol.collision == 0.0) and np.all(check.excess(sol.q) == 0.0)
        # Without the check the same arm is free to choose either: at least one start collides.
        assert np.max(check.excess(np.array([[0.0, np.pi / 2], [np.pi / 2, -np.pi / 2]]))) > 0.0


def test_a_target_whose_starts_all_collide_is_solved_again_from_the_others_free_postures() -> None:
    # A 4-joint design a search proposed on Target-3: from the 8 first starts every accurate
    # posture at one target puts attachment 2 into attachment 3; the retry finds a free one.
    task = load_task(Path(__file__).parents[2] / "examples" / "general_target3.toml")
    design = Design.from_json({"base": "axis_x180", "links": ["link_ny/origin/axis_z180", "link_py/origin/axis_z90",
                                                              "link_py/origin/axis_z0", "link_nx@origin"],
                               "lengths": [0.4416, 0.5997, 0.3535, 0.1361], "base_xyz": [0.72, -0.1727, -0.0032]})
    a = derive(grammar_of("general"), design.derivation, design.base_xyz)
    chain = a.chain().with_payload(task.payload)
    check = PostureCheck(a, chain, task.environment)
    once = solve_ik(chain, list(task.targets), IKOptions(retry_starts=0), posture_check=check.excess)
    assert np.max(once.collision) > 0.0
    sol = solve_ik(chain, list(task.targets), posture_check=check.excess)
    assert np.all(sol.collision == 0.0) and np.all(check.excess(sol.q) == 0.0)
    # Targets that were free before keep their accuracy (the retry only adds results).
    free = once.collision == 0.0
    assert np.all(sol.position_error[free] <= once.position_error[free] + 1e-7)


def test_a_free_posture_found_by_the_retry_replaces_a_free_but_inaccurate_one() -> None:
    # benchmarks/paper.py's hand-built SCARA on Target-3: at (0.9, 0.6, 0.5) every accurate
    # posture of the first starts collides and a free one misses by 0.26 m; the retry finds an
    # accurate free posture, and it must be the one chosen.
    task = load_task(Path(__file__).parents[2] / "examples" / "general_target3.toml")
    design = Design.from_json({"base": "axis_z0", "links": ["link_pz/origin/axis_z0", "link_px/origin/axis_z90",
                                                            "link_px/origin/axis_z0", "link_px@origin"],
                               "lengths": [0.5, 0.6, 0.6, 0.6], "base_xyz": [0.0, 0.0, 0.0]})
    a = derive(grammar_of("general"), design.derivation, design.base_xyz)
    chain = a.chain().with_payload(task.payload)
    check = PostureCheck(a, chain, task.environment)
    once = solve_ik(chain, list(task.targets), IKOptions(retry_starts=0), posture_check=check.excess)
    assert np.all(once.collision == 0.0) and np.max(once.position_error) > 0.2
    sol = solve_ik(chain, list(task.targets), posture_check=check.excess)
    assert np.max(sol.position_error) < 1e-6
    assert np.all(sol.collision == 0.0) and np.all(check.excess(sol.q) == 0.0)


def test_a_design_that_must_fold_back_onto_itself_never_reports_the_fold() -> None:
    # Links 0.6, 0.1, 0.6: the tip comes back to 0.1 m from the base only with link 3 folded over
    # link 1, 0.1 m apart centre to centre: 0.05 m into each other (0.15 m thick, allowance 0).
    # From the first starts alone every result is the fold: the design is infeasible, by its
    # penetration. The retry of the IK finds free postures, all far from the target.
    g = grammar_of("general")
    derivation = Derivation("axis_z0", (YAW, YAW, "link_px@origin"), (0.6, 0.1, 0.6))
    design = Design(derivation, (0.0, 0.0, 0.0))
    chain = derive(g, derivation).chain()
    folded = chain.T_world_ee(np.array([0.0, np.pi / 2, np.pi / 2]))[:3, 3]
    task = _task([folded.tolist()], {"surface": False})
    unchecked = evaluate_design(g, task, design, collisions=False)
    assert unchecked.feasible and unchecked.e_x < 1e-6  # reachable, but only by folding
    retried = evaluate_design(g, task, design)
    assert retried.ok and (not retried.feasible or (retried.e_x > 0.05 and retried.clearance >= -1e-9))
    result = evaluate_design(g, task, design, ik=IKOptions(retry_starts=0))
    assert result.ok and not result.feasible
    # The violation is the least penetration over all starts, here the fold's 0.05 m or less.
    assert 0.0 < result.violation <= 0.05 + 1e-6
    (t,) = result.targets
    assert ("attachment_1", "attachment_3") in {(a, b) for a, b, _ in t.collisions}
    assert result.clearance == pytest.approx(-result.violation, abs=1e-6)


def test_the_floor_rejects_a_hanging_arm() -> None:
    g = grammar_of("general")
    hanging = Design(Derivation("axis_y0", ("link_nz/origin/axis_z0", "link_px@origin"), (0.3, 0.3)), (0.0, 0.0, 0.5))
    on_desk = evaluate_design(g, _task([[0.3, 0.0, 0.6]]), hanging)
    assert not on_desk.feasible and any(b == "surface" for _, b, _ in on_desk.overlaps)
    free = evaluate_design(g, _task([[0.3, 0.0, 0.6]], {"surface": False}), hanging)
    assert free.violation == 0.0 and free.targets


def test_an_obstacle_between_base_and_targets_changes_the_front() -> None:
    # Random 3-joint actuator designs, all evaluated twice: without and with a board between the
    # base box and the targets. Designs through the board leave the front.
    targets = [[0.25, -0.1, 0.3], [0.25, 0.1, 0.3], [0.3, 0.0, 0.4]]
    board = {"obstacles": [{"name": "board", "size": [0.02, 0.6, 0.25], "position": [0.12, 0.0, 0.125]}]}
    g = grammar_of("actuator_module")
    plain, walled = _task(targets, {}, "actuator_module"), _task(targets, board, "actuator_module")
    rng = np.random.default_rng(3)
    designs = [Design(g.random(rng, 3), tuple(rng.uniform([-0.2, -0.2, -0.1], [0.0, 0.2, 0.1]))) for _ in range(40)]
    fronts = []
    for task in (plain, walled):
        results = [evaluate_design(g, task, d) for d in designs]
        feasible = [k for k, r in enumerate(results) if r.feasible]
        fronts.append({feasible[i] for i in non_dominated([(results[k].e_x, results[k].e_tau) for k in feasible])})
        if task is walled:
            assert all(results[k].clearance >= -1e-6 for k in fronts[-1])
    assert fronts[0] != fronts[1]
    # Some design of the board-free front is kept off the walled one because it meets the board.
    def meets_board(r) -> bool:
        named = list(r.overlaps) + [c for t in r.targets for c in t.collisions]
        return not r.feasible and any("board" in (a, b) for a, b, _ in named)

    assert any(meets_board(evaluate_design(g, walled, designs[k])) for k in fronts[0] - fronts[1])
