"""The recording draws the task's environment and the parts that collide, at the posture where
they collide: a design that reaches its target only by folding back onto itself, a board in
the world, the mounting surface at each design's base. Read back from the .rrd."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import optuna
import pytest

from configurator.evaluation._candidate import build, evaluate_design
from configurator.evaluation._design import Design
from configurator.kinematics._ik import IKOptions
from configurator.recording import _layout as L
from configurator.recording import _recording as R
from configurator.recording._documents import candidate_summary
from configurator.results._results import TrialRecord
from configurator.search._search import ATTR_DESIGN, ATTR_RESULT
from configurator.task._task import task_from_dict
from grammar import Derivation, base_underside, derive
from rrdkit import one, read_rows
from testkit import grammar_of

YAW = "link_px/origin/axis_z0"  # a link along +x, the next joint's axis along z again
FOLDED = Derivation("axis_z0", (YAW, YAW, "link_px@origin"), (0.6, 0.1, 0.6))  # links 0.6, 0.1, 0.6 m
BOARD = {"name": "board", "size": [0.3, 0.4, 0.02], "position": [0.5, 0.5, 0.8], "rpy_deg": [0.0, 0.0, 30.0]}


def _record(tmp_path: Path, environment: dict, base: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> tuple:
    g = grammar_of("general")
    chain = derive(g, FOLDED).chain()
    folded = chain.T_world_ee(np.array([0.0, np.pi / 2, np.pi / 2]))[:3, 3]  # only the fold reaches it
    task = task_from_dict({"name": "env", "catalog": "general", "base": {"x": [0, 0], "y": [0, 0], "z": [0, 0]},
                           "search": {"joints": [3], "trials": 1}, "targets": [{"position": folded.tolist()}],
                           "environment": environment})
    designs = [Design(FOLDED, base)]
    study = optuna.create_study(directions=["minimize", "minimize"])
    results = []
    for design in designs:
        # Without the IK's retry only the fold is found: its colliding parts are what is drawn.
        result = evaluate_design(g, task, design, ik=IKOptions(retry_starts=0))
        results.append(result)
        study.add_trial(optuna.trial.create_trial(values=[result.e_x, result.e_tau],
                                                  user_attrs={ATTR_DESIGN: design.to_json(), ATTR_RESULT: result.to_json()}))
    return task, g, results, read_rows(R.record_run(tmp_path, task, g, study))


def test_colliding_parts_red_at_the_posture_where_they_collide(tmp_path: Path) -> None:
    task, g, (result,), rows = _record(tmp_path, {"surface": False})
    (target,) = result.targets
    colliding = {name for pair in target.collisions for name in pair[:2]}
    assert {"attachment_1", "attachment_3"} <= colliding
    # Its summary names the posture collision, not a zero-posture overlap it does not have.
    text = candidate_summary(TrialRecord(0, "COMPLETE", Design(FOLDED, (0.0, 0.0, 0.0)), result, {}), None, 0)
    assert "collide at a target posture" in text and "target 1: attachment_1 / attachment_3" in text
    assert "parts overlap" not in text
    boxes = one(rows, L.PARTS.format(k=1), 0)
    chain = build(g, Design(FOLDED, (0.0, 0.0, 0.0))).chain()
    owners = [b.name for b in chain.bodies for _ in b.boxes]
    red = [c == int(R._OVERLAP_PACKED) for c in boxes["Boxes3D:colors"]]
    assert red == [name in colliding for name in owners] and any(red)
    assert L.ENVIRONMENT not in rows and L.SURFACE not in rows  # no environment: nothing drawn


def test_environment_boxes_and_the_surface_at_each_base(tmp_path: Path) -> None:
    task, g, _, rows = _record(tmp_path, {"surface": 0.0 - 0.5, "obstacles": [BOARD]})
    env = one(rows, L.ENVIRONMENT, None)
    assert env["Boxes3D:labels"] == ["board", "mounting surface"]
    (board, surface) = env["Boxes3D:centers"]
    assert np.allclose(board, BOARD["position"], atol=1e-6) and surface[2] == pytest.approx(-0.5)
    assert np.allclose(env["Boxes3D:half_sizes"][0], np.array(BOARD["size"]) / 2, atol=1e-6)
    x, y, z, w = env["Boxes3D:quaternions"][0]  # 30 deg about z
    assert np.allclose([x, y, abs(z), abs(w)], [0, 0, np.sin(np.radians(15)), np.cos(np.radians(15))], atol=1e-6)
    # A surface at the base mount's underside moves with each design: drawn per candidate.
    base = (0.05, -0.02, 0.13)
    task, g, _, rows = _record(tmp_path / "at_base", {"surface": True}, base)
    (centre,) = one(rows, L.SURFACE, 0)["Boxes3D:centers"]
    chain = build(g, Design(FOLDED, base)).chain()
    assert centre[2] == pytest.approx(base_underside(chain), abs=1e-6)
