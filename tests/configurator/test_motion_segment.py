"""The segment checker's spacing bound, against pinocchio and coal at 10x the density."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from grammar import Environment, Obstacle, PostureCheck, expand_xacro, xacro_document
from grammar._spatial import homogeneous
from configurator.motion import SPACING, SegmentCheck
from testkit import assembly

DENSER = 10


def _pinocchio(asm, tmp_path: Path):
    import pinocchio as pin

    urdf = tmp_path / "robot.urdf"
    urdf.write_text(expand_xacro(xacro_document(asm, 0.0)))
    model = pin.buildModelFromUrdf(str(urdf))
    geom = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.COLLISION)
    return model, model.createData(), geom, pin.GeometryData(geom)


def _q(model, chain, q):
    out = np.zeros(model.nq)
    for joint, angle in zip(chain.joints, q):
        out[model.joints[model.getJointId(joint.name)].idx_q] = angle
    return out


def _corners(model, data, geom, gdata, chain, Q) -> np.ndarray:
    """(P, boxes, 8, 3) world corners of every collision box, from pinocchio."""
    import pinocchio as pin

    out = []
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    for q in Q:
        pin.updateGeometryPlacements(model, data, geom, gdata, _q(model, chain, q))
        out.append([(M.rotation @ (g.geometry.halfSide * signs).T).T + M.translation
                    for g, M in zip(geom.geometryObjects, gdata.oMg)])
    return np.array(out)


@pytest.mark.parametrize("catalog, seed, joints", [("actuator_module", 1, 3), ("general", 4, 4), ("general", 11, 5)])
def test_no_box_corner_moves_more_than_the_spacing_between_two_checks(tmp_path: Path, catalog, seed, joints) -> None:
    """Pinocchio's corners at 10x the density: the path each corner travels between two checked
    postures (a lower bound of its true path) stays within SPACING; and the bound is not idle."""
    asm = assembly(catalog, seed, joints)
    chain = asm.chain()
    seg = SegmentCheck(PostureCheck(asm, chain))
    model, data, geom, gdata = _pinocchio(asm, tmp_path)
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(3):
        q_a, q_b = (chain.lower + rng.uniform(size=chain.dof) * (chain.upper - chain.lower) for _ in range(2))
        n = seg.steps(q_a, q_b)
        s = np.linspace(0.0, 1.0, DENSER * n + 1)
        C = _corners(model, data, geom, gdata, chain, q_a[None] + s[:, None] * (q_b - q_a)[None])
        step = np.linalg.norm(np.diff(C, axis=0), axis=3)  # (fine steps, boxes, 8)
        per_check = step.reshape(n, DENSER, *step.shape[1:]).sum(axis=1)
        worst = max(worst, float(per_check.max()))
        assert per_check.max() <= SPACING + 1e-12
    assert worst > 0.2 * SPACING  # the steps are not needlessly fine either


def test_coal_at_ten_times_the_density_finds_nothing_the_checks_miss(tmp_path: Path) -> None:
    """A thin box across the sweep of a 3-joint arm: coal's least signed distance at 10x the
    density is never more than SPACING / 2 below coal's at the checked postures (every fine
    posture is within SPACING / 2 of travel of a checked one), and wherever coal finds a
    penetration at 10x deeper than that, the checker reports the segment colliding."""
    import coal
    import pinocchio as pin

    asm = assembly("actuator_module", 1, 3)
    chain = asm.chain()
    model, data, geom, gdata = _pinocchio(asm, tmp_path)
    request = coal.DistanceRequest()
    request.gjk_tolerance = request.epa_tolerance = 1e-10
    moving = [k for k, g in enumerate(geom.geometryObjects) if model.frames[g.parentFrame].name != "base"]
    rng = np.random.default_rng(0)
    through = 0
    for trial in range(6):
        centre = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(0.1, 0.4)])
        size = np.array([0.3, 0.02, 0.3]) if trial % 2 else np.array([0.02, 0.3, 0.3])
        env = Environment(surface=None, obstacles=(Obstacle("wall", size, homogeneous(np.eye(3), centre)),))
        seg = SegmentCheck(PostureCheck(asm, chain, env))
        q_a, q_b = (chain.lower + rng.uniform(size=chain.dof) * (chain.upper - chain.lower) for _ in range(2))
        n = seg.steps(q_a, q_b)
        s = np.linspace(0.0, 1.0, DENSER * n + 1)
        wall, T_wall = coal.Box(*size), coal.Transform3s(np.eye(3), centre)
        distance = np.zeros(s.size)
        for p, q in enumerate(q_a[None] + s[:, None] * (q_b - q_a)[None]):
            pin.updateGeometryPlacements(model, data, geom, gdata, _q(model, chain, q))
            distance[p] = min(coal.distance(geom.geometryObjects[k].geometry,
                                            coal.Transform3s(gdata.oMg[k].rotation, gdata.oMg[k].translation),
                                            wall, T_wall, request, coal.DistanceResult()) for k in moving)
        at_checks = distance[::DENSER]
        assert at_checks.size == n + 1
        assert distance.min() >= at_checks.min() - 0.5 * SPACING - 1e-9
        if distance.min() < -0.5 * SPACING:
            through += 1
            assert seg.excess(q_a, q_b) > 0.0
        if at_checks.min() < -1e-6:
            assert seg.excess(q_a, q_b) > 0.0
    assert through >= 1  # some sweep went through the wall
